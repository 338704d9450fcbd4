"""Procedural road geometry: a centreline from a piecewise-linear curvature profile.

World frame (flat ground, seen from above like an image): ``x`` east, ``y`` **south**, headings
in radians measured from ``+x`` towards ``+y`` -- i.e. clockwise seen from above, so a growing
heading is a right turn. In this frame every signed quantity is "positive = right":

* curvature ``kappa`` (1/m): ``d heading / d s``; positive = the road bends right;
* lateral offset ``d`` (m): ``(p - c(s)) . n(s)`` with ``n = (-sin theta, cos theta)`` the unit
  normal pointing to the right of the driving direction.

Cross-section (lateral offsets from the road centreline, metres): two 3.5 m lanes, a dashed
centre line at 0, solid edge lines centred at +-3.35 (0.15 m wide), asphalt to +-3.6, a gravel
shoulder to +-4.2, grass beyond. Cars drive in the **right lane**, whose centre is at
``d = +1.75`` (``LANE_CENTRE_M``), in the direction of increasing ``s``.

The curvature profile alternates straights, gentle curves (radius 150-600 m) and occasional
sharp curves (radius 25-80 m) bending either way, joined by linear curvature ramps
(clothoids), so heading and steering are continuous.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

LANE_WIDTH_M = 3.5
LANE_CENTRE_M = LANE_WIDTH_M / 2  # right lane, positive = right of the centreline
LINE_WIDTH_M = 0.15
EDGE_LINE_OFFSET_M = 3.35
ASPHALT_HALF_WIDTH_M = 3.6
SHOULDER_HALF_WIDTH_M = 4.2
DASH_LENGTH_M = 3.0
DASH_PERIOD_M = 9.0

#: Centreline sampling step (m).
ROAD_STEP_M = 0.25

GENTLE_RADIUS_M = (150.0, 600.0)
SHARP_RADIUS_M = (25.0, 80.0)


@dataclass(frozen=True)
class CrossSection:
    """Lateral layout of a two-lane road (offsets from the centreline, metres, + = right).

    The default is the layout described in the module docstring (3.5 m lanes); scenarios draw
    other lane widths, and everything else (lines, asphalt, shoulder) follows from it.
    """

    lane_width_m: float = LANE_WIDTH_M

    @property
    def lane_centre_m(self) -> float:
        """Centre of the right lane (where cars drive)."""
        return self.lane_width_m / 2

    @property
    def edge_line_m(self) -> float:
        return self.lane_width_m - 0.15

    @property
    def asphalt_half_m(self) -> float:
        return self.lane_width_m + 0.1

    @property
    def shoulder_half_m(self) -> float:
        return self.lane_width_m + 0.7


@dataclass(frozen=True)
class RoadProfile:
    """How ``generate_road`` draws segments: shares by count and radius ranges (log-uniform).

    The default is the classic mix of the module docstring.
    """

    straight_share: float = 0.45
    gentle_share: float = 0.40
    straight_m: tuple[float, float] = (60.0, 300.0)
    gentle_radius_m: tuple[float, float] = GENTLE_RADIUS_M
    gentle_turn_deg: tuple[float, float] = (10.0, 50.0)
    sharp_radius_m: tuple[float, float] = SHARP_RADIUS_M
    sharp_turn_deg: tuple[float, float] = (40.0, 110.0)


class Road:
    """A centreline sampled every ``step_m`` metres of arc length, starting at ``s = 0``.

    Arrays ``s, x, y, theta, kappa`` hold arc length (m), position (m), heading (rad) and
    curvature (1/m, positive = right) per sample.
    """

    def __init__(
        self, x: np.ndarray, y: np.ndarray, theta: np.ndarray, kappa: np.ndarray, step_m: float
    ):
        self.step_m = float(step_m)
        self.x = np.asarray(x, dtype=np.float64)
        self.y = np.asarray(y, dtype=np.float64)
        self.theta = np.asarray(theta, dtype=np.float64)
        self.kappa = np.asarray(kappa, dtype=np.float64)
        self.s = np.arange(self.x.size, dtype=np.float64) * self.step_m

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_curvature(
        cls,
        knots_s: list[float] | np.ndarray,
        knots_kappa: list[float] | np.ndarray,
        length_m: float,
        step_m: float = ROAD_STEP_M,
        start: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> Road:
        """Integrate a piecewise-linear curvature profile (linear interpolation between knots).

        ``start`` is the ``(x, y, heading)`` of the centreline at ``s = 0``.
        """
        n = int(math.floor(length_m / step_m)) + 1
        s = np.arange(n) * step_m
        kappa = np.interp(s, np.asarray(knots_s, float), np.asarray(knots_kappa, float))
        theta = start[2] + np.concatenate(
            [[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * step_m)]
        )
        # Midpoint heading per step gives second-order accurate positions.
        mid = 0.5 * (theta[1:] + theta[:-1])
        x = start[0] + np.concatenate([[0.0], np.cumsum(np.cos(mid) * step_m)])
        y = start[1] + np.concatenate([[0.0], np.cumsum(np.sin(mid) * step_m)])
        return cls(x, y, theta, kappa, step_m)

    @classmethod
    def straight(cls, length_m: float = 500.0, step_m: float = ROAD_STEP_M) -> Road:
        """A straight road along +x from the origin."""
        return cls.from_curvature([0.0, length_m], [0.0, 0.0], length_m, step_m)

    @classmethod
    def arc(cls, radius_m: float, length_m: float = 500.0, straight_m: float = 0.0) -> Road:
        """``straight_m`` of straight road, then a constant curve of ``radius_m``.

        ``radius_m > 0`` bends right, ``< 0`` bends left (no ramp: curvature steps at the join).
        """
        k = 1.0 / radius_m
        if straight_m <= 0:
            return cls.from_curvature([0.0, length_m], [k, k], length_m)
        eps = 1e-6
        return cls.from_curvature(
            [0.0, straight_m, straight_m + eps, length_m], [0.0, 0.0, k, k], length_m
        )

    # ------------------------------------------------------------------ properties
    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    @cached_property
    def _tree(self):
        # scipy.spatial costs ~0.25 s to import, about as much as all of steerlab.sim; only
        # the closest-point search needs it, so it is imported on the first projection.
        from scipy.spatial import cKDTree

        return cKDTree(np.column_stack([self.x, self.y]))

    # ------------------------------------------------------------------ scalar queries
    def _index(self, s: float) -> tuple[int, float]:
        f = min(max(s / self.step_m, 0.0), self.x.size - 1.000001)
        i = int(f)
        return i, f - i

    def pose_at(self, s: float) -> tuple[float, float, float]:
        """Centreline ``(x, y, heading)`` at arc length ``s`` (clamped to the road)."""
        i, t = self._index(s)
        x, y, th = self.x, self.y, self.theta
        return (
            float(x[i] + t * (x[i + 1] - x[i])),
            float(y[i] + t * (y[i + 1] - y[i])),
            float(th[i] + t * (th[i + 1] - th[i])),
        )

    def curvature_at(self, s: float) -> float:
        i, t = self._index(s)
        return float(self.kappa[i] + t * (self.kappa[i + 1] - self.kappa[i]))

    def point_at(self, s: float, offset_m: float = 0.0) -> tuple[float, float]:
        """World point at arc length ``s`` and lateral offset ``offset_m`` (positive = right)."""
        x, y, th = self.pose_at(s)
        return x - offset_m * math.sin(th), y + offset_m * math.cos(th)

    def project(self, x: float, y: float, s_hint: float | None = None) -> tuple[float, float]:
        """``(s, d)`` of the nearest centreline point to ``(x, y)``; ``d`` positive = right.

        With ``s_hint`` (e.g. the previous frame's ``s``) the search is local (+-20 m); if the
        point is far from that stretch it falls back to a global nearest-neighbour search.
        """
        i = None
        if s_hint is not None:
            lo = max(int((s_hint - 20.0) / self.step_m), 0)
            hi = min(int((s_hint + 20.0) / self.step_m) + 1, self.x.size)
            if hi - lo >= 2:
                dx = self.x[lo:hi] - x
                dy = self.y[lo:hi] - y
                d2 = dx * dx + dy * dy
                j = int(np.argmin(d2))
                at_edge = (j == 0 and lo > 0) or (j == hi - lo - 1 and hi < self.x.size)
                if d2[j] < 15.0**2 and not at_edge:
                    i = lo + j
        if i is None:
            _, i = self._tree.query((x, y))
            i = int(i)
        th = float(self.theta[i])
        c, sn = math.cos(th), math.sin(th)
        px, py = x - float(self.x[i]), y - float(self.y[i])
        along = px * c + py * sn
        s = min(max(float(self.s[i]) + along, 0.0), self.length_m)
        # Refine once on the interpolated centreline (exact to well under a millimetre).
        cx, cy, th = self.pose_at(s)
        c, sn = math.cos(th), math.sin(th)
        px, py = x - cx, y - cy
        s = min(max(s + px * c + py * sn, 0.0), self.length_m)
        cx, cy, th = self.pose_at(s)
        d = -(x - cx) * math.sin(th) + (y - cy) * math.cos(th)
        return s, d

    # ------------------------------------------------------------------ vector queries
    def project_many(self, px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised nearest-point ``(s, d)`` for arrays of world points (first-order refine)."""
        pts = np.column_stack([np.ravel(px), np.ravel(py)])
        _, idx = self._tree.query(pts)
        th = self.theta[idx]
        c, sn = np.cos(th), np.sin(th)
        rx = pts[:, 0] - self.x[idx]
        ry = pts[:, 1] - self.y[idx]
        s = self.s[idx] + rx * c + ry * sn
        d = -rx * sn + ry * c
        shape = np.shape(px)
        return s.reshape(shape), d.reshape(shape)

    @cached_property
    def field(self) -> RoadField:
        """Tiled lookup table of ``(d, s)`` over the ground around the road (for rendering)."""
        return RoadField(self)


def generate_road(
    rng: np.random.Generator,
    length_m: float,
    start_straight_m: float = 60.0,
    profile: RoadProfile | None = None,
) -> Road:
    """A random road at least ``length_m`` long, starting with ``start_straight_m`` of straight.

    Segments (by count): 45 % straights (60-300 m), 40 % gentle curves (radius 150-600 m, turning
    10-50 degrees), 15 % sharp curves (radius 25-80 m, turning 40-110 degrees; radii
    log-uniform), either direction
    (biased so the road does not wind back on itself). Consecutive segments are joined by a
    linear curvature ramp (20-40 m, longer for large curvature changes). ``profile`` changes
    the shares and ranges (scenarios); the default draws exactly the mix above.
    """
    p = profile or RoadProfile()
    knots_s = [0.0, start_straight_m]
    knots_k = [0.0, 0.0]
    s = start_straight_m
    kappa = 0.0
    heading = 0.0
    while s < length_m + 50.0:
        u = rng.random()
        if u < p.straight_share:
            new_k, const_len = 0.0, rng.uniform(*p.straight_m)
        else:
            if u < p.straight_share + p.gentle_share:
                radius = _log_uniform(rng, *p.gentle_radius_m)
                turn = math.radians(rng.uniform(*p.gentle_turn_deg))
            else:
                radius = _log_uniform(rng, *p.sharp_radius_m)
                turn = math.radians(rng.uniform(*p.sharp_turn_deg))
            sign = 1.0 if rng.random() < 0.5 else -1.0
            if abs(heading) > math.radians(60.0) and rng.random() < 0.8:
                sign = -math.copysign(1.0, heading)
            new_k = sign / radius
            const_len = None
        ramp = max(rng.uniform(20.0, 40.0), abs(new_k - kappa) / rng.uniform(0.0015, 0.003))
        ramp_turn = 0.5 * (kappa + new_k) * ramp
        if const_len is None:
            const_len = max(turn - abs(ramp_turn), 0.15 * turn) / abs(new_k)
        s += ramp
        knots_s.append(s)
        knots_k.append(new_k)
        s += const_len
        knots_s.append(s)
        knots_k.append(new_k)
        heading += ramp_turn + new_k * const_len
        kappa = new_k
    return Road.from_curvature(knots_s, knots_k, length_m)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


class RoadField:
    """``(d, s)`` of the nearest centreline point, tabulated on a 0.5 m grid near the road.

    The ground within ``BAND_M`` of the road is covered by square tiles (16 m, 33x33 samples
    including a shared border, so bilinear interpolation never crosses tiles). Tiles are
    packed into one float32 atlas, so a whole image's lookup is a single ``cv2.remap``. Points
    on tiles that do not exist (far from the road) read as ``d = FAR_M``. Near a point where two
    stretches of road are equally near the interpolated ``s`` is meaningless (as is any
    "nearest" there); it only matters for the dash phase at such rare places.
    """

    CELL_M = 0.5
    TILE = 32
    BAND_M = 14.0
    FAR_M = 1.0e4

    def __init__(self, road: Road):
        cell, tile = self.CELL_M, self.TILE
        tile_m = cell * tile
        sub = max(int(2.0 / road.step_m), 1)
        cx, cy = road.x[::sub], road.y[::sub]
        self.x0 = float(cx.min() - self.BAND_M - tile_m)
        self.y0 = float(cy.min() - self.BAND_M - tile_m)
        offs = np.arange(-self.BAND_M, self.BAND_M + 1e-9, 4.0)
        ox, oy = np.meshgrid(offs, offs)
        px = (cx[:, None] + ox.ravel()[None, :]).ravel()
        py = (cy[:, None] + oy.ravel()[None, :]).ravel()
        tx = np.floor((px - self.x0) / tile_m).astype(np.int64)
        ty = np.floor((py - self.y0) / tile_m).astype(np.int64)
        # One empty tile row/column on every side, so clamped lookups land on an empty tile.
        self.ntx = int(tx.max()) + 2
        self.nty = int(ty.max()) + 2
        keys = np.unique(ty * self.ntx + tx)
        n = keys.size
        self.n_tiles = n
        self.index = np.full(self.nty * self.ntx, -1, dtype=np.int32)
        self.index[keys] = np.arange(n, dtype=np.int32)
        cols = int(math.ceil(math.sqrt(n)))
        rows = int(math.ceil(n / cols))
        side = tile + 1
        # Atlas origin of each tile; a last entry far outside the atlas for "no tile".
        self.origin_x = np.append((np.arange(n) % cols) * side, -1.0e4).astype(np.float32)
        self.origin_y = np.append((np.arange(n) // cols) * side, -1.0e4).astype(np.float32)
        g = np.arange(side)
        k_ty, k_tx = keys // self.ntx, keys % self.ntx
        gx = (k_tx[:, None, None] * tile + g[None, None, :]) * cell + self.x0
        gy = (k_ty[:, None, None] * tile + g[None, :, None]) * cell + self.y0
        gx, gy = np.broadcast_arrays(gx, gy)
        s, d = road.project_many(gx, gy)
        # 4 channels (d, s, 0, 0): cv2.remap is fastest on 4-channel float images.
        atlas = np.zeros((rows * side, cols * side, 4), dtype=np.float32)
        atlas[..., 0] = self.FAR_M
        rr = self.origin_y[:n, None, None].astype(np.int64) + g[None, :, None]
        cc = self.origin_x[:n, None, None].astype(np.int64) + g[None, None, :]
        atlas[rr, cc, 0] = d
        atlas[rr, cc, 1] = s
        self.atlas = atlas
        self._gmax_x = np.float32(self.ntx * tile - 1e-2)
        self._gmax_y = np.float32(self.nty * tile - 1e-2)

    def atlas_coords(self, xw: np.ndarray, yw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """float32 atlas pixel coordinates (for ``cv2.remap``) of float32 world points."""
        f32 = np.float32
        k = f32(1.0 / self.CELL_M)
        gx = np.clip((xw - f32(self.x0)) * k, f32(0), self._gmax_x)
        gy = np.clip((yw - f32(self.y0)) * k, f32(0), self._gmax_y)
        inv_tile = f32(1.0 / self.TILE)
        tx = np.floor(gx * inv_tile)
        ty = np.floor(gy * inv_tile)
        key = ty.astype(np.int32) * np.int32(self.ntx) + tx.astype(np.int32)
        tid = np.take(self.index, key)
        tile = f32(self.TILE)
        ax = np.take(self.origin_x, tid) + (gx - tx * tile)
        ay = np.take(self.origin_y, tid) + (gy - ty * tile)
        return ax, ay

    def lookup(self, xw: np.ndarray, yw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear ``(d, s)`` at 2-D arrays of world points (``d = FAR_M`` away from the road)."""
        ax, ay = self.atlas_coords(np.asarray(xw, np.float32), np.asarray(yw, np.float32))
        out = cv2.remap(
            self.atlas,
            ax,
            ay,
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(self.FAR_M, 0.0, 0.0, 0.0),
        )
        return out[..., 0], out[..., 1]
