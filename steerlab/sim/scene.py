"""What stands on and beside the road: obstacles, side roads, the sun, and the path around them.

Obstacles are boxes standing on the ground, aligned with the road at their middle:
``length_m`` along the road from ``s_m``, ``width_m`` across it centred on the lateral offset
``d_m`` (from the centreline, + = right), ``height_m`` tall. Kinds:

* ``parked_car``: at the right edge, reaching up to about a metre into the right lane;
* ``stalled_car``: in the right lane (the expert changes to the left lane to pass it);
* ``road_works``: a barrier closing most of the right lane for 8-20 m (lane change); on a bend,
  a row of straight pieces that follow it (``barrier_pieces``; ``piece`` numbers them);
* ``debris``: a small object in the right lane (the expert swerves within the road).

The expert's **planned path** is a lateral offset per arc length (``Scene.plan``): the centre
of the right lane, moved left around each obstacle so the car passes its leftmost point with
``CLEARANCE_M`` to spare, with smooth ramps (``_smootherstep``) long enough to keep the
lateral acceleration comfortable at the scenario's top speed; obstacles whose manoeuvres would
meet are passed in one. ``PlannedPath`` is that path as a curve (position, heading, curvature)
for the expert. Lane changes are these avoidance manoeuvres; the left lane is always free
(there is no oncoming traffic).

Side roads (intersections) cross the road at ``s_m`` at an angle; they are painted as asphalt
and break the edge lines, and the expert drives straight through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from steerlab.sim.road import CrossSection, Road

#: The car's footprint around the rear axle (m): back, front, half width.
CAR_REAR_M = 1.0
CAR_FRONT_M = 3.7
CAR_HALF_WIDTH_M = 0.9
#: Lateral room the expert keeps between the car's side and an obstacle (m).
CLEARANCE_M = 0.6
#: How far a straight barrier piece may leave the bend of the road it stands on (m).
BARRIER_SAGITTA_M = 0.05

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
    #: which piece of a barrier this is (``barrier_pieces``): 0 = the first, or the whole
    piece: int = 0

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


class PlannedPath:
    """The expert's planned path as a curve: position, heading and curvature at every road
    sample (``road.s``; the path's point at ``s`` is the road's point at ``s`` moved by the
    planned offset). Curvature (1/m, + = bends right) is per metre of the path itself."""

    def __init__(self, road: Road, offsets_m: np.ndarray):
        self.s = road.s
        self._step = road.step_m
        self.x = road.x - offsets_m * np.sin(road.theta)
        self.y = road.y + offsets_m * np.cos(road.theta)
        dx = np.gradient(self.x, edge_order=2)
        dy = np.gradient(self.y, edge_order=2)
        self.heading = np.unwrap(np.arctan2(dy, dx))
        self.kappa = np.gradient(self.heading, edge_order=2) / np.maximum(np.hypot(dx, dy), 1e-9)

    def at(self, s_m: float) -> tuple[float, float, float, float]:
        """``(x, y, heading, curvature)`` of the path at road arc length ``s_m`` (clamped)."""
        i, t = self._index(s_m)
        return tuple(float(a[i] + t * (a[i + 1] - a[i])) for a in self._arrays)

    def curvature_at(self, s_m: float) -> float:
        i, t = self._index(s_m)
        return float(self.kappa[i] + t * (self.kappa[i + 1] - self.kappa[i]))

    @property
    def _arrays(self) -> tuple[np.ndarray, ...]:
        return self.x, self.y, self.heading, self.kappa

    def _index(self, s_m: float) -> tuple[int, float]:
        f = min(max(s_m / self._step, 0.0), self.s.size - 1.000001)
        return int(f), f - int(f)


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
        # world poses, computed once (the planner, the renderer and the collision test use them)
        self._poses = {o: self._pose(o) for o in self.obstacles}
        self._plan = self._planned_offsets()
        self.path = PlannedPath(self.road, self._plan)
        self._starts = np.array([o.s_m for o in self.obstacles])

    # ------------------------------------------------------------------ planned path
    def _planned_offsets(self) -> np.ndarray:
        """The planned offset at every road sample: one manoeuvre per group of obstacles
        whose manoeuvres would overlap (``_manoeuvres``), each a hold at its target offset
        between smooth ramps. Manoeuvres never overlap, so the path is smooth: a minimum of
        overlapping ramps would put a kink, and a spike of curvature, where two ramps cross."""
        road, lane = self.road, self.section.lane_centre_m
        plan = np.full(road.s.size, lane)
        ramp = self._ramp_m
        s = road.s
        for hold0, hold1, target in self._manoeuvres():
            w = np.zeros_like(s)
            w[(s >= hold0) & (s <= hold1)] = 1.0
            up = (s > hold0 - ramp) & (s < hold0)
            w[up] = _smootherstep((s[up] - (hold0 - ramp)) / ramp)
            down = (s > hold1) & (s < hold1 + ramp)
            w[down] = _smootherstep(1.0 - (s[down] - hold1) / ramp)
            np.minimum(plan, lane + (target - lane) * w, out=plan)
        return plan

    @property
    def _ramp_m(self) -> float:
        """Length of an avoidance ramp (m): comfortable at the scenario's top speed."""
        return max(25.0, 2.5 * self.design_speed_mps)

    def _manoeuvres(self) -> list[tuple[float, float, float]]:
        """``(hold_start, hold_end, target offset)`` of each avoidance manoeuvre, in order. An
        obstacle the lane centre clears needs none; obstacles whose ramps would meet are passed
        in one manoeuvre (held at the leftmost of their targets from the first hold to the
        last), as a driver stays out for two parked cars close together."""
        lane, ramp = self.section.lane_centre_m, self._ramp_m
        out: list[list[float]] = []
        for o in self.obstacles:  # sorted by s_m
            needed = self._leftmost_m(o) - CAR_HALF_WIDTH_M - CLEARANCE_M
            if needed >= lane:
                continue
            hold0 = o.s_m - CAR_FRONT_M - 4.0
            hold1 = o.s_m + o.length_m + CAR_REAR_M + 4.0
            target = max(needed, -lane)
            if out and hold0 - ramp <= out[-1][1] + ramp:
                last = out[-1]
                last[1], last[2] = max(last[1], hold1), min(last[2], target)
            else:
                out.append([hold0, hold1, target])
        return [(a, b, c) for a, b, c in out]

    def _leftmost_m(self, o: Obstacle) -> float:
        """The lateral offset of the obstacle's leftmost point: its left side, or on a bend a
        corner of the straight box (the road's offset, not the box's, is what the car passes)."""
        x, y, th = self.obstacle_pose(o)
        c, s = math.cos(th), math.sin(th)
        left = o.left_m
        for along in (-o.length_m / 2, o.length_m / 2):
            for across in (-o.width_m / 2, o.width_m / 2):
                px, py = x + along * c - across * s, y + along * s + across * c
                left = min(left, self.road.project(px, py, s_hint=o.s_m + o.length_m / 2)[1])
        return left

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


