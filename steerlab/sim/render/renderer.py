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

This module holds ``Pose`` and ``Renderer`` (the frame loop); the jobs are in their own
modules: ``render.layers`` (the pose-independent precomputation: rays, ground footprints,
fog, sky gradient, hood), ``render.sky`` (clouds, hills), ``render.ground`` (road surface,
markings, textures, side roads, shadows), ``render.obstacles`` (ray-cast boxes) and
``render.filters`` (box filters and texture wrapping).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np

from steerlab.sim import road as rd
from steerlab.sim.appearance import Appearance
from steerlab.sim.render.ground import GroundShader
from steerlab.sim.render.layers import build_layers
from steerlab.sim.render.obstacles import draw_obstacles
from steerlab.sim.render.sky import SkyShader
from steerlab.sim.rig import CameraRig
from steerlab.sim.scene import Scene


class Pose(NamedTuple):
    """Rear-axle midpoint ``(x_m, y_m)`` and heading (rad, clockwise from +x) of the car."""

    x_m: float
    y_m: float
    heading_rad: float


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
        look = self.look
        self.light = float(look.brightness) * np.asarray(look.tint, np.float64)
        # One texture stream per look: the ground's texture offset is drawn first, then the
        # sky's cloud offset and hill profiles (this order is part of every image).
        rng = np.random.default_rng(look.texture_seed)
        self.ground = GroundShader(road, self.section, scene, look, self.light, rng)
        self.sky = SkyShader(look, rig, rng)
        self._layers = build_layers(rig, look, self.light, self.sky.max_hill_rad)
        self._s_hint: float | None = None

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` of the rendered images."""
        return self.rig.intrinsics.width, self.rig.intrinsics.height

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
            self.sky.paint(img[:, : L.sky_rows], L, x, y, psi)
        if L.r1 > L.r0:
            self.ground.paint(img[:, L.r0 : L.r1], L, x, y, psi, s_car)
        if s_car is not None and scene.obstacles:
            draw_obstacles(img, L, scene, self.rig, self.look, self.light, x, y, psi, s_car)
        planes = cv2.convertScaleAbs(img.reshape(3 * img.shape[1], img.shape[2]), alpha=255.0)
        h = img.shape[1]
        return cv2.merge([planes[:h], planes[h : 2 * h], planes[2 * h :]])
