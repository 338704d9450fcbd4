"""Synthetic chessboard photos taken by a known camera, for the calibration tests.

A ``ChessboardCamera`` renders a planar board seen by a pinhole camera with OpenCV's
distortion model (k1, k2, p1, p2, k3): every output pixel is undistorted
(``cv2.undistortPoints``, iterated to convergence) to a normalised ray, the ray is intersected
with the board plane and the checker colour under the hit point is looked up. Each pixel is the
mean of ``supersample`` x ``supersample`` samples (anti-aliasing). Pixel centres sit at integer
coordinates (OpenCV's convention), so the corners ``cv2.projectPoints`` gives for the
inner-corner grid are where a detector should find them.

Board coordinates: inner corner ``(i, j)`` (column ``i``, row ``j``) is at
``(i * square, j * square, 0)``; the squares span ``[-square, cols * square]`` by
``[-square, rows * square]`` and a white margin ``margin`` squares wide surrounds them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np

BLACK, WHITE, BACKGROUND = 35.0, 215.0, 95.0


@dataclass(frozen=True)
class Pose:
    """Board-to-camera transform: ``X_cam = R(rvec) @ X_board + tvec``."""

    rvec: np.ndarray
    tvec: np.ndarray


@dataclass
class ChessboardCamera:
    K: np.ndarray
    dist: np.ndarray  # k1, k2, p1, p2, k3
    width: int = 640
    height: int = 480
    pattern: tuple[int, int] = (9, 6)  # inner corners per row, per column
    square: float = 1.0
    margin: float = 1.25  # white border around the squares, in squares
    supersample: int = 3
    noise: float = 2.0  # grey levels (std) of the added noise

    @cached_property
    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Normalised undistorted x and y of every sub-pixel sample, each ``(H*s, W*s)``."""
        s = self.supersample
        offsets = (np.arange(s) + 0.5) / s - 0.5
        u = (np.arange(self.width)[:, None] + offsets[None, :]).reshape(-1)
        v = (np.arange(self.height)[:, None] + offsets[None, :]).reshape(-1)
        uu, vv = np.meshgrid(u, v)
        pts = np.stack([uu, vv], axis=-1).reshape(-1, 1, 2)
        # the default runs a fixed 5 iterations; iterate to convergence instead
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-6)
        xy = cv2.undistortPoints(pts, self.K, self.dist, criteria=criteria)
        xy = xy.reshape(self.height * s, self.width * s, 2)
        # float32: the board lookup of 2.8 M samples per photo at twice float64's speed (a
        # sample's board position to ~1e-6 squares)
        return (
            np.ascontiguousarray(xy[..., 0], dtype=np.float32),
            np.ascontiguousarray(xy[..., 1], dtype=np.float32),
        )

    def board_outline(self) -> np.ndarray:
        """The four corners of the white margin in board coordinates, ``(4, 3)``."""
        cols, rows = self.pattern
        lo = -(1.0 + self.margin) * self.square
        hi_x = (cols + self.margin) * self.square
        hi_y = (rows + self.margin) * self.square
        return np.array([[lo, lo, 0], [hi_x, lo, 0], [hi_x, hi_y, 0], [lo, hi_y, 0]], float)

    def object_points(self) -> np.ndarray:
        cols, rows = self.pattern
        jj, ii = np.mgrid[0:rows, 0:cols]
        return np.stack([ii, jj, np.zeros_like(ii)], -1).reshape(-1, 3) * self.square

    def project(self, points: np.ndarray, pose: Pose) -> np.ndarray:
        img, _ = cv2.projectPoints(
            points.astype(np.float64), pose.rvec, pose.tvec, self.K, self.dist
        )
        return img.reshape(-1, 2)

    def render(self, pose: Pose, rng: np.random.Generator | None = None) -> np.ndarray:
        """A grey-scale uint8 photo of the board at ``pose``."""
        R, _ = cv2.Rodrigues(pose.rvec)
        R = R.astype(np.float32)  # (float64 scalars would make every array float64)
        t = np.asarray(pose.tvec, np.float32).reshape(3)
        n = R[:, 2]  # board normal in camera coordinates
        x, y = self.rays
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = (n @ t) / (n[0] * x + n[1] * y + n[2])
        # hit point in board coordinates: R^T (lam * (x, y, 1) - t)
        px = lam * x - t[0]
        py = lam * y - t[1]
        pz = lam - t[2]
        bx = R[0, 0] * px + R[1, 0] * py + R[2, 0] * pz
        by = R[0, 1] * px + R[1, 1] * py + R[2, 1] * pz
        cols, rows = self.pattern
        qx, qy = bx / np.float32(self.square), by / np.float32(self.square)
        ix, iy = np.floor(qx), np.floor(qy)
        on_squares = (qx >= -1) & (qx < cols) & (qy >= -1) & (qy < rows)
        lo = -1.0 - self.margin
        on_board = (lam > 0) & (qx >= lo) & (qx < cols + self.margin)
        on_board &= (qy >= lo) & (qy < rows + self.margin)
        img = np.full(x.shape, BACKGROUND, dtype=np.float32)
        img[on_board] = WHITE
        black = on_squares & ((ix + iy).astype(np.int64) % 2 == 0)
        img[black & on_board] = BLACK
        # the mean of each s x s block of samples (an integer factor: INTER_AREA averages)
        img = cv2.resize(img, (self.width, self.height), interpolation=cv2.INTER_AREA)
        if rng is not None and self.noise > 0:
            img = img + rng.normal(0.0, self.noise, img.shape)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def fully_visible(self, pose: Pose, border: float = 2.0) -> bool:
        """Whether the board with its margin lies inside the image (``border`` px inside)."""
        cam = (cv2.Rodrigues(pose.rvec)[0] @ self.board_outline().T).T + pose.tvec.reshape(1, 3)
        if np.any(cam[:, 2] <= 0):
            return False
        uv = self.project(self.board_outline(), pose)
        inside_u = (uv[:, 0] >= border) & (uv[:, 0] <= self.width - 1 - border)
        inside_v = (uv[:, 1] >= border) & (uv[:, 1] <= self.height - 1 - border)
        return bool(np.all(inside_u & inside_v))


