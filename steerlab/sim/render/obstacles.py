"""Obstacles in the renderer: each box near the car is ray-cast (the slab method against its
three pairs of faces, in the obstacle's own axes), shaded per face (Lambert from the sun plus
a sky ambient term; cars get dark bands low and high, road works stripes), fogged by
distance, and composed under the hood, from the farthest to the nearest.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from steerlab.sim.appearance import Appearance
from steerlab.sim.render.layers import RenderLayers
from steerlab.sim.rig import CameraRig
from steerlab.sim.scene import Obstacle, Scene

_F32 = np.float32


def draw_obstacles(
    img: np.ndarray,
    L: RenderLayers,
    scene: Scene,
    rig: CameraRig,
    look: Appearance,
    light: np.ndarray,
    x: float,
    y: float,
    psi: float,
    s_car: float,
) -> None:
    """Draw the obstacles of ``scene`` near ``s_car`` into ``img`` (3, H, W), far to near,
    under the hood, for the car pose ``(x, y, psi)``; ``light``: brightness times tint."""
    near = scene.near(s_car, 30.0, 250.0)
    if not near:
        return
    cpsi, spsi = math.cos(psi), math.sin(psi)
    cam = _Camera(x + rig.forward_m * cpsi, y + rig.forward_m * spsi, rig.height_m, cpsi, spsi)
    items = []
    for o in near:
        ox, oy, th = scene.obstacle_pose(o)
        items.append(((ox - cam.x) ** 2 + (oy - cam.y) ** 2, o, ox, oy, th))
    items.sort(key=lambda it: -it[0])
    sun = (
        math.cos(scene.sun_azimuth_rad) * math.cos(scene.sun_elevation_rad),
        math.sin(scene.sun_azimuth_rad) * math.cos(scene.sun_elevation_rad),
        math.sin(scene.sun_elevation_rad),
    )
    haze = np.asarray(look.sky_horizon, np.float64) * light
    for _, o, ox, oy, th in items:
        sl = _screen_box(rig, cam, o, ox, oy, th)
        if sl is None:
            continue
        hit = _cast_rays(L, cam, o, ox, oy, th, sl)
        if hit is None:
            continue
        shade = _face_shade(hit, th, look, sun)
        zhit = _F32(cam.z) + hit.tmin * hit.du
        albedo = _albedo(o, hit, zhit, np.ones_like(shade))
        _compose(img, L, sl, o, hit, look, light, haze, shade, albedo)


class _Camera(NamedTuple):
    """The camera's position (world frame, m) and the car heading's cosine and sine."""

    x: float
    y: float
    z: float
    cpsi: float
    spsi: float


class _Hits(NamedTuple):
    """The rays of one obstacle's screen box against its box: the entry distance ``tmin`` (along
    the unnormalised ray), the face hit (0: ends, 1: sides, 2: top), whether the ray hits, the
    camera in the obstacle's axes (``pu``, ``pv``) and the rays' along and up components."""

    tmin: np.ndarray
    face: np.ndarray
    hit: np.ndarray
    pu: float
    pv: float
    ru: np.ndarray
    du: np.ndarray


def _screen_box(rig: CameraRig, cam: _Camera, o: Obstacle, ox: float, oy: float, th: float):
    """The pixels (a ``(rows, cols)`` slice pair) that may show obstacle ``o`` at ``(ox, oy)``,
    heading ``th``: the bounding box of its 8 corners (the whole image when some corner is
    behind the camera), or None when it is not in view."""
    c, s = math.cos(th), math.sin(th)
    a, b, hh = o.length_m / 2, o.width_m / 2, o.height_m
    w, h = rig.intrinsics.width, rig.intrinsics.height
    cu = np.array([-a, a, a, -a] * 2)
    cv_ = np.array([-b, -b, b, b] * 2)
    cz = np.array([0.0] * 4 + [hh] * 4)
    wx = ox + cu * c - cv_ * s - cam.x
    wy = oy + cu * s + cv_ * c - cam.y
    fwd = wx * cam.cpsi + wy * cam.spsi
    right = -wx * cam.spsi + wy * cam.cpsi
    u, v, zc = rig.project(fwd, right, cz - cam.z)
    if np.all(zc <= 0.05):
        return None
    if np.any(zc <= 0.05):
        c0, c1, r0, r1 = 0, w, 0, h
    else:
        c0 = max(int(math.floor(u.min())), 0)
        c1 = min(int(math.ceil(u.max())) + 1, w)
        r0 = max(int(math.floor(v.min())), 0)
        r1 = min(int(math.ceil(v.max())) + 1, h)
    if c1 <= c0 or r1 <= r0:
        return None
    return (slice(r0, r1), slice(c0, c1))


def _cast_rays(L: RenderLayers, cam: _Camera, o: Obstacle, ox, oy, th, sl) -> _Hits | None:
    """Ray-cast the pixels ``sl`` against obstacle ``o`` (the slab method against its three
    pairs of faces, in its own axes); None when no ray hits it."""
    f32 = _F32
    c, s = math.cos(th), math.sin(th)
    a, b, hh = o.length_m / 2, o.width_m / 2, o.height_m
    df, dr, du = L.ray_fwd[sl], L.ray_right[sl], L.ray_up[sl]
    # Rays in world axes, then in the obstacle's axes (along, across, up).
    dx = df * f32(cam.cpsi) - dr * f32(cam.spsi)
    dy = df * f32(cam.spsi) + dr * f32(cam.cpsi)
    ru = dx * f32(c) + dy * f32(s)
    rv = -dx * f32(s) + dy * f32(c)
    pu = (cam.x - ox) * c + (cam.y - oy) * s
    pv = -(cam.x - ox) * s + (cam.y - oy) * c
    tmin = np.zeros_like(ru)
    tmax = np.full_like(ru, f32(1e6))
    face = np.zeros(ru.shape, np.int8)
    for k, (p0, dirn, lo, hi) in enumerate(
        ((pu, ru, -a, a), (pv, rv, -b, b), (cam.z, du, 0.0, hh))
    ):
        inv = f32(1) / np.where(np.abs(dirn) < 1e-9, f32(1e-9), dirn)
        t1 = (f32(lo) - f32(p0)) * inv
        t2 = (f32(hi) - f32(p0)) * inv
        near_t = np.minimum(t1, t2)
        face = np.where(near_t > tmin, np.int8(k), face)
        tmin = np.maximum(tmin, near_t)
        tmax = np.minimum(tmax, np.maximum(t1, t2))
    hit = (tmax >= tmin) & (tmin > 0)
    if not hit.any():
        return None
    return _Hits(tmin, face, hit, pu, pv, ru, du)


def _face_shade(hit: _Hits, th: float, look: Appearance, sun) -> np.ndarray:
    """Lambert shading of each hit pixel's face, from the sun and a sky ambient term."""
    c, s = math.cos(th), math.sin(th)
    pu, pv = hit.pu, hit.pv
    normals = (
        (math.copysign(1.0, pu) * c, math.copysign(1.0, pu) * s, 0.0),
        (-math.copysign(1.0, pv) * s, math.copysign(1.0, pv) * c, 0.0),
        (0.0, 0.0, 1.0),
    )
    sun_k = 1.0 - 0.6 * (1.0 - look.shadow_darkness / 0.45)
    return np.array(
        [
            0.5
            + 0.15 * n[2]
            + 0.5 * sun_k * max(0.0, sum(ni * si for ni, si in zip(n, sun, strict=True)))
            for n in normals
        ],
        np.float32,
    )[hit.face]


