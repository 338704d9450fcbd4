"""Per-sequence look of the world (weather, lighting, colours) and the shared noise textures."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

RGB = tuple[float, float, float]

#: Size (texels) of the shared ground texture; one texel is ``GROUND_TEXEL_M`` metres.
GROUND_TEXTURE_SIZE = 1024
GROUND_TEXEL_M = 0.12
CLOUD_TEXTURE_SIZE = 256


@dataclass(frozen=True)
class Appearance:
    """Colours are RGB in [0, 1] before exposure (``brightness * tint``, applied to everything).

    ``fog_distance_m``: the ground's colour fades to the horizon haze as
    ``1 - exp(-range / fog_distance_m)``. ``cloudiness``: 0 (clear) .. 1 (many clouds).
    ``track_darkness``: how much darker the worn wheel tracks of each lane are.
    ``marking_wear``: 1 = fresh paint. ``texture_strength``: 0 = flat colours (for tests).
    ``texture_seed``: where in the shared noise textures this sequence's ground samples.
    ``weather``: the name it was drawn as (clear, overcast, dusk, wet). ``wetness``: 0 (dry)
    .. 1: the asphalt mirrors the sky, most at grazing angles (glare). ``shadow_darkness``:
    how much light a shadow takes away (0: overcast, none). ``tree_shadows``: cover of dappled
    shadows of roadside trees on the ground (0: none).
    """

    sky_zenith: RGB = (0.30, 0.48, 0.80)
    sky_horizon: RGB = (0.75, 0.82, 0.90)
    fog_distance_m: float = 2500.0
    cloudiness: float = 0.3
    asphalt: RGB = (0.33, 0.33, 0.34)
    track_darkness: float = 0.04
    shoulder: RGB = (0.47, 0.44, 0.40)
    grass_a: RGB = (0.25, 0.40, 0.13)
    grass_b: RGB = (0.36, 0.40, 0.18)
    marking: RGB = (0.90, 0.90, 0.88)
    marking_wear: float = 0.9
    hood: RGB = (0.08, 0.09, 0.10)
    hills_far: RGB = (0.45, 0.55, 0.62)
    hills_near: RGB = (0.18, 0.28, 0.14)
    hills: bool = True
    brightness: float = 1.0
    tint: RGB = (1.0, 1.0, 1.0)
    texture_strength: float = 1.0
    texture_seed: int = 0
    weather: str = "clear"
    wetness: float = 0.0
    shadow_darkness: float = 0.45
    tree_shadows: float = 0.0

    @classmethod
    def plain(cls) -> Appearance:
        """No textures, clouds, hills or wheel tracks: for geometric tests."""
        return cls(
            cloudiness=0.0,
            track_darkness=0.0,
            hills=False,
            texture_strength=0.0,
            marking_wear=1.0,
        )


def sample_appearance(rng: np.random.Generator) -> Appearance:
    """Random weather, lighting and colours for one sequence."""

    def jitter(c, amount):
        return tuple(float(np.clip(v * (1 + rng.normal(0, amount)), 0, 1)) for v in c)

    if rng.random() < 0.35:  # overcast
        g = rng.uniform(0.55, 0.8)
        zenith = jitter((g * 0.94, g * 0.96, g), 0.02)
        h = min(g + 0.12, 0.97)
        horizon = jitter((h * 0.98, h, h), 0.015)
        fog = rng.uniform(500.0, 1500.0)
        clouds = rng.uniform(0.0, 0.3)
    else:
        zenith = jitter((0.25, 0.45, 0.82), 0.1)
        horizon = jitter((0.74, 0.82, 0.92), 0.03)
        fog = rng.uniform(1500.0, 4000.0)
        clouds = rng.uniform(0.0, 0.8)
    dry = rng.uniform(0.0, 1.0) ** 2
    grass = np.array([0.22, 0.38, 0.12]) * (1 - dry) + np.array([0.46, 0.42, 0.22]) * dry
    grass_a = jitter(grass * rng.uniform(0.8, 1.15), 0.06)
    grass_b = jitter(grass * rng.uniform(0.75, 1.25) + np.array([0.06, 0.02, 0.0]), 0.08)
    a = rng.uniform(0.22, 0.45)
    hoods = [
        (0.05, 0.05, 0.06),
        (0.18, 0.19, 0.20),
        (0.55, 0.56, 0.58),
        (0.85, 0.85, 0.84),
        (0.08, 0.12, 0.30),
        (0.45, 0.06, 0.05),
    ]
    tint = 1 + rng.normal(0, 0.03, 3)
    return Appearance(
        sky_zenith=zenith,
        sky_horizon=horizon,
        fog_distance_m=float(fog),
        cloudiness=float(clouds),
        asphalt=jitter((a, a, a * rng.uniform(0.97, 1.06)), 0.02),
        track_darkness=float(rng.uniform(0.0, 0.07)),
        shoulder=jitter((0.47, 0.44, 0.40), 0.08),
        grass_a=grass_a,
        grass_b=grass_b,
        marking=jitter((0.92, 0.92, 0.89), 0.02),
        marking_wear=float(rng.uniform(0.55, 1.0)),
        hood=jitter(hoods[int(rng.integers(len(hoods)))], 0.05),
        hills_far=jitter((0.45, 0.55, 0.62), 0.08),
        hills_near=jitter(tuple(np.array(grass_a) * 0.7), 0.1),
        hills=bool(rng.random() < 0.85),
        brightness=float(rng.uniform(0.7, 1.2)),
        tint=tuple(float(t) for t in tint / tint.mean()),
        texture_strength=float(rng.uniform(0.7, 1.3)),
        texture_seed=int(rng.integers(2**31)),
    )


def sample_weather_appearance(
    rng: np.random.Generator,
    weights: tuple[float, float, float, float],
    tree_shadow_prob: float = 0.0,
) -> Appearance:
    """A look for one sequence of a scenario: weather drawn from ``weights`` (clear, overcast,
    dusk, wet), then ``sample_appearance``'s colours adjusted to it."""
    names = ("clear", "overcast", "dusk", "wet")
    p = np.asarray(weights, dtype=float)
    weather = names[int(rng.choice(4, p=p / p.sum()))]
    base = sample_appearance(rng)
    trees = float(rng.uniform(0.3, 0.8)) if rng.random() < tree_shadow_prob else 0.0
    if weather == "clear":
        return replace(base, weather="clear", shadow_darkness=0.45, tree_shadows=trees)
    if weather == "overcast":
        g = rng.uniform(0.55, 0.75)
        return replace(
            base,
            weather="overcast",
            sky_zenith=(g * 0.94, g * 0.96, g),
            sky_horizon=(min(g + 0.12, 0.95),) * 3,
            fog_distance_m=float(rng.uniform(400.0, 1200.0)),
            cloudiness=0.0,
            shadow_darkness=0.12,
            tree_shadows=0.0,
        )
    if weather == "dusk":
        return replace(
            base,
            weather="dusk",
            sky_zenith=(0.12, 0.16, 0.36),
            sky_horizon=(0.95, 0.58, 0.32),
            fog_distance_m=float(rng.uniform(700.0, 2000.0)),
            brightness=float(rng.uniform(0.35, 0.6)),
            tint=(1.15, 0.97, 0.82),
            shadow_darkness=0.3,
            tree_shadows=trees * 0.5,
        )
    g = rng.uniform(0.5, 0.7)
    a = base.asphalt
    return replace(
        base,
        weather="wet",
        sky_zenith=(g * 0.93, g * 0.95, g),
        sky_horizon=(min(g + 0.15, 0.95),) * 3,
        fog_distance_m=float(rng.uniform(300.0, 900.0)),
        cloudiness=0.0,
        asphalt=(a[0] * 0.6, a[1] * 0.6, a[2] * 0.62),
        wetness=float(rng.uniform(0.5, 1.0)),
        shadow_darkness=0.1,
        tree_shadows=0.0,
    )


