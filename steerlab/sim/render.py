"""Vectorised pinhole renderer of the flat road world.

Every pixel's ray is precomputed once per rig (in car axes). Per frame, the rays that point
below the horizon are intersected with the ground plane and moved to the world by the car
pose; each ground point's signed lateral offset ``d`` and arc length ``s`` along the road
centreline are read from the road's tiled lookup table (``RoadField``, one ``cv2.remap``).
Colours follow from ``(d, s)`` (asphalt, lane markings, shoulder, grass) and from
world-anchored noise textures, so the texture stays put as the car moves. Above the horizon:
a sky gradient, clouds on a plane 1.5 km up, and two layers of distant hills (a function of
azimuth, so they turn with the car). The car's hood is a fixed overlay at the bottom.

Anti-aliasing: markings, the road edge and the dashes are box-filtered over each pixel's
footprint (from the screen-space derivatives of ``d`` and ``s``), texture fades out as the
pixel's ground footprint grows, and distant ground fades into haze -- so there is little
shimmer as the car moves.

Images are composed as float32 colour planes (3, H, W) and returned as ``uint8 (H, W, 3)`` RGB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from steerlab.sim import road as rd
from steerlab.sim.appearance import (
    CLOUD_TEXTURE_SIZE,
    GROUND_TEXEL_M,
    GROUND_TEXTURE_SIZE,
    Appearance,
    cloud_texture,
    ground_texture,
)
from steerlab.sim.rig import CameraRig
from steerlab.sim.scene import Scene

_MAX_RANGE_M = 5000.0
_CLOUD_HEIGHT_M = 1500.0
_CLOUD_TEXEL_M = 40.0
_HILL_LUT = 4096  # azimuth bins of the hill profiles (power of two)
_F32 = np.float32


class Pose(NamedTuple):
    """Rear-axle midpoint ``(x_m, y_m)`` and heading (rad, clockwise from +x) of the car."""

    x_m: float
    y_m: float
    heading_rad: float


@dataclass
class _Layers:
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


class Renderer:
    """Renders ``uint8 (H, W, 3)`` RGB frames of ``road`` seen through ``rig`` from any pose.

    Construction precomputes everything that does not depend on the pose (rays, ground
    footprints, fog, sky, hood: some tens of milliseconds, plus the road's lookup table the
    first time that road is rendered); ``render`` is then a deterministic function of the pose.
    """

    def __init__(
        self,
        road: rd.Road,
        rig: CameraRig,
        appearance: Appearance | None = None,
        scene: Scene | None = None,
    ):
        self.road = road
        self.rig = rig
        self.look = appearance or Appearance()
        self.scene = scene
        self.section = scene.section if scene is not None else rd.CrossSection()
        self.field = road.field
        rng = np.random.default_rng(self.look.texture_seed)
        self._tex = ground_texture()
        self._tex_off = rng.uniform(0, GROUND_TEXTURE_SIZE, 2).astype(np.float32)
        self._cloud = cloud_texture()
        self._cloud_off = rng.uniform(0, CLOUD_TEXTURE_SIZE, 2).astype(np.float32)
        self.hill_far, self.hill_near = self._hill_profiles(rng)
        look = self.look
        self.light = float(look.brightness) * np.asarray(look.tint, np.float64)
        palette = [look.grass_a, look.grass_b, look.shoulder, look.asphalt, look.marking]
        self._palette = (np.asarray(palette, np.float64) * self.light).astype(np.float32)
        self._layers = self._precompute()
        self._s_hint: float | None = None
        self._sky_colour = (np.asarray(self.look.sky_horizon, np.float64) * self.light).astype(
            np.float32
        )

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` of the rendered images."""
        return self.rig.intrinsics.width, self.rig.intrinsics.height

    # ------------------------------------------------------------------ precomputation
    @staticmethod
    def _hill_profiles(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Elevation (rad) of the far hills and of the near tree line per azimuth bin."""
        az = np.arange(_HILL_LUT) * (2 * math.pi / _HILL_LUT)
        far = np.full(_HILL_LUT, math.radians(rng.uniform(0.8, 1.6)))
        for k in range(1, 16):
            amp = math.radians(rng.uniform(0.0, 2.0) / k**0.8)
            far += amp * np.sin(k * az + rng.uniform(0, 2 * math.pi))
        near = np.full(_HILL_LUT, math.radians(rng.uniform(0.3, 0.8)))
        for k in range(2, 40):
            amp = math.radians(rng.uniform(0.0, 0.8) / k**0.7)
            near += amp * np.sin(k * az + rng.uniform(0, 2 * math.pi))
        trees = rng.standard_normal(_HILL_LUT + 16)
        trees = np.convolve(trees, np.ones(5) / 5, "same")[8:-8]
        near += math.radians(0.25) * np.abs(trees)
        far = np.maximum(far, near * 0.5)
        return np.maximum(far, 0).astype(np.float32), np.maximum(near, 0).astype(np.float32)

    def _precompute(self) -> _Layers:
        rig, look = self.rig, self.look
        intr = rig.intrinsics
        w, h = intr.width, intr.height
        p = math.radians(rig.pitch_deg)
        cp, sp = math.cos(p), math.sin(p)
        xn = (np.arange(w, dtype=np.float64) - intr.cx) / intr.fx
        yn = (np.arange(h, dtype=np.float64) - intr.cy) / intr.fy
        XN, YN = np.meshgrid(xn, yn)
        # Ray of each pixel in car axes (forward, right, up); see CameraRig.car_to_camera.
        dfwd = cp - YN * sp
        dright = XN
        dup = -sp - YN * cp
        norm = np.sqrt(dfwd**2 + dright**2 + dup**2)
        elev_all = np.arctan2(dup, np.hypot(dfwd, dright))
        light = self.light
        haze = np.asarray(look.sky_horizon, np.float64) * light

        # Ground rows: no roll, so whether a ray meets the ground depends on its row only.
        ground_rows = np.nonzero(dup[:, 0] < -1e-9)[0]
        r0 = int(ground_rows[0]) if ground_rows.size else h
        alpha, hood_rgb = self._hood(w, h)
        full_rows = np.nonzero(alpha.min(axis=1) >= 0.999)[0]
        full_rows = full_rows[full_rows >= r0]
        r1 = int(full_rows[0]) if full_rows.size else h

        # Sky: gradient by elevation, clouds, hills.
        zen = np.asarray(look.sky_zenith, np.float64) * light
        t = np.clip(elev_all / math.radians(35.0), 0.0, 1.0)[..., None] ** 0.6
        sky = haze * (1 - t) + zen * t
        background = sky * (1 - alpha[..., None]) + hood_rgb * alpha[..., None]
        up_c = np.maximum(dup[:r0], 0.02)
        cloud_rgb = (np.asarray(look.sky_horizon) * 0.1 + 0.9) * light
        cloud_diff = np.moveaxis(cloud_rgb - sky[:r0], -1, 0)
        max_hill = max(float(self.hill_far.max()), float(self.hill_near.max()))
        low_rows = np.nonzero(elev_all[:r0].min(axis=1) <= max_hill + 2.0 / intr.fy)[0]
        hill_rows = int(low_rows[0]) if (low_rows.size and look.hills) else r0
        e_far = math.exp(-9000.0 / look.fog_distance_m)
        e_near = math.exp(-3000.0 / look.fog_distance_m)
        hazy = np.asarray(look.sky_horizon)
        far_col = (hazy * (1 - e_far) + np.asarray(look.hills_far) * e_far) * light
        near_col = (hazy * (1 - e_near) + np.asarray(look.hills_near) * e_near) * light

        # Ground geometry (rays capped at _MAX_RANGE_M; beyond that it is all haze).
        sl = slice(r0, r1)
        tg = rig.height_m / np.maximum(-dup[sl], 1e-12)
        tg = np.minimum(tg, _MAX_RANGE_M / norm[sl])
        gf, gr = tg * dfwd[sl], tg * dright[sl]
        dist = tg * norm[sl]
        if gf.shape[0] >= 2 and w >= 2:
            across = np.hypot(np.gradient(gf, axis=1), np.gradient(gr, axis=1))
            along = np.hypot(np.gradient(gf, axis=0), np.gradient(gr, axis=0))
            fp = np.sqrt(across * along)  # ground footprint of a pixel (m)
        else:
            fp = dist / intr.fx
        strength = look.texture_strength
        fade_fine = np.clip(1.0 - fp / (3.0 * GROUND_TEXEL_M), 0, 1) * strength
        fade_coarse = np.clip(1.0 - fp / 5.0, 0, 1) * strength
        fog = 1.0 - np.exp(-dist / look.fog_distance_m)
        a = alpha[sl]
        reflect = None
        if look.wetness > 0:
            grazing = np.exp(-np.maximum(-elev_all[sl], 0.0) / 0.05)
            reflect = (look.wetness * (0.06 + 0.55 * grazing)).astype(np.float32)
        keep = (1 - fog) * (1 - a)
        over = haze * (fog * (1 - a))[..., None] + hood_rgb[sl] * a[..., None]
        f32 = np.float32
        return _Layers(
            background=np.ascontiguousarray(np.moveaxis(background, -1, 0), dtype=f32),
            r0=r0,
            r1=r1,
            fwd=(gf + rig.forward_m).astype(f32),
            right=gr.astype(f32),
            keep=keep.astype(f32),
            over=np.ascontiguousarray(np.moveaxis(over, -1, 0), dtype=f32),
            fade_fine=fade_fine.astype(f32),
            fade_coarse=fade_coarse.astype(f32),
            sky_rows=r0,
            cloud_f=(dfwd[:r0] / up_c * _CLOUD_HEIGHT_M).astype(f32),
            cloud_r=(dright[:r0] / up_c * _CLOUD_HEIGHT_M).astype(f32),
            cloud_fade=np.clip((elev_all[:r0] - 0.03) / 0.25, 0, 1).astype(f32),
            cloud_diff=np.ascontiguousarray(cloud_diff, dtype=f32),
            hill_rows=hill_rows,
            az_off=np.arctan2(dright, dfwd)[hill_rows:r0].astype(f32),
            elev=elev_all[hill_rows:r0].astype(f32),
            far_col=far_col.astype(f32),
            near_col=near_col.astype(f32),
            ray_fwd=dfwd.astype(f32),
            ray_right=dright.astype(f32),
            ray_up=dup.astype(f32),
            ray_norm=norm.astype(f32),
            hood_alpha=alpha.astype(f32),
            hood_over=np.ascontiguousarray(
                np.moveaxis(hood_rgb * alpha[..., None], -1, 0), dtype=f32
            ),
            reflect=reflect,
        )

    def _hood(self, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
        """Anti-aliased hood mask (H, W) and its lit colour (H, W, 3), float64."""
        rig, look = self.rig, self.look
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
        return alpha, rgb * self.light

    # ------------------------------------------------------------------ per frame
    def render(self, pose: tuple[float, float, float]) -> np.ndarray:
        """``uint8 (H, W, 3)`` RGB image from the car pose ``(x_m, y_m, heading_rad)``.

        The pose is the rear-axle midpoint and heading in the road's world frame; any pose
        works (off the road, across it, facing backwards, far away).
        """
        x, y, psi = (float(v) for v in pose)
        psi = math.remainder(psi, 2 * math.pi)
        L = self._layers
        img = L.background.copy()
        scene = self.scene
        s_car = None  # arc length of the car: where on the road the scene content is near
        if scene is not None and (scene.obstacles or scene.side_roads):
            s_car, _ = self.road.project(x, y, s_hint=self._s_hint)
            self._s_hint = s_car  # the next frame's search starts here
        if L.sky_rows > 0:
            self._sky(img[:, : L.sky_rows], x, y, psi)
        if L.r1 > L.r0:
            self._ground(img[:, L.r0 : L.r1], x, y, psi, s_car)
        if s_car is not None and scene.obstacles:
            self._obstacles(img, x, y, psi, s_car)
        planes = cv2.convertScaleAbs(img.reshape(3 * img.shape[1], img.shape[2]), alpha=255.0)
        h = img.shape[1]
        return cv2.merge([planes[:h], planes[h : 2 * h], planes[2 * h :]])

    def _sky(self, out: np.ndarray, x: float, y: float, psi: float) -> None:
        """Clouds and hills over the sky rows of ``out`` (3, sky_rows, W), in place."""
        L, look, f32 = self._layers, self.look, _F32
        if look.cloudiness > 0:
            c, s = f32(math.cos(psi)), f32(math.sin(psi))
            k = f32(1.0 / _CLOUD_TEXEL_M)
            u = (L.cloud_f * c - L.cloud_r * s + f32(x)) * k + self._cloud_off[0]
            v = (L.cloud_f * s + L.cloud_r * c + f32(y)) * k + self._cloud_off[1]
            n = cv2.remap(
                self._cloud,
                _wrap(u, CLOUD_TEXTURE_SIZE),
                _wrap(v, CLOUD_TEXTURE_SIZE),
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_WRAP,
            )
            thr = f32(1.4 - 1.6 * look.cloudiness)
            a = np.clip((n - thr) * f32(0.7), f32(0), f32(0.85)) * L.cloud_fade
            for ch in range(3):
                out[ch] += L.cloud_diff[ch] * a
        if L.sky_rows > L.hill_rows:
            az = L.az_off + f32(psi + 4 * math.pi)
            idx = (az * f32(_HILL_LUT / (2 * math.pi))).astype(np.int32) & (_HILL_LUT - 1)
            fy = f32(self.rig.intrinsics.fy)
            far_a = np.clip((np.take(self.hill_far, idx) - L.elev) * fy + f32(0.5), 0, 1)
            near_a = np.clip((np.take(self.hill_near, idx) - L.elev) * fy + f32(0.5), 0, 1)
            for ch in range(3):
                band = out[ch, L.hill_rows :]
                band += (L.far_col[ch] - band) * far_a
                band += (L.near_col[ch] - band) * near_a

    def _ground(self, out: np.ndarray, x: float, y: float, psi: float, s_car: float | None) -> None:
        """Ground colours into ``out`` (3, Hb, W), in place."""
        L, look, f32 = self._layers, self.look, _F32
        c, s = f32(math.cos(psi)), f32(math.sin(psi))
        xw = L.fwd * c - L.right * s + f32(x)
        yw = L.fwd * s + L.right * c + f32(y)
        # Road coordinates, and each pixel's footprint in them.
        d, arc = self.field.lookup(xw, yw)
        ad = np.abs(d)
        hd = _footprint(d) * f32(0.5)
        inv = f32(0.5) / hd
        sec = self.section
        road = _box(ad, hd, inv, -sec.asphalt_half_m, sec.asphalt_half_m)
        paved = _box(ad, hd, inv, -sec.shoulder_half_m, sec.shoulder_half_m)
        lw = rd.LINE_WIDTH_M / 2
        edge = _box(ad, hd, inv, sec.edge_line_m - lw, sec.edge_line_m + lw)
        side = self._side_roads(xw, yw, hd, inv, s_car)
        if side is not None:
            road = np.maximum(road, side)
            paved = np.maximum(paved, side)
            edge *= _F32(1) - side
        centre = _box(d, hd, inv, -lw, lw)
        centre *= _dash(arc, _footprint(arc) * f32(0.5))
        mark = np.minimum((edge + centre) * f32(look.marking_wear), f32(1))
        # World-anchored textures: one 4-channel lookup (grain x2, patches x2).
        if look.texture_strength > 0:
            k = f32(1.0 / GROUND_TEXEL_M)
            tex = cv2.remap(
                self._tex,
                _wrap(xw * k + self._tex_off[0], GROUND_TEXTURE_SIZE),
                _wrap(yw * k + self._tex_off[1], GROUND_TEXTURE_SIZE),
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_WRAP,
            )
            n_asph = tex[..., 0] * L.fade_fine
            n_grass = tex[..., 1] * L.fade_fine
            m1 = tex[..., 2] * L.fade_coarse
            m2 = tex[..., 3] * f32(look.texture_strength)
            shade_a = f32(1.0) + f32(0.10) * n_asph + f32(0.07) * m1 + f32(0.04) * m2
            shade_g = f32(1.0) + f32(0.18) * n_grass + f32(0.1) * m1
            shade_v = f32(1.0) + f32(0.12) * n_grass
            mix = np.clip(f32(0.5) + f32(0.35) * m2 + f32(0.25) * m1, f32(0), f32(1))
        else:
            shade_a = np.ones_like(d)
            shade_g = shade_v = shade_a
            mix = np.full_like(d, f32(0.5))
        if look.track_darkness > 0:
            t1 = (ad - f32(sec.lane_centre_m - 0.8)) * f32(1 / 0.35)
            t2 = (ad - f32(sec.lane_centre_m + 0.8)) * f32(1 / 0.35)
            dark = f32(look.track_darkness / max(look.asphalt[0], 0.05))
            shade_a = shade_a - dark * (np.exp(-t1 * t1) + np.exp(-t2 * t2))
        # Light: shadows of trees (world-anchored patches) and of obstacles.
        lit = None
        if look.tree_shadows > 0 and look.texture_strength > 0:
            cover = np.clip((tex[..., 3] - f32(1.2 - 1.6 * look.tree_shadows)) * f32(1.5), 0, 1)
            cover *= np.clip((ad - f32(sec.lane_width_m * 0.3)) * f32(0.25), 0, 1)
            lit = f32(1) - f32(look.shadow_darkness) * cover
        if self.scene is not None and self.scene.obstacles and look.shadow_darkness > 0:
            shade = self._obstacle_shadows(xw, yw, s_car)
            if shade is not None:
                dark = f32(1) - f32(look.shadow_darkness) * shade
                lit = dark if lit is None else lit * dark
        # Each pixel mixes five palette colours; fog and hood are precomputed in keep/over.
        base = (f32(1) - mark) * L.keep
        if lit is not None:
            base = base * lit
        grass = (f32(1) - paved) * shade_g * base
        weights = (
            grass * (f32(1) - mix),
            grass * mix,
            (paved - road) * shade_v * base,
            road * shade_a * base,
            mark * L.keep if lit is None else mark * L.keep * lit,
        )
        pal = self._palette
        mirror = None
        if L.reflect is not None:
            mirror = road * L.reflect * L.keep * (f32(1) - mark)
        for ch in range(3):
            plane = out[ch]
            np.multiply(weights[0], pal[0, ch], out=plane)
            for i in range(1, 5):
                plane += weights[i] * pal[i, ch]
            if mirror is not None:
                plane += mirror * self._sky_colour[ch]
            plane += L.over[ch]

    # ------------------------------------------------------------------ scene content
    def _side_roads(self, xw, yw, hd, inv, s_car: float | None) -> np.ndarray | None:
        """Coverage (Hb, W) of the side roads near the car, or None if there are none."""
        if self.scene is None or not self.scene.side_roads:
            return None
        out = None
        f32 = _F32
        for sr in self.scene.side_roads:
            if abs(sr.s_m - s_car) > 350.0:
                continue
            px, py = self.road.point_at(sr.s_m)
            phi = self.road.pose_at(sr.s_m)[2] + math.radians(sr.angle_deg)
            c, s = f32(math.cos(phi)), f32(math.sin(phi))
            rx, ry = xw - f32(px), yw - f32(py)
            across = np.abs(-rx * s + ry * c)
            along = np.abs(rx * c + ry * s)
            cover = _box(across, hd, inv, -sr.width_m / 2, sr.width_m / 2)
            cover *= along < f32(300.0)
            out = cover if out is None else np.maximum(out, cover)
        return out

    def _obstacle_shadows(self, xw, yw, s_car: float) -> np.ndarray | None:
        """How much of the sun each ground point (Hb, W) loses to obstacles (0..1), or None."""
        scene = self.scene
        near = scene.near(s_car, 30.0, 150.0)
        if not near:
            return None
        f32 = _F32
        reach = 1.0 / math.tan(max(scene.sun_elevation_rad, 0.15))
        sx, sy = -math.cos(scene.sun_azimuth_rad), -math.sin(scene.sun_azimuth_rad)
        out = None
        for o in near:
            ox, oy, th = scene.obstacle_pose(o)
            c, s = math.cos(th), math.sin(th)
            rx, ry = xw - f32(ox), yw - f32(oy)
            pu = rx * f32(c) + ry * f32(s)
            pv = -rx * f32(s) + ry * f32(c)
            ou = f32(o.height_m * reach * (sx * c + sy * s))
            ov = f32(o.height_m * reach * (-sx * s + sy * c))
            lo = np.zeros_like(pu)
            hi = np.ones_like(pu)
            for p, off, half in ((pu, ou, o.length_m / 2), (pv, ov, o.width_m / 2)):
                if abs(off) < 1e-4:
                    inside = np.abs(p) <= f32(half)
                    hi = np.where(inside, hi, f32(-1))
                else:
                    t1 = (p - f32(half)) / off
                    t2 = (p + f32(half)) / off
                    lo = np.maximum(lo, np.minimum(t1, t2))
                    hi = np.minimum(hi, np.maximum(t1, t2))
            cover = (hi >= lo).astype(np.float32)
            out = cover if out is None else np.maximum(out, cover)
        return out

    def _obstacles(self, img: np.ndarray, x: float, y: float, psi: float, s_car: float) -> None:
        """Draw the visible obstacles into ``img`` (3, H, W), far to near, under the hood."""
        scene, rig, L, f32 = self.scene, self.rig, self._layers, _F32
        near = scene.near(s_car, 30.0, 250.0)
        if not near:
            return
        cpsi, spsi = math.cos(psi), math.sin(psi)
        cam_x = x + rig.forward_m * cpsi
        cam_y = y + rig.forward_m * spsi
        cam_z = rig.height_m
        w, h = self.size
        items = []
        for o in near:
            ox, oy, th = scene.obstacle_pose(o)
            items.append(((ox - cam_x) ** 2 + (oy - cam_y) ** 2, o, ox, oy, th))
        items.sort(key=lambda it: -it[0])
        sun = (
            math.cos(scene.sun_azimuth_rad) * math.cos(scene.sun_elevation_rad),
            math.sin(scene.sun_azimuth_rad) * math.cos(scene.sun_elevation_rad),
            math.sin(scene.sun_elevation_rad),
        )
        haze = np.asarray(self.look.sky_horizon, np.float64) * self.light
        for _, o, ox, oy, th in items:
            c, s = math.cos(th), math.sin(th)
            a, b, hh = o.length_m / 2, o.width_m / 2, o.height_m
            # Screen bounding box from the 8 corners.
            cu = np.array([-a, a, a, -a] * 2)
            cv_ = np.array([-b, -b, b, b] * 2)
            cz = np.array([0.0] * 4 + [hh] * 4)
            wx = ox + cu * c - cv_ * s - cam_x
            wy = oy + cu * s + cv_ * c - cam_y
            fwd = wx * cpsi + wy * spsi
            right = -wx * spsi + wy * cpsi
            u, v, zc = rig.project(fwd, right, cz - cam_z)
            if np.all(zc <= 0.05):
                continue
            if np.any(zc <= 0.05):
                c0, c1, r0, r1 = 0, w, 0, h
            else:
                c0 = max(int(math.floor(u.min())), 0)
                c1 = min(int(math.ceil(u.max())) + 1, w)
                r0 = max(int(math.floor(v.min())), 0)
                r1 = min(int(math.ceil(v.max())) + 1, h)
            if c1 <= c0 or r1 <= r0:
                continue
            sl = (slice(r0, r1), slice(c0, c1))
            df, dr, du = L.ray_fwd[sl], L.ray_right[sl], L.ray_up[sl]
            # Rays in world axes, then in the obstacle's axes (along, across, up).
            dx = df * f32(cpsi) - dr * f32(spsi)
            dy = df * f32(spsi) + dr * f32(cpsi)
            ru = dx * f32(c) + dy * f32(s)
            rv = -dx * f32(s) + dy * f32(c)
            pu = (cam_x - ox) * c + (cam_y - oy) * s
            pv = -(cam_x - ox) * s + (cam_y - oy) * c
            tmin = np.zeros_like(ru)
            tmax = np.full_like(ru, f32(1e6))
            face = np.zeros(ru.shape, np.int8)
            for k, (p0, dirn, lo, hi) in enumerate(
                ((pu, ru, -a, a), (pv, rv, -b, b), (cam_z, du, 0.0, hh))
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
                continue
            # Lambert shading per face, from the sun and a sky ambient term.
            normals = (
                (math.copysign(1.0, pu) * c, math.copysign(1.0, pu) * s, 0.0),
                (-math.copysign(1.0, pv) * s, math.copysign(1.0, pv) * c, 0.0),
                (0.0, 0.0, 1.0),
            )
            sun_k = 1.0 - 0.6 * (1.0 - self.look.shadow_darkness / 0.45)
            shade = np.array(
                [
                    0.5
                    + 0.15 * n[2]
                    + 0.5 * sun_k * max(0.0, sum(ni * si for ni, si in zip(n, sun, strict=True)))
                    for n in normals
                ],
                np.float32,
            )[face]
            zhit = f32(cam_z) + tmin * du
            albedo = np.ones_like(shade)
            if o.kind in ("parked_car", "stalled_car"):
                frac = zhit / f32(hh)
                albedo = np.where(frac < 0.3, f32(0.25), albedo)  # wheels and shadowed sill
                albedo = np.where((frac > 0.62) & (frac < 0.95) & (face != 2), f32(0.3), albedo)
            elif o.kind == "road_works":
                along = f32(pu) + tmin * ru
                stripe = (np.floor((along + zhit) * f32(2.0)).astype(np.int32) & 1) == 1
                albedo = np.where(stripe & (face != 2), f32(1.9), albedo)
            fog = f32(1) - np.exp(-tmin * L.ray_norm[sl] / f32(self.look.fog_distance_m))
            keep = (f32(1) - fog) * (f32(1) - L.hood_alpha[sl])
            mask = hit.astype(np.float32)
            col = np.asarray(o.colour, np.float64) * self.light
            for ch in range(3):
                colour = np.minimum(albedo * f32(col[ch]), f32(1)) * shade
                pix = colour * keep + f32(haze[ch]) * fog * (f32(1) - L.hood_alpha[sl])
                pix = pix + L.hood_over[ch][sl]
                region = img[ch][sl]
                region += (pix - region) * mask


def _wrap(a: np.ndarray, period: int) -> np.ndarray:
    """``a mod period`` for float32 arrays (much faster than ``np.mod``)."""
    p = _F32(period)
    return a - np.floor(a * _F32(1.0 / period)) * p


def _footprint(a: np.ndarray) -> np.ndarray:
    """|da/du| + |da/dv| by central differences (one-sided at the borders), at least 1 mm."""
    g = np.empty_like(a)
    half = _F32(0.5)
    if a.shape[1] >= 3:
        g[:, 1:-1] = np.abs(a[:, 2:] - a[:, :-2]) * half
        g[:, 0] = np.abs(a[:, 1] - a[:, 0])
        g[:, -1] = np.abs(a[:, -1] - a[:, -2])
    else:
        g[:] = 0
    if a.shape[0] >= 3:
        g[1:-1] += np.abs(a[2:] - a[:-2]) * half
        g[0] += np.abs(a[1] - a[0])
        g[-1] += np.abs(a[-1] - a[-2])
    return np.clip(g, _F32(1e-3), _F32(100.0), out=g)


def _box(x: np.ndarray, half: np.ndarray, inv: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Fraction of the pixel footprint ``[x - half, x + half]`` that lies inside ``[lo, hi]``."""
    top = np.minimum(x + half, _F32(hi))
    bot = np.maximum(x - half, _F32(lo))
    return np.maximum(top - bot, _F32(0)) * inv


def _dash(s: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Box-filtered coverage of the dash pattern (a dash at the start of every period)."""
    period, dash = _F32(rd.DASH_PERIOD_M), _F32(rd.DASH_LENGTH_M)

    def cumulative(t):  # painted length in [0, t]
        k = np.floor(t * (_F32(1) / period))
        return k * dash + np.minimum(t - k * period, dash)

    return (cumulative(s + half) - cumulative(s - half)) * (_F32(0.5) / half)
