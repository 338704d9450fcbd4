"""The canonical camera: every frame warped into one fixed pinhole with a level horizon.

``camera=canonical`` takes the camera out of the network's input. Each sequence's frames are
warped once, where the frame cache crops and resizes them today, from the sequence's own
calibration (intrinsics, distortion where given, and the mount's pitch, yaw and roll where the
calibration has them; level where it does not) into one ``CanonicalCamera`` at the network's
input size. For intrinsics plus a rotation the warp is an exact homography; with lens
distortion it is OpenCV's ``initUndistortRectifyMap`` followed by ``remap`` (the same call
covers both).

Conventions
-----------
* ``CanonicalCamera``: ``fx, fy, cx, cy`` in **network pixels** (the ``data.width`` x
  ``data.height`` input), its optical axis level and straight ahead, so its horizon is row
  ``cy`` and straight ahead is column ``cx``.
* ``Mount`` angles are degrees: ``pitch_deg`` positive = tilted down (the simulator's
  ``mount: pitch_deg``), ``yaw_deg`` positive = turned right, ``roll_deg`` positive = rotated
  clockwise as seen from behind the camera. Each is at most ``MOUNT_LIMIT_DEG`` in size.
* A calibration that cannot see the whole canonical view (a narrower field of view, a principal
  point or pitch that leaves part of it outside the frame) is **refused**, naming the sequence,
  both fields of view and the fix; no pixel is ever invented (``CameraWarp.build``).
* Frames far larger than the canonical view (a 1280x720 dashcam) are first shrunk by a whole
  factor with ``cv2.INTER_AREA`` (so the bilinear ``remap`` does not alias), then remapped.

    warp = CameraWarp.build(intrinsics, distortion, Mount(pitch_deg=3.0), canonical, 200, 66)
    chw = warp.network_input(bgr)          # (3, 66, 200) uint8 RGB
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from steerlab.data.camera import Intrinsics
from steerlab.errors import ConfigError, DataError

#: the largest |pitch|, |yaw| or |roll| of a mount (degrees) a warp accepts
MOUNT_LIMIT_DEG = 30.0
MOUNT_KEYS = ("pitch_deg", "yaw_deg", "roll_deg")
#: the ``camera`` option: the camera's own frames (crop and resize) or the canonical warp
CAMERA_MODES = ("native", "canonical")
CANONICAL_KEYS = ("fx", "fy", "cx", "cy")


def _finite(name: str, value: object, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{name}={value!r} is not valid: a number", name)
    value = float(value)
    if not math.isfinite(value) or (positive and value <= 0):
        need = "a finite number > 0" if positive else "a finite number"
        raise ConfigError(f"{name}={value!r} is not valid: {need}", name)
    return value


@dataclass(frozen=True)
class Mount:
    """How the camera sits on the car (degrees; the module docstring's signs)."""

    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    roll_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in MOUNT_KEYS:
            value = _finite(f"mount.{name}", getattr(self, name))
            if abs(value) > MOUNT_LIMIT_DEG:
                raise DataError(
                    f"mount.{name}={value:g} is beyond the +-{MOUNT_LIMIT_DEG:g} degrees a "
                    "canonical warp accepts; check the calibration's mount angles (degrees)"
                )
            object.__setattr__(self, name, value)

    @property
    def level(self) -> bool:
        return not any(getattr(self, k) for k in MOUNT_KEYS)

    def rotation(self) -> np.ndarray:
        """3x3 rotation taking a ray in the level, straight-ahead camera's axes (OpenCV: x
        right, y down, z forward) to the mounted camera's axes: yaw, then pitch, then roll."""
        y, p, r = (math.radians(v) for v in (self.yaw_deg, self.pitch_deg, self.roll_deg))
        yaw = np.array([[math.cos(y), 0, -math.sin(y)], [0, 1, 0], [math.sin(y), 0, math.cos(y)]])
        pitch = np.array([[1, 0, 0], [0, math.cos(p), -math.sin(p)], [0, math.sin(p), math.cos(p)]])
        roll = np.array([[math.cos(r), math.sin(r), 0], [-math.sin(r), math.cos(r), 0], [0, 0, 1]])
        return roll @ pitch @ yaw

    def to_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in MOUNT_KEYS}


def mount_from_metadata(metadata: Mapping | None, where: str) -> tuple[Mount, bool]:
    """The ``Mount`` a sequence's calibration records (its ``mount:`` block: ``pitch_deg``,
    ``yaw_deg``, ``roll_deg``, each optional, other keys such as the simulator's ``height_m``
    ignored) and whether it recorded any angle; a calibration without one is level. A bad
    value is a ``DataError`` naming ``where`` (the sequence)."""
    block = (metadata or {}).get("mount")
    if block is None:
        return Mount(), False
    if not isinstance(block, Mapping):
        raise DataError(f"{where}: mount must be a mapping of {', '.join(MOUNT_KEYS)} (degrees)")
    angles = {k: block[k] for k in MOUNT_KEYS if block.get(k) is not None}
    try:
        return Mount(**angles), bool(angles)
    except (ConfigError, DataError) as exc:
        raise DataError(f"{where}: {exc}") from None


