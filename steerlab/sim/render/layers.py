"""The renderer's per-rig, per-look precomputation (``RenderLayers``): nothing here depends on
the pose.

Every pixel's ray in car axes (forward, right, up); the rows that see the ground and, for
them, the ground point each ray meets, its footprint (how fast textures fade) and its fog;
the sky gradient and the geometry of the cloud plane and the hills; the car's hood (an
anti-aliased mask and its shading). Rays are capped at 5 km: beyond that it is all haze.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from steerlab.sim.appearance import GROUND_TEXEL_M, Appearance
from steerlab.sim.rig import CameraRig

_MAX_RANGE_M = 5000.0
_CLOUD_HEIGHT_M = 1500.0


@dataclass
class RenderLayers:
    """Per-rig, per-appearance precomputation (nothing here depends on the pose)."""

    background: np.ndarray  # (3, H, W): lit sky gradient and hood
    r0: int  # first ground row
    r1: int  # rows r0:r1 are rendered as ground (from r1 down the hood covers everything)
    fwd: np.ndarray  # (Hb, W) ground point ahead of the rear axle (m)
    right: np.ndarray  # (Hb, W) ground point to the right of the car (m)
    keep: np.ndarray  # (Hb, W) weight of the surface colour: (1 - fog) * (1 - hood alpha)
    over: np.ndarray  # (3, Hb, W) added by fog and hood: haze * fog * (1 - hood) + hood
    fade_fine: np.ndarray  # (Hb, W) amplitude of the grain textures (fades with footprint)
    fade_coarse: np.ndarray  # (Hb, W) amplitude of the patch textures
    sky_rows: int  # rows 0:sky_rows are sky (= r0)
    cloud_f: np.ndarray  # (sky_rows, W) ray / cloud-plane intersection, car axes (m)
    cloud_r: np.ndarray
    cloud_fade: np.ndarray  # (sky_rows, W) clouds fade out towards the horizon
    cloud_diff: np.ndarray  # (3, sky_rows, W) cloud colour minus sky colour
    hill_rows: int  # rows hill_rows:sky_rows may show hills
    az_off: np.ndarray  # (sky_rows - hill_rows, W) azimuth of each ray (rad, + = right)
    elev: np.ndarray  # (sky_rows - hill_rows, W) elevation of each ray (rad)
    far_col: np.ndarray  # (3,) lit colours of the far hills and the near tree line
    near_col: np.ndarray
    ray_fwd: np.ndarray  # (H, W) each pixel's ray in car axes (not normalised), for obstacles
    ray_right: np.ndarray
    ray_up: np.ndarray
    ray_norm: np.ndarray
    hood_alpha: np.ndarray  # (H, W)
    hood_over: np.ndarray  # (3, H, W) hood colour * alpha
    reflect: np.ndarray | None  # (Hb, W) share of the sky a wet road mirrors (None: dry)


def build_layers(
    rig: CameraRig, look: Appearance, light: np.ndarray, max_hill_rad: float
) -> RenderLayers:
    """Everything the renderer needs that does not depend on the pose.

    ``light``: the look's brightness times tint (RGB); ``max_hill_rad``: the highest
    elevation of the hill profiles (rows above it show no hills).
    """
    w, h = rig.intrinsics.width, rig.intrinsics.height
    rays = _pixel_rays(rig)
    haze = np.asarray(look.sky_horizon, np.float64) * light
    # Ground rows: no roll, so whether a ray meets the ground depends on its row only.
    ground_rows = np.nonzero(rays.up[:, 0] < -1e-9)[0]
    r0 = int(ground_rows[0]) if ground_rows.size else h
    alpha, hood_rgb = hood_overlay(rig, look, light, w, h)
    full_rows = np.nonzero(alpha.min(axis=1) >= 0.999)[0]
    full_rows = full_rows[full_rows >= r0]
    r1 = int(full_rows[0]) if full_rows.size else h
    sky = _sky_layers(rig, look, light, max_hill_rad, rays, r0, haze, alpha, hood_rgb)
    ground = _ground_layers(rig, look, rays, slice(r0, r1), haze, alpha, hood_rgb)
    f32 = np.float32
    return RenderLayers(
        r0=r0,
        r1=r1,
        **ground,
        sky_rows=r0,
        **sky,
        ray_fwd=rays.fwd.astype(f32),
        ray_right=rays.right.astype(f32),
        ray_up=rays.up.astype(f32),
        ray_norm=rays.norm.astype(f32),
        hood_alpha=alpha.astype(f32),
        hood_over=np.ascontiguousarray(np.moveaxis(hood_rgb * alpha[..., None], -1, 0), dtype=f32),
    )


class _Rays(NamedTuple):
    """Every pixel's ray (H, W) in car axes (forward, right, up; not normalised), its length
    and its elevation (rad)."""

    fwd: np.ndarray
    right: np.ndarray
    up: np.ndarray
    norm: np.ndarray
    elev: np.ndarray


def _pixel_rays(rig: CameraRig) -> _Rays:
    """The ray of each pixel in car axes; see ``CameraRig.car_to_camera``."""
    intr = rig.intrinsics
    p = math.radians(rig.pitch_deg)
    cp, sp = math.cos(p), math.sin(p)
    xn = (np.arange(intr.width, dtype=np.float64) - intr.cx) / intr.fx
    yn = (np.arange(intr.height, dtype=np.float64) - intr.cy) / intr.fy
    XN, YN = np.meshgrid(xn, yn)
    dfwd = cp - YN * sp
    dright = XN
    dup = -sp - YN * cp
    norm = np.sqrt(dfwd**2 + dright**2 + dup**2)
    elev_all = np.arctan2(dup, np.hypot(dfwd, dright))
    return _Rays(dfwd, dright, dup, norm, elev_all)


def _sky_layers(rig, look, light, max_hill_rad, rays: _Rays, r0, haze, alpha, hood_rgb) -> dict:
    """The ``RenderLayers`` fields of the sky (rows ``0:r0``): the lit gradient by elevation
    under the hood (``background``, the whole image), the cloud plane and the hills."""
    f32 = np.float32
    elev_all, dfwd, dright = rays.elev, rays.fwd, rays.right
    zen = np.asarray(look.sky_zenith, np.float64) * light
    t = np.clip(elev_all / math.radians(35.0), 0.0, 1.0)[..., None] ** 0.6
    sky = haze * (1 - t) + zen * t
    background = sky * (1 - alpha[..., None]) + hood_rgb * alpha[..., None]
    up_c = np.maximum(rays.up[:r0], 0.02)
    cloud_rgb = (np.asarray(look.sky_horizon) * 0.1 + 0.9) * light
    cloud_diff = np.moveaxis(cloud_rgb - sky[:r0], -1, 0)
    low_rows = np.nonzero(elev_all[:r0].min(axis=1) <= max_hill_rad + 2.0 / rig.intrinsics.fy)[0]
    hill_rows = int(low_rows[0]) if (low_rows.size and look.hills) else r0
    e_far = math.exp(-9000.0 / look.fog_distance_m)
    e_near = math.exp(-3000.0 / look.fog_distance_m)
    hazy = np.asarray(look.sky_horizon)
    far_col = (hazy * (1 - e_far) + np.asarray(look.hills_far) * e_far) * light
    near_col = (hazy * (1 - e_near) + np.asarray(look.hills_near) * e_near) * light
    return {
        "background": np.ascontiguousarray(np.moveaxis(background, -1, 0), dtype=f32),
        "cloud_f": (dfwd[:r0] / up_c * _CLOUD_HEIGHT_M).astype(f32),
        "cloud_r": (dright[:r0] / up_c * _CLOUD_HEIGHT_M).astype(f32),
        "cloud_fade": np.clip((elev_all[:r0] - 0.03) / 0.25, 0, 1).astype(f32),
        "cloud_diff": np.ascontiguousarray(cloud_diff, dtype=f32),
        "hill_rows": hill_rows,
        "az_off": np.arctan2(dright, dfwd)[hill_rows:r0].astype(f32),
        "elev": elev_all[hill_rows:r0].astype(f32),
        "far_col": far_col.astype(f32),
        "near_col": near_col.astype(f32),
    }


def _ground_layers(rig, look, rays: _Rays, sl: slice, haze, alpha, hood_rgb) -> dict:
    """The ``RenderLayers`` fields of the ground rows ``sl``: the ground point of each ray
    (capped at ``_MAX_RANGE_M``; beyond that it is all haze), its footprint's texture fades,
    fog and hood (``keep``, ``over``) and a wet road's reflection."""
    f32 = np.float32
    dup = rays.up
    tg = rig.height_m / np.maximum(-dup[sl], 1e-12)
    tg = np.minimum(tg, _MAX_RANGE_M / rays.norm[sl])
    gf, gr = tg * rays.fwd[sl], tg * rays.right[sl]
    dist = tg * rays.norm[sl]
    if gf.shape[0] >= 2 and rig.intrinsics.width >= 2:
        across = np.hypot(np.gradient(gf, axis=1), np.gradient(gr, axis=1))
        along = np.hypot(np.gradient(gf, axis=0), np.gradient(gr, axis=0))
        fp = np.sqrt(across * along)  # ground footprint of a pixel (m)
    else:
        fp = dist / rig.intrinsics.fx
    strength = look.texture_strength
    fade_fine = np.clip(1.0 - fp / (3.0 * GROUND_TEXEL_M), 0, 1) * strength
    fade_coarse = np.clip(1.0 - fp / 5.0, 0, 1) * strength
    fog = 1.0 - np.exp(-dist / look.fog_distance_m)
    a = alpha[sl]
    reflect = None
    if look.wetness > 0:
        grazing = np.exp(-np.maximum(-rays.elev[sl], 0.0) / 0.05)
        reflect = (look.wetness * (0.06 + 0.55 * grazing)).astype(np.float32)
    keep = (1 - fog) * (1 - a)
    over = haze * (fog * (1 - a))[..., None] + hood_rgb[sl] * a[..., None]
    return {
        "fwd": (gf + rig.forward_m).astype(f32),
        "right": gr.astype(f32),
        "keep": keep.astype(f32),
        "over": np.ascontiguousarray(np.moveaxis(over, -1, 0), dtype=f32),
        "fade_fine": fade_fine.astype(f32),
        "fade_coarse": fade_coarse.astype(f32),
        "reflect": reflect,
    }


