"""Pinhole camera intrinsics, their crop/resize transforms, and pixel-wise orientation maps.

Conventions
-----------
* Pixel coordinates follow OpenCV: the centre of the top-left pixel is (u, v) = (0, 0),
  u grows to the right (columns), v grows downwards (rows).
* ``orientation_maps`` returns angles in **radians**: theta (horizontal angle, HA) and
  beta (vertical angle, VA) of the ray through each pixel centre, as in the paper:
  ``theta = atan2(u - cx, fx)``, ``beta = atan2(v - cy, fy)``.
* Cropping shifts the principal point; resizing scales focal lengths and maps the principal
  point with OpenCV's pixel-centre convention (``cv2.resize``: a destination pixel centre
  ``u'`` samples the source at ``(u' + 0.5) * sx - 0.5``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from steerlab.errors import DataError


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` x ``height`` pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(math.isfinite(float(v)) for v in values):
            raise DataError(
                f"intrinsics must be finite numbers, got fx={self.fx}, fy={self.fy}, "
                f"cx={self.cx}, cy={self.cy}"
            )
        if not (self.fx > 0 and self.fy > 0):
            raise DataError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        if self.width <= 0 or self.height <= 0:
            raise DataError(f"image size must be positive, got {self.width}x{self.height}")

    @classmethod
    def from_hfov(cls, hfov_deg: float, width: int, height: int) -> Intrinsics:
        """Square pixels, principal point at the image centre, horizontal field of view in degrees.

        With this module's pixel-centre convention the centre is at ``(width - 1) / 2``; the
        released LiVi-Set code instead uses ``cx = width / 2`` (see ``livi_default``).
        """
        fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(fx, fx, (width - 1) / 2.0, (height - 1) / 2.0, width, height)

    def crop(self, top: int, left: int, height: int, width: int) -> Intrinsics:
        """Intrinsics of the sub-image ``img[top:top+height, left:left+width]``."""
        if top < 0 or left < 0 or top + height > self.height or left + width > self.width:
            raise DataError(
                f"crop rows {top}:{top + height}, cols {left}:{left + width} "
                f"is outside the {self.width}x{self.height} image"
            )
        if height <= 0 or width <= 0:
            raise DataError(f"crop must keep at least one pixel, got {width}x{height}")
        return Intrinsics(self.fx, self.fy, self.cx - left, self.cy - top, width, height)

    def resize(self, width: int, height: int) -> Intrinsics:
        """Intrinsics after ``cv2.resize(img, (width, height))`` (pixel-centre convention)."""
        sx = width / self.width
        sy = height / self.height
        return Intrinsics(
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
            width,
            height,
        )

    def field_of_view_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view (degrees) of the whole frame, pixel edges
        included."""
        h = math.atan2(self.cx + 0.5, self.fx) + math.atan2(self.width - 0.5 - self.cx, self.fx)
        v = math.atan2(self.cy + 0.5, self.fy) + math.atan2(self.height - 0.5 - self.cy, self.fy)
        return math.degrees(h), math.degrees(v)

    def as_dict(self) -> dict[str, float | int]:
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "width": self.width,
            "height": self.height,
        }


@dataclass(frozen=True)
class Crop:
    """Rows ``top:bottom`` and columns ``left:right`` of the raw image (Python slice semantics).

    ``bottom``/``right`` may be negative (counted from the end) or ``None`` (to the edge), so the
    authors' PandoraDriving crop ``rows [-433:-10]`` is ``Crop(top=-433, bottom=-10)``.
    """

    top: int | None = None
    bottom: int | None = None
    left: int | None = None
    right: int | None = None

    def bounds(self, height: int, width: int) -> tuple[int, int, int, int]:
        """Absolute (top, bottom, left, right) for an image of this size."""
        r0, r1, _ = slice(self.top, self.bottom).indices(height)
        c0, c1, _ = slice(self.left, self.right).indices(width)
        if r1 <= r0 or c1 <= c0:
            raise DataError(
                f"crop rows [{self.top}:{self.bottom}], cols [{self.left}:{self.right}] "
                f"leaves no pixels of a {width}x{height} image"
            )
        return r0, r1, c0, c1

    def apply_to(self, intrinsics: Intrinsics) -> Intrinsics:
        r0, r1, c0, c1 = self.bounds(intrinsics.height, intrinsics.width)
        return intrinsics.crop(r0, c0, r1 - r0, c1 - c0)

    def apply_to_image(self, image: np.ndarray) -> np.ndarray:
        r0, r1, c0, c1 = self.bounds(image.shape[0], image.shape[1])
        return image[r0:r1, c0:c1]