@dataclass(frozen=True)
class CanonicalCamera:
    """The one pinhole every frame is warped into (network pixels; level, straight ahead)."""

    fx: float = 240.0
    fy: float = 240.0
    cx: float = 99.5
    cy: float = 12.0

    def __post_init__(self) -> None:
        for name in CANONICAL_KEYS:
            value = _finite(name, getattr(self, name), positive=name in ("fx", "fy"))
            object.__setattr__(self, name, value)

    def intrinsics(self, width: int, height: int) -> Intrinsics:
        """The canonical camera as ``Intrinsics`` of a ``width`` x ``height`` network input."""
        return Intrinsics(self.fx, self.fy, self.cx, self.cy, int(width), int(height))

    def to_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in CANONICAL_KEYS}

    @classmethod
    def from_dict(cls, stored: Mapping) -> CanonicalCamera:
        unknown = sorted(set(stored) - set(CANONICAL_KEYS))
        if unknown:
            raise ConfigError(
                f"camera has unknown keys {unknown}; valid: {', '.join(CANONICAL_KEYS)}", "camera"
            )
        return cls(**{k: stored[k] for k in CANONICAL_KEYS if k in stored})


def _matrix(camera: Intrinsics) -> np.ndarray:
    return np.array(
        [[camera.fx, 0, camera.cx], [0, camera.fy, camera.cy], [0, 0, 1]], dtype=np.float64
    )


@dataclass(frozen=True)
class CameraWarp:
    """The warp of one camera's raw frames into the canonical camera (``build``)."""

    source_size: tuple[int, int]  # (width, height) of the raw frames
    shrink: int  # whole factor the frames are shrunk by (INTER_AREA) before the remap
    map_x: np.ndarray  # (H, W) float32 source column of each network pixel (shrunk frame)
    map_y: np.ndarray
    mount: Mount = Mount()  # the mount the warp was built for

    @classmethod
    def build(
        cls,
        camera: Intrinsics,
        distortion: np.ndarray | None,
        mount: Mount,
        canonical: CanonicalCamera,
        width: int,
        height: int,
        name: str = "the camera",
    ) -> CameraWarp:
        """The warp from ``camera`` (raw frames; ``distortion`` in OpenCV's order or None,
        mounted as ``mount``) to ``canonical`` at ``width`` x ``height``. A ``DataError``
        naming ``name`` when part of the canonical view lies outside the camera's frame."""
        if distortion is not None and not np.all(np.isfinite(distortion)):
            raise DataError(f"{name}: the distortion coefficients must be finite numbers")
        target = canonical.intrinsics(width, height)
        ratio = min(camera.fx / target.fx, camera.fy / target.fy)
        shrink = max(1, int(math.floor(ratio)))
        src = camera
        if shrink > 1:
            src = camera.resize(camera.width // shrink, camera.height // shrink)
        dist = None if distortion is None else np.asarray(distortion, dtype=np.float64)
        map_x, map_y = cv2.initUndistortRectifyMap(
            _matrix(src), dist, mount.rotation().T, _matrix(target), (width, height), cv2.CV_32FC1
        )
        warp = cls((camera.width, camera.height), shrink, map_x, map_y, mount)
        warp._check_covered(src, camera, mount, target, name)
        return warp

    def _check_covered(
        self, src: Intrinsics, camera: Intrinsics, mount: Mount, target: Intrinsics, name: str
    ) -> None:
        """Every network pixel must sample inside the (shrunk) frame."""
        mx, my = self.map_x, self.map_y
        sides = {
            "left": mx < -0.5,
            "right": mx > src.width - 0.5,
            "top": my < -0.5,
            "bottom": my > src.height - 0.5,
        }
        outside = np.logical_or.reduce(list(sides.values())) | ~np.isfinite(mx) | ~np.isfinite(my)
        if not outside.any():
            return
        edges = ", ".join(side for side, mask in sides.items() if mask.any()) or "all"
        have_h, have_v = camera.field_of_view_deg()
        want_h, want_v = target.field_of_view_deg()
        tilt = "level" if mount.level else f"pitch {mount.pitch_deg:g} deg"
        raise DataError(
            f"{name}: its camera ({have_h:.1f} x {have_v:.1f} deg, cx {camera.cx:.1f}, "
            f"cy {camera.cy:.1f} of {camera.width}x{camera.height}, {tilt}) does not cover the "
            f"canonical camera ({want_h:.1f} x {want_v:.1f} deg): {int(outside.sum())} of "
            f"{outside.size} network pixels fall outside its frame ({edges}); give "
            "camera=canonical a narrower view (larger camera.fx / camera.fy, or camera.cy "
            "nearer the middle) or leave this sequence out"
        )

    def check_frame(self, width: int, height: int) -> None:
        if (width, height) != self.source_size:
            w, h = self.source_size
            raise DataError(
                f"a {width}x{height} frame, but the camera's calibration is for {w}x{h} frames"
            )

    def apply(self, image: np.ndarray) -> np.ndarray:
        """The (H, W, 3) canonical view of one raw (H, W, 3) frame (channel order kept)."""
        self.check_frame(image.shape[1], image.shape[0])
        if self.shrink > 1:
            w, h = self.source_size
            size = (w // self.shrink, h // self.shrink)
            image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        return cv2.remap(
            image, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )

    def network_input(self, bgr: np.ndarray) -> np.ndarray:
        """(3, H, W) uint8 RGB network input of one raw BGR frame (the cache's form)."""
        return np.ascontiguousarray(self.apply(bgr)[..., ::-1].transpose(2, 0, 1))