def hood_overlay(
    rig: CameraRig, look: Appearance, light: np.ndarray, w: int, h: int
) -> tuple[np.ndarray, np.ndarray]:
    """Anti-aliased hood mask (H, W) and its lit colour (H, W, 3), float64."""
    hw = rig.hood_width_m / 2
    r = np.linspace(-hw, hw, 41)
    q = (r / hw) ** 2
    front_f = rig.hood_length_m * (1 - 0.1 * q)
    front_up = -rig.hood_drop_m + rig.hood_bulge_m * (1 - q)
    # Outline in car axes: rear-left corner, the curved front edge, rear-right corner.
    rear_up = -(rig.hood_drop_m + 0.3)
    fwd = np.concatenate([[0.9], front_f, [0.9]])
    right = np.concatenate([[-(hw + 0.1)], r, [hw + 0.1]])
    up = np.concatenate([[rear_up], front_up, [rear_up]])
    u, v, _ = rig.project(fwd, right, up)
    ss = 4  # supersampling for an anti-aliased edge
    pts = np.stack([(u + 0.5) * ss - 0.5, (v + 0.5) * ss - 0.5], axis=1)
    far = 1e4
    pts = np.concatenate([pts, [[pts[-1, 0], far], [pts[0, 0], far]]])
    pts = np.clip(pts, -far, far)
    mask = np.zeros((h * ss, w * ss), np.uint8)
    poly = np.round(pts * 16).astype(np.int32)
    cv2.fillPoly(mask, [poly], 255, lineType=cv2.LINE_8, shift=4)
    alpha = cv2.resize(mask.astype(np.float32) / 255.0, (w, h), interpolation=cv2.INTER_AREA)
    alpha = alpha.astype(np.float64)
    # Shading: brighter towards the front edge (sky reflection), darker near the bottom.
    rows = np.arange(h, dtype=np.float64)[:, None]
    edge = np.argmax(alpha > 0.5, axis=0).astype(np.float64)
    edge[alpha.max(axis=0) <= 0.5] = h
    g = np.exp(-np.clip(rows - edge[None, :], 0, None) / (0.35 * h))
    xs = (np.arange(w) - rig.intrinsics.cx) / w
    sheen = np.exp(-((xs / 0.35) ** 2))[None, :]
    rgb = np.asarray(look.hood, np.float64) * (0.55 + 0.45 * g)[..., None]
    rgb = rgb + np.asarray(look.sky_horizon) * (0.22 * g * g * (0.6 + 0.4 * sheen))[..., None]
    return alpha, rgb * light