def _smootherstep(t: np.ndarray) -> np.ndarray:
    """``10 t^3 - 15 t^4 + 6 t^5``: 0 to 1 with zero slope and zero curvature at both ends, so
    the path's curvature (and the expert's steering) has no step where a ramp starts."""
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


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
        out.extend(barrier_pieces(road, o) if kind == "road_works" else [o])
        s += o.length_m


def barrier_pieces(road: Road, o: Obstacle) -> list[Obstacle]:
    """A long barrier as a row of straight pieces that follow the road's bend.

    A box is straight, aligned with the road at its middle; on a bend of radius ``R`` its ends
    leave the road's offset by ``length**2 / (8 R)`` (a 16 m barrier on a 25 m corner: 1.3 m,
    into the lane the expert passes in). Each piece is at most as long as keeps that within
    ``BARRIER_SAGITTA_M``."""
    i0, i1 = int(o.s_m / road.step_m), int((o.s_m + o.length_m) / road.step_m) + 2
    kappa = float(np.abs(road.kappa[i0:i1]).max(initial=0.0))
    longest = math.sqrt(8.0 * BARRIER_SAGITTA_M / kappa) if kappa > 0 else o.length_m
    n = max(1, math.ceil(o.length_m / longest))
    each_m = o.length_m / n
    return [replace(o, s_m=o.s_m + k * each_m, length_m=each_m, piece=k) for k in range(n)]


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