def _albedo(o: Obstacle, hit: _Hits, zhit: np.ndarray, albedo: np.ndarray) -> np.ndarray:
    """``albedo`` (ones) with the kind's pattern: cars get dark bands low (wheels, sill) and
    high (windows), road works stripes; ``zhit``: the height of each hit point."""
    f32, face = _F32, hit.face
    if o.kind in ("parked_car", "stalled_car"):
        frac = zhit / f32(o.height_m)
        albedo = np.where(frac < 0.3, f32(0.25), albedo)  # wheels and shadowed sill
        albedo = np.where((frac > 0.62) & (frac < 0.95) & (face != 2), f32(0.3), albedo)
    elif o.kind == "road_works":
        along = f32(hit.pu) + hit.tmin * hit.ru
        stripe = (np.floor((along + zhit) * f32(2.0)).astype(np.int32) & 1) == 1
        albedo = np.where(stripe & (face != 2), f32(1.9), albedo)
    return albedo


def _compose(img, L: RenderLayers, sl, o: Obstacle, hit: _Hits, look, light, haze, shade, albedo):
    """Blend the obstacle's shaded, fogged colour into ``img`` where its rays hit, under the
    hood."""
    f32 = _F32
    fog = f32(1) - np.exp(-hit.tmin * L.ray_norm[sl] / f32(look.fog_distance_m))
    keep = (f32(1) - fog) * (f32(1) - L.hood_alpha[sl])
    mask = hit.hit.astype(np.float32)
    col = np.asarray(o.colour, np.float64) * light
    for ch in range(3):
        colour = np.minimum(albedo * f32(col[ch]), f32(1)) * shade
        pix = colour * keep + f32(haze[ch]) * fog * (f32(1) - L.hood_alpha[sl])
        pix = pix + L.hood_over[ch][sl]
        region = img[ch][sl]
        region += (pix - region) * mask
