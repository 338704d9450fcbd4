"""What stands on and beside the road: obstacles, side roads, the sun, and the path around them.

Obstacles are boxes standing on the ground, aligned with the road at their start ``s_m``:
``length_m`` along the road from ``s_m``, ``width_m`` across it centred on the lateral offset
``d_m`` (from the centreline, + = right), ``height_m`` tall. Kinds:

* ``parked_car``: at the right edge, reaching up to about a metre into the right lane;
* ``stalled_car``: in the right lane (the expert changes to the left lane to pass it);
* ``road_works``: a barrier closing most of the right lane for 8-20 m (lane change);
* ``debris``: a small object in the right lane (the expert swerves within the road).

The expert's **planned path** is a lateral offset per arc length (``Scene.plan``): the centre
of the right lane, moved left around each obstacle so the car passes it with
``CLEARANCE_M`` to spare, with cosine ramps long enough to keep the lateral acceleration
comfortable at the scenario's top speed. Lane changes are these avoidance manoeuvres; the
left lane is always free (there is no oncoming traffic).

Side roads (intersections) cross the road at ``s_m`` at an angle; they are painted as asphalt
and break the edge lines, and the expert drives straight through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from steerlab.sim.road import CrossSection, Road

#: The car's footprint around the rear axle (m): back, front, half width.
CAR_REAR_M = 1.0
CAR_FRONT_M = 3.7
CAR_HALF_WIDTH_M = 0.9
#: Lateral room the expert keeps between the car's side and an obstacle (m).
CLEARANCE_M = 0.6

OBSTACLE_KINDS = ("parked_car", "stalled_car", "road_works", "debris")
_CAR_COLOURS = (
    (0.75, 0.75, 0.78),
    (0.12, 0.12, 0.14),
    (0.55, 0.08, 0.07),
    (0.10, 0.20, 0.45),
    (0.85, 0.85, 0.82),
    (0.35, 0.37, 0.38),
)


@dataclass(frozen=True)
class Obstacle:
    """A box on the road (see the module docstring). ``colour`` is RGB in [0, 1]."""

    kind: str
    s_m: float
    d_m: float
    length_m: float
    width_m: float
    height_m: float
    colour: tuple[float, float, float]

    @property
    def left_m(self) -> float:
        """Lateral offset of its left side (the side the expert passes on)."""
        return self.d_m - self.width_m / 2


@dataclass(frozen=True)
class SideRoad:
    """A straight road crossing the main road at arc length ``s_m``.

    ``angle_deg`` is its direction relative to the main road's (90 = perpendicular).
    """

    s_m: float
    angle_deg: float
    width_m: float


@dataclass
class Scene:
    """Everything on a road besides the road itself, plus the expert's planned path."""

    road: Road
    section: CrossSection = field(default_factory=CrossSection)
    obstacles: list[Obstacle] = field(default_factory=list)
    side_roads: list[SideRoad] = field(default_factory=list)
    #: sun direction: azimuth relative to world +x (rad) and elevation (rad)
    sun_azimuth_rad: float = 0.8
    sun_elevation_rad: float = 0.7
    #: top speed the avoidance ramps are designed for (m/s)
    design_speed_mps: float = 20.0

    def __post_init__(self) -> None:
        self.obstacles = sorted(self.obstacles, key=lambda o: o.s_m)
        self._plan = self._planned_offsets()
        self._starts = np.array([o.s_m for o in self.obstacles])
        # world poses, computed once (the renderer and the collision test ask every frame)
        self._poses = {o: self._pose(o) for o in self.obstacles}

    # ------------------------------------------------------------------ planned path
    def _planned_offsets(self) -> np.ndarray:
        road, lane = self.road, self.section.lane_centre_m
        plan = np.full(road.s.size, lane)
        ramp = max(25.0, 2.5 * self.design_speed_mps)
        for o in self.obstacles:
            needed = o.left_m - CAR_HALF_WIDTH_M - CLEARANCE_M
            if needed >= lane:
                continue
            target = max(needed, -lane)
            hold0 = o.s_m - CAR_FRONT_M - 4.0
            hold1 = o.s_m + o.length_m + CAR_REAR_M + 4.0
            s = road.s
            w = np.zeros_like(s)
            w[(s >= hold0) & (s <= hold1)] = 1.0
            up = (s > hold0 - ramp) & (s < hold0)
            w[up] = 0.5 - 0.5 * np.cos(math.pi * (s[up] - (hold0 - ramp)) / ramp)
            down = (s > hold1) & (s < hold1 + ramp)
            w[down] = 0.5 + 0.5 * np.cos(math.pi * (s[down] - hold1) / ramp)
            np.minimum(plan, lane + (target - lane) * w, out=plan)
        return plan

    def plan(self, s_m: float) -> float:
        """Planned lateral offset (m from the centreline, + = right) at arc length ``s_m``."""
        return float(np.interp(s_m, self.road.s, self._plan))

    @property
    def plan_array(self) -> np.ndarray:
        """The planned offset at every road sample (``road.s``)."""
        return self._plan

    # ------------------------------------------------------------------ geometry
    def obstacle_pose(self, o: Obstacle) -> tuple[float, float, float]:
        """World centre ``(x, y)`` of the obstacle's footprint and its heading (rad)."""
        pose = self._poses.get(o)
        return pose if pose is not None else self._pose(o)

    def _pose(self, o: Obstacle) -> tuple[float, float, float]:
        mid = o.s_m + o.length_m / 2
        x, y = self.road.point_at(mid, o.d_m)
        return x, y, self.road.pose_at(mid)[2]

    def near(self, s_m: float, behind_m: float, ahead_m: float) -> list[Obstacle]:
        """Obstacles whose start lies in ``[s_m - behind_m, s_m + ahead_m]``."""
        if not self.obstacles:
            return []
        lo = int(np.searchsorted(self._starts, s_m - behind_m))
        hi = int(np.searchsorted(self._starts, s_m + ahead_m, side="right"))
        return self.obstacles[lo:hi]

    def collision(self, x_m: float, y_m: float, heading_rad: float, s_m: float) -> Obstacle | None:
        """The obstacle the car's footprint overlaps at this pose, if any (separating axes)."""
        car_c = math.cos(heading_rad), math.sin(heading_rad)
        half_len = (CAR_FRONT_M + CAR_REAR_M) / 2
        mid = (CAR_FRONT_M - CAR_REAR_M) / 2
        cx, cy = x_m + mid * car_c[0], y_m + mid * car_c[1]
        for o in self.near(s_m, 30.0, 10.0):
            ox, oy, th = self.obstacle_pose(o)
            if _rectangles_overlap(
                (cx, cy, heading_rad, half_len, CAR_HALF_WIDTH_M),
                (ox, oy, th, o.length_m / 2, o.width_m / 2),
            ):
                return o
        return None


