"""The ground of the renderer: asphalt, lane markings, shoulder and grass, from each ground
point's signed offset ``d`` and arc length ``s`` along the road (the road's ``RoadField``
lookup table), plus the side roads of the scene, the shadows of trees and obstacles, and a
wet road's sky reflection.

Colours come from five palette colours (grass x2, shoulder, asphalt, marking) mixed per
pixel; markings, the road edge and the dashes are box-filtered over each pixel's footprint;
world-anchored noise textures (so the texture stays put as the car moves) fade out as the
footprint grows. Fog and the hood are already folded into ``RenderLayers.keep`` / ``.over``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from steerlab.sim import road as rd
from steerlab.sim.appearance import (
    GROUND_TEXEL_M,
    GROUND_TEXTURE_SIZE,
    Appearance,
    ground_texture,
)
from steerlab.sim.render.filters import box, dash, footprint, wrap
from steerlab.sim.render.layers import RenderLayers
from steerlab.sim.scene import Scene

_F32 = np.float32


class GroundShader:
    """The ground of ``road`` (cross-section ``section``, scene content ``scene`` or None) in
    one look, painted into the ground rows of a frame.

    Construction draws the ground texture's offset from ``rng`` (the renderer's texture
    stream); ``light`` is the look's brightness times tint.
    """

    def __init__(
        self,
        road: rd.Road,
        section: rd.CrossSection,
        scene: Scene | None,
        look: Appearance,
        light: np.ndarray,
        rng: np.random.Generator,
    ):
        self.road = road
        self.section = section
        self.scene = scene
        self.look = look
        self.field = road.field
        self.tex = ground_texture()
        self.tex_off = rng.uniform(0, GROUND_TEXTURE_SIZE, 2).astype(np.float32)
        palette = [look.grass_a, look.grass_b, look.shoulder, look.asphalt, look.marking]
        self.palette = (np.asarray(palette, np.float64) * light).astype(np.float32)
        self.sky_colour = (np.asarray(look.sky_horizon, np.float64) * light).astype(np.float32)

    def paint(
        self,
        out: np.ndarray,
        L: RenderLayers,
        x: float,
        y: float,
        psi: float,
        s_car: float | None,
    ) -> None:
        """Ground colours into ``out`` (3, Hb, W), in place."""
        f32 = _F32
        c, s = f32(math.cos(psi)), f32(math.sin(psi))
        xw = L.fwd * c - L.right * s + f32(x)
        yw = L.fwd * s + L.right * c + f32(y)
        # Road coordinates, and each pixel's footprint in them.
        d, arc = self.field.lookup(xw, yw)
        ad = np.abs(d)
        hd = footprint(d) * f32(0.5)
        inv = f32(0.5) / hd
        road, paved, mark = self._coverage(xw, yw, d, arc, ad, hd, inv, s_car)
        tex, shade_a, shade_g, shade_v, mix = self._texture_shades(L, xw, yw, d, ad)
        lit = self._light(tex, xw, yw, ad, s_car)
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
        pal = self.palette
        mirror = None
        if L.reflect is not None:
            mirror = road * L.reflect * L.keep * (f32(1) - mark)
        for ch in range(3):
            plane = out[ch]
            np.multiply(weights[0], pal[0, ch], out=plane)
            for i in range(1, 5):
                plane += weights[i] * pal[i, ch]
            if mirror is not None:
                plane += mirror * self.sky_colour[ch]
            plane += L.over[ch]

    def _coverage(self, xw, yw, d, arc, ad, hd, inv, s_car: float | None):
        """How much of each pixel is asphalt (side roads included), paved (asphalt and
        shoulder) and marking (worn edge lines and the dashed centre line), each (Hb, W)."""
        f32, sec = _F32, self.section
        road = box(ad, hd, inv, -sec.asphalt_half_m, sec.asphalt_half_m)
        paved = box(ad, hd, inv, -sec.shoulder_half_m, sec.shoulder_half_m)
        lw = rd.LINE_WIDTH_M / 2
        edge = box(ad, hd, inv, sec.edge_line_m - lw, sec.edge_line_m + lw)
        side = self.side_roads(xw, yw, hd, inv, s_car)
        if side is not None:
            road = np.maximum(road, side)
            paved = np.maximum(paved, side)
            edge *= _F32(1) - side
        centre = box(d, hd, inv, -lw, lw)
        centre *= dash(arc, footprint(arc) * f32(0.5))
        mark = np.minimum((edge + centre) * f32(self.look.marking_wear), f32(1))
        return road, paved, mark

    def _texture_shades(self, L: RenderLayers, xw, yw, d, ad):
        """The world-anchored texture (one 4-channel lookup: grain x2, patches x2; None without
        texture), the shading of asphalt (with tyre tracks), grass and verge, and the mix of the
        two grass colours, each (Hb, W)."""
        look, f32, tex = self.look, _F32, None
        if look.texture_strength > 0:
            k = f32(1.0 / GROUND_TEXEL_M)
            tex = cv2.remap(
                self.tex,
                wrap(xw * k + self.tex_off[0], GROUND_TEXTURE_SIZE),
                wrap(yw * k + self.tex_off[1], GROUND_TEXTURE_SIZE),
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
            sec = self.section
            t1 = (ad - f32(sec.lane_centre_m - 0.8)) * f32(1 / 0.35)
            t2 = (ad - f32(sec.lane_centre_m + 0.8)) * f32(1 / 0.35)
            dark = f32(look.track_darkness / max(look.asphalt[0], 0.05))
            shade_a = shade_a - dark * (np.exp(-t1 * t1) + np.exp(-t2 * t2))
        return tex, shade_a, shade_g, shade_v, mix

    def _light(self, tex, xw, yw, ad, s_car: float | None) -> np.ndarray | None:
        """The share of the light each ground point gets (Hb, W): shadows of trees
        (world-anchored patches of ``tex``) and of obstacles; None when nothing shades it."""
        look, f32, sec = self.look, _F32, self.section
        lit = None
        if look.tree_shadows > 0 and look.texture_strength > 0:
            cover = np.clip((tex[..., 3] - f32(1.2 - 1.6 * look.tree_shadows)) * f32(1.5), 0, 1)
            cover *= np.clip((ad - f32(sec.lane_width_m * 0.3)) * f32(0.25), 0, 1)
            lit = f32(1) - f32(look.shadow_darkness) * cover
        if self.scene is not None and self.scene.obstacles and look.shadow_darkness > 0:
            shade = self.obstacle_shadows(xw, yw, s_car)
            if shade is not None:
                dark = f32(1) - f32(look.shadow_darkness) * shade
                lit = dark if lit is None else lit * dark
        return lit

    def side_roads(self, xw, yw, hd, inv, s_car: float | None) -> np.ndarray | None:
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
            cover = box(across, hd, inv, -sr.width_m / 2, sr.width_m / 2)
            cover *= along < f32(300.0)
            out = cover if out is None else np.maximum(out, cover)
        return out

    def obstacle_shadows(self, xw, yw, s_car: float) -> np.ndarray | None:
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