def periodic_noise(rng: np.random.Generator, size: int, sigmas: tuple[float, ...]) -> np.ndarray:
    """(size, size, len(sigmas)) float32 tileable Gaussian-filtered noise, unit std per channel.

    ``sigmas`` are the filter widths in texels (the noise's feature size).
    """
    out = np.empty((size, size, len(sigmas)), dtype=np.float32)
    f = np.fft.fftfreq(size)
    f2 = f[:, None] ** 2 + f[None, :] ** 2
    for i, sigma in enumerate(sigmas):
        spectrum = np.fft.fft2(rng.standard_normal((size, size)))
        n = np.real(np.fft.ifft2(spectrum * np.exp(-2 * (math.pi**2) * (sigma**2) * f2)))
        out[..., i] = (n - n.mean()) / (n.std() + 1e-12)
    return out


@lru_cache(maxsize=1)
def ground_texture() -> np.ndarray:
    """Shared (1024, 1024, 4) tileable ground noise (fixed seed; sequences use offsets into it).

    Channels: asphalt grain (~0.2 m), grass grain (~0.35 m), patches (~2.5 m), large
    patches (~10 m). The texture repeats every 123 m.
    """
    rng = np.random.default_rng(20240611)
    tex = periodic_noise(rng, GROUND_TEXTURE_SIZE, (0.8, 1.5, 10.0, 40.0))
    tex.setflags(write=False)
    return tex


@lru_cache(maxsize=1)
def cloud_texture() -> np.ndarray:
    """Shared (256, 256) tileable cloud noise (large blobs plus detail)."""
    rng = np.random.default_rng(20240612)
    n = periodic_noise(rng, CLOUD_TEXTURE_SIZE, (8.0, 2.5))
    tex = np.ascontiguousarray(0.8 * n[..., 0] + 0.45 * n[..., 1])
    tex.setflags(write=False)
    return tex
