"""The sky of the renderer: clouds on a plane 1.5 km up (world-anchored noise, so they drift
past as the car moves) and two layers of distant hills, a far range and a near tree line (a
function of azimuth only, so they turn with the car but never come closer). The sky gradient
itself is part of the precomputed background (``steerlab.sim.render.layers``).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from steerlab.sim.appearance import CLOUD_TEXTURE_SIZE, Appearance, cloud_texture
from steerlab.sim.render.filters import wrap
from steerlab.sim.render.layers import RenderLayers
from steerlab.sim.rig import CameraRig

CLOUD_TEXEL_M = 40.0
HILL_LUT = 4096  # azimuth bins of the hill profiles (power of two)
_F32 = np.float32


def hill_profiles(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Elevation (rad) of the far hills and of the near tree line per azimuth bin."""
    az = np.arange(HILL_LUT) * (2 * math.pi / HILL_LUT)
    far = np.full(HILL_LUT, math.radians(rng.uniform(0.8, 1.6)))
    for k in range(1, 16):
        amp = math.radians(rng.uniform(0.0, 2.0) / k**0.8)
        far += amp * np.sin(k * az + rng.uniform(0, 2 * math.pi))
    near = np.full(HILL_LUT, math.radians(rng.uniform(0.3, 0.8)))
    for k in range(2, 40):
        amp = math.radians(rng.uniform(0.0, 0.8) / k**0.7)
        near += amp * np.sin(k * az + rng.uniform(0, 2 * math.pi))
    trees = rng.standard_normal(HILL_LUT + 16)
    trees = np.convolve(trees, np.ones(5) / 5, "same")[8:-8]
    near += math.radians(0.25) * np.abs(trees)
    far = np.maximum(far, near * 0.5)
    return np.maximum(far, 0).astype(np.float32), np.maximum(near, 0).astype(np.float32)


class SkyShader:
    """Clouds and hills of one look, painted over the sky rows of a frame.

    Construction draws the cloud texture's offset and the hill profiles from ``rng``, in that
    order (the renderer's texture stream).
    """

    def __init__(self, look: Appearance, rig: CameraRig, rng: np.random.Generator):
        self.look = look
        self.rig = rig
        self.cloud = cloud_texture()
        self.cloud_off = rng.uniform(0, CLOUD_TEXTURE_SIZE, 2).astype(np.float32)
        self.hill_far, self.hill_near = hill_profiles(rng)

    @property
    def max_hill_rad(self) -> float:
        """The highest elevation of either hill profile (rad)."""
        return max(float(self.hill_far.max()), float(self.hill_near.max()))

    def paint(self, out: np.ndarray, L: RenderLayers, x: float, y: float, psi: float) -> None:
        """Clouds and hills over the sky rows of ``out`` (3, sky_rows, W), in place."""
        look, f32 = self.look, _F32
        if look.cloudiness > 0:
            c, s = f32(math.cos(psi)), f32(math.sin(psi))
            k = f32(1.0 / CLOUD_TEXEL_M)
            u = (L.cloud_f * c - L.cloud_r * s + f32(x)) * k + self.cloud_off[0]
            v = (L.cloud_f * s + L.cloud_r * c + f32(y)) * k + self.cloud_off[1]
            n = cv2.remap(
                self.cloud,
                wrap(u, CLOUD_TEXTURE_SIZE),
                wrap(v, CLOUD_TEXTURE_SIZE),
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_WRAP,
            )
            thr = f32(1.4 - 1.6 * look.cloudiness)
            a = np.clip((n - thr) * f32(0.7), f32(0), f32(0.85)) * L.cloud_fade
            for ch in range(3):
                out[ch] += L.cloud_diff[ch] * a
        if L.sky_rows > L.hill_rows:
            az = L.az_off + f32(psi + 4 * math.pi)
            idx = (az * f32(HILL_LUT / (2 * math.pi))).astype(np.int32) & (HILL_LUT - 1)
            fy = f32(self.rig.intrinsics.fy)
            far_a = np.clip((np.take(self.hill_far, idx) - L.elev) * fy + f32(0.5), 0, 1)
            near_a = np.clip((np.take(self.hill_near, idx) - L.elev) * fy + f32(0.5), 0, 1)
            for ch in range(3):
                band = out[ch, L.hill_rows :]
                band += (L.far_col[ch] - band) * far_a
                band += (L.near_col[ch] - band) * near_a