def orientation_maps(
    intrinsics: Intrinsics, height: int | None = None, width: int | None = None
) -> np.ndarray:
    """(2, H, W) float32 angles in **radians**: [theta (HA), beta (VA)] of each pixel's ray.

    ``height``/``width`` default to the intrinsics' image size; when given they must match it
    (resize the intrinsics first, so the maps describe the pixels the network sees).
    """
    h = intrinsics.height if height is None else height
    w = intrinsics.width if width is None else width
    if (h, w) != (intrinsics.height, intrinsics.width):
        raise DataError(
            f"orientation maps of {w}x{h} requested for intrinsics of a "
            f"{intrinsics.width}x{intrinsics.height} image; call intrinsics.resize({w}, {h}) first"
        )
    u = np.arange(w, dtype=np.float64)
    v = np.arange(h, dtype=np.float64)
    theta = np.arctan2(u - intrinsics.cx, intrinsics.fx)
    beta = np.arctan2(v - intrinsics.cy, intrinsics.fy)
    maps = np.empty((2, h, w), dtype=np.float32)
    maps[0] = theta[None, :]
    maps[1] = beta[:, None]
    return maps


ORIENTATION_NORMS = ("scale", "minmax")

#: Fixed scale of the default ``"scale"`` normalisation: angles are divided by 45 degrees.
ORIENTATION_SCALE_RAD = math.pi / 4


def normalise_orientation_maps(maps: np.ndarray, method: str = "scale") -> np.ndarray:
    """Orientation maps (radians) scaled for the network.

    * ``"scale"`` (default): ``angle / (pi/4)``, so a ray 45 degrees off-axis maps to +-1. The
      same linear map for every camera, so the network can tell a wide lens or an off-centre
      principal point from a normal one, and 0 stays the optical axis.
    * ``"minmax"``: the released code's per-map min-max to [0, 1]. It discards the absolute
      angles (two cameras with different fields of view give near-identical maps).
    """
    if method == "scale":
        return (maps / ORIENTATION_SCALE_RAD).astype(np.float32)
    if method == "minmax":
        out = np.empty_like(maps, dtype=np.float32)
        for i, m in enumerate(maps):
            lo, hi = float(m.min()), float(m.max())
            out[i] = (m - lo) / (hi - lo) if hi > lo else 0.0
        return out
    valid = ", ".join(ORIENTATION_NORMS)
    raise DataError(f"unknown orientation normalisation {method!r}; valid choices: {valid}")


def network_orientation_maps(
    intrinsics: Intrinsics,
    crop: Crop,
    height: int,
    width: int,
    distortion: np.ndarray | None = None,
) -> np.ndarray:
    """Orientation maps (2, height, width), radians, of the pixels the network sees.

    The raw image is cropped by ``crop`` and resized to ``width`` x ``height``. Without
    distortion the maps come from the transformed intrinsics; with distortion each network
    pixel centre is mapped back to its raw pixel and undistorted with OpenCV.
    """
    net = crop.apply_to(intrinsics).resize(width, height)
    if distortion is None or not np.any(distortion):
        return orientation_maps(net)
    import cv2

    r0, r1, c0, c1 = crop.bounds(intrinsics.height, intrinsics.width)
    sx, sy = (c1 - c0) / width, (r1 - r0) / height
    u_raw = (np.arange(width) + 0.5) * sx - 0.5 + c0
    v_raw = (np.arange(height) + 0.5) * sy - 0.5 + r0
    uu, vv = np.meshgrid(u_raw, v_raw)
    k = np.array(
        [[intrinsics.fx, 0, intrinsics.cx], [0, intrinsics.fy, intrinsics.cy], [0, 0, 1]],
        dtype=np.float64,
    )
    pts = np.stack([uu.ravel(), vv.ravel()], axis=1)[:, None, :].astype(np.float64)
    norm = cv2.undistortPoints(pts, k, np.asarray(distortion, dtype=np.float64)).reshape(
        height, width, 2
    )
    maps = np.empty((2, height, width), dtype=np.float32)
    maps[0] = np.arctan(norm[..., 0])
    maps[1] = np.arctan(norm[..., 1])
    return maps
