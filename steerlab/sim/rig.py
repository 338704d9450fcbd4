"""Camera rigs: pinhole intrinsics plus where the camera sits on the car (and the car's hood).

Car frame: origin at the rear-axle midpoint on the ground, axes forward / right / up. The
camera sits on the car's centre line, ``forward_m`` ahead of the rear axle and ``height_m``
above the road, looking forward and pitched down by ``pitch_deg`` (no roll, no yaw). OpenCV
camera axes: x right, y down, z along the optical axis.

Each sequence draws its own rig, as if the data came from several cars: horizontal field of
view, principal-point offset, mount height and pitch from ``SimConfig``; hood size from fixed
ranges (the hood is drawn at the bottom of the frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from steerlab.data.camera import Intrinsics


@dataclass(frozen=True)
class CameraRig:
    """Intrinsics (pixels) and mounting of one camera.

    ``height_m``: camera height above the road; ``pitch_deg``: positive = tilted down;
    ``forward_m``: camera position ahead of the rear axle. The hood: its front edge is
    ``hood_length_m`` ahead of the camera and ``hood_drop_m`` below it, ``hood_width_m`` wide,
    and bulges up/forward at the middle by ``hood_bulge_m``.
    """

    intrinsics: Intrinsics
    height_m: float = 1.45
    pitch_deg: float = 3.0
    forward_m: float = 1.5
    hood_length_m: float = 2.2
    hood_drop_m: float = 0.33
    hood_width_m: float = 1.7
    hood_bulge_m: float = 0.12

    @property
    def hfov_deg(self) -> float:
        return self.intrinsics.field_of_view_deg()[0]

    def mount_dict(self) -> dict:
        """The mounting as stored in ``calibration.yaml`` (``mount:``)."""
        return {
            "height_m": round(float(self.height_m), 6),
            "pitch_deg": round(float(self.pitch_deg), 6),
            "forward_m": round(float(self.forward_m), 6),
        }

    def horizon_row(self) -> float:
        """Image row (pixel-centre convention) of the horizon of the flat ground."""
        intr = self.intrinsics
        return intr.cy - intr.fy * math.tan(math.radians(self.pitch_deg))

    def car_to_camera(self, fwd: np.ndarray, right: np.ndarray, up: np.ndarray) -> tuple:
        """OpenCV camera coordinates of points given relative to the camera in car axes."""
        p = math.radians(self.pitch_deg)
        cp, sp = math.cos(p), math.sin(p)
        xc = right
        yc = -fwd * sp - up * cp
        zc = fwd * cp - up * sp
        return xc, yc, zc

    def project(self, fwd, right, up) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel ``(u, v)`` and depth of points relative to the camera, in car axes (m)."""
        xc, yc, zc = self.car_to_camera(
            np.asarray(fwd, float), np.asarray(right, float), np.asarray(up, float)
        )
        intr = self.intrinsics
        return intr.cx + intr.fx * xc / zc, intr.cy + intr.fy * yc / zc, zc


def default_rig(width: int = 320, height: int = 160, hfov_deg: float = 65.0) -> CameraRig:
    """A centred camera, 1.45 m high, 3 degrees down."""
    return CameraRig(Intrinsics.from_hfov(hfov_deg, width, height))


def sample_rig(
    rng: np.random.Generator,
    width: int,
    height: int,
    hfov_deg_range: tuple[float, float],
    principal_offset_frac: float,
    mount_height_m_range: tuple[float, float],
    pitch_deg_range: tuple[float, float],
    principal_shift_frac: tuple[float, float] | None = None,
) -> CameraRig:
    """A random rig: square pixels, FOV and principal-point offset, height, pitch, hood.

    The ranges are ``SimConfig``'s fields of the same names (their defaults live there only).
    ``principal_shift_frac``: a fixed principal-point offset ``(du / width, dv / height)``
    instead of the random one (a held-out camera); the same random numbers are drawn.
    """
    hfov = rng.uniform(*hfov_deg_range)
    base = Intrinsics.from_hfov(hfov, width, height)
    du = rng.uniform(-principal_offset_frac, principal_offset_frac) * width
    dv = rng.uniform(-principal_offset_frac, principal_offset_frac) * height
    if principal_shift_frac is not None:
        du, dv = principal_shift_frac[0] * width, principal_shift_frac[1] * height
    intr = Intrinsics(base.fx, base.fy, base.cx + du, base.cy + dv, width, height)
    pitch = rng.uniform(*pitch_deg_range)
    # The hood's front edge sits at a fraction of the way from the optical axis to the bottom
    # of the image, so every rig shows some hood but never most of the frame.
    below_axis = math.atan((height - 0.5 - intr.cy) / intr.fy) * rng.uniform(0.5, 0.8)
    hood_length = rng.uniform(1.9, 2.5)
    hood_angle = max(below_axis + math.radians(pitch), math.radians(4.0))
    return CameraRig(
        intrinsics=intr,
        height_m=rng.uniform(*mount_height_m_range),
        pitch_deg=pitch,
        forward_m=rng.uniform(1.2, 1.8),
        hood_length_m=hood_length,
        hood_drop_m=hood_length * math.tan(hood_angle),
        hood_width_m=rng.uniform(1.6, 1.8),
        hood_bulge_m=rng.uniform(0.03, 0.1),
    )


def extreme_cameras(
    width: int,
    height: int,
    hfov_deg_range: tuple[float, float],
    principal_offset_frac: float,
    pitch_deg_range: tuple[float, float],
    principal_shift_frac: tuple[float, float] | None = None,
) -> list[tuple[Intrinsics, float]]:
    """The ``(intrinsics, pitch_deg)`` of the cameras at the corners of ``sample_rig``'s
    ranges that see least (the narrowest field of view, the principal point at each extreme,
    the least and the most pitch): a view every one of them covers, every drawn camera covers.
    ``principal_shift_frac``: the fixed offset of a held-out camera instead of the range."""
    base = Intrinsics.from_hfov(min(hfov_deg_range), width, height)
    if principal_shift_frac is not None:
        shifts = [(principal_shift_frac[0] * width, principal_shift_frac[1] * height)]
    else:
        du, dv = principal_offset_frac * width, principal_offset_frac * height
        shifts = [(a, b) for a in (-du, du) for b in (-dv, dv)]
    return [
        (Intrinsics(base.fx, base.fy, base.cx + a, base.cy + b, width, height), float(pitch))
        for a, b in shifts
        for pitch in pitch_deg_range
    ]