def rotation(pitch_deg: float, yaw_deg: float, roll_deg: float) -> np.ndarray:
    """``Rz(roll) @ Ry(yaw) @ Rx(pitch)``."""
    a, b, c = (math.radians(x) for x in (pitch_deg, yaw_deg, roll_deg))
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


# (image x of the board centre as a fraction of the width, image y fraction, distance in
# squares, pitch, yaw, roll in degrees): tilted boards at the centre, the corners and the
# edges of the image, near and far.
VIEWS = [
    (0.50, 0.50, 14.0, 0, 0, 0),
    (0.50, 0.50, 15.0, 35, 0, 5),
    (0.50, 0.50, 15.0, 0, -38, -5),
    (0.19, 0.26, 23.0, 22, 28, 8),
    (0.81, 0.26, 23.0, 22, -28, -8),
    (0.20, 0.72, 24.0, -22, 28, -6),
    (0.80, 0.72, 24.0, -22, -28, 6),
    (0.50, 0.27, 22.0, 40, 10, 0),
    (0.50, 0.73, 22.0, -40, -10, 0),
    (0.18, 0.48, 21.0, 10, 42, 12),
    (0.82, 0.48, 21.0, -10, -42, -12),
    (0.50, 0.48, 14.5, -18, 18, 15),
]


def standard_views(cam: ChessboardCamera) -> list[Pose]:
    """A well-conditioned set of 12 poses with the whole board (and margin) in view."""
    cols, rows = cam.pattern
    centre = np.array([(cols - 1) / 2, (rows - 1) / 2, 0.0]) * cam.square
    poses = []
    for fu, fv, dist, pitch, yaw, roll in VIEWS:
        R = rotation(pitch, yaw, roll)
        u, v = fu * (cam.width - 1), fv * (cam.height - 1)
        ray = np.linalg.solve(cam.K, np.array([u, v, 1.0]))
        target = ray / ray[2] * dist * cam.square
        tvec = target - R @ centre
        pose = Pose(cv2.Rodrigues(R)[0].reshape(3), tvec)
        if not cam.fully_visible(pose):
            raise AssertionError(f"view {(fu, fv, dist, pitch, yaw, roll)} leaves the image")
        poses.append(pose)
    return poses


def known_camera() -> ChessboardCamera:
    """The camera of the tests: 640x480, fx != fy, off-centre principal point, barrel."""
    K = np.array([[520.0, 0.0, 331.5], [0.0, 508.0, 226.0], [0.0, 0.0, 1.0]])
    dist = np.array([-0.28, 0.09, 0.0012, -0.0008, -0.012])
    return ChessboardCamera(K=K, dist=dist)


def write_views(
    folder: Path, cam: ChessboardCamera, poses: list[Pose], seed: int = 0, ext: str = ".jpg"
) -> list[Path]:
    """Render ``poses`` and write them as ``view_00.jpg``, ... into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    paths = []
    for k, pose in enumerate(poses):
        path = folder / f"view_{k:02d}{ext}"
        if not cv2.imwrite(str(path), cam.render(pose, rng)):
            raise OSError(f"could not write {path}")
        paths.append(path)
    return paths