def _rectangles_overlap(a, b) -> bool:
    """Whether two oriented rectangles ``(cx, cy, heading, half_length, half_width)`` overlap."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    axes = []
    for r in (a, b):
        c, s = math.cos(r[2]), math.sin(r[2])
        axes.append((c, s))
        axes.append((-s, c))
    for ux, uy in axes:
        dist = abs(dx * ux + dy * uy)
        reach = 0.0
        for r in (a, b):
            c, s = math.cos(r[2]), math.sin(r[2])
            reach += r[3] * abs(c * ux + s * uy) + r[4] * abs(-s * ux + c * uy)
        if dist > reach:
            return False
    return True


def place_obstacles(
    rng: np.random.Generator,
    road: Road,
    section: CrossSection,
    per_km: float,
    kinds: dict[str, float],
    start_m: float,
    end_m: float,
    min_gap_m: float,
) -> list[Obstacle]:
    """Obstacles along ``[start_m, end_m]``: exponential gaps (mean ``1000 / per_km`` m, at least
    ``min_gap_m``), kinds drawn with the weights ``kinds``."""
    if per_km <= 0 or not kinds:
        return []
    names = list(kinds)
    weights = np.array([kinds[k] for k in names], dtype=float)
    weights /= weights.sum()
    out = []
    s = start_m
    lane = section.lane_centre_m
    while True:
        s += min_gap_m + rng.exponential(1000.0 / per_km)
        if s >= end_m:
            return out
        kind = names[int(rng.choice(len(names), p=weights))]
        colour = _CAR_COLOURS[int(rng.integers(len(_CAR_COLOURS)))]
        if kind in ("parked_car", "stalled_car"):
            width = rng.uniform(1.7, 1.95)
            if kind == "parked_car":  # its left side up to 1.1 m into the right lane
                d = section.lane_width_m - rng.uniform(0.0, 1.1) + width / 2
            else:  # in the right lane
                d = lane + rng.uniform(-0.3, 0.3)
            length, height = rng.uniform(4.0, 4.9), rng.uniform(1.4, 1.7)
            o = Obstacle(kind, s, d, length, width, height, colour)
        elif kind == "road_works":
            width = rng.uniform(0.5, 0.9) * section.lane_width_m
            right = section.asphalt_half_m + rng.uniform(0.0, 0.3)
            o = Obstacle(
                kind,
                s,
                right - width / 2,
                rng.uniform(8.0, 20.0),
                width,
                rng.uniform(0.8, 1.1),
                (0.95, 0.45, 0.08),
            )
        elif kind == "debris":
            width = rng.uniform(0.5, 1.2)
            o = Obstacle(
                kind,
                s,
                lane + rng.uniform(-0.8, 0.8),
                rng.uniform(0.5, 1.5),
                width,
                rng.uniform(0.3, 0.7),
                tuple(float(v) for v in rng.uniform(0.25, 0.6, 3)),
            )
        else:
            raise ValueError(f"unknown obstacle kind {kind!r}; valid: {', '.join(OBSTACLE_KINDS)}")
        out.append(o)
        s += o.length_m


def place_side_roads(
    rng: np.random.Generator, per_km: float, start_m: float, end_m: float
) -> list[SideRoad]:
    """Side roads along ``[start_m, end_m]`` (exponential gaps, at least 80 m apart)."""
    if per_km <= 0:
        return []
    out = []
    s = start_m
    while True:
        s += 80.0 + rng.exponential(1000.0 / per_km)
        if s >= end_m:
            return out
        out.append(SideRoad(s, float(rng.uniform(60.0, 120.0)), float(rng.uniform(5.5, 7.5))))
