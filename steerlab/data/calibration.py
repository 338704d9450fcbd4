"""Calibration files: a camera's intrinsics (``fx, fy, cx, cy`` in pixels, ``width, height``
the image size they apply to) and optional distortion (``distortion: [k1, k2, p1, p2, k3]``,
OpenCV order), as YAML. The folder format keeps one per sequence; ``dataset.calibration``,
``steerlab.calibrate`` and ``steerlab.predict`` read or write the same file."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import yaml

from steerlab.data.camera import Intrinsics
from steerlab.errors import DataError
from steerlab.files import write_text

#: the keys of a calibration YAML that describe the camera; any other key is metadata
#: (``read_calibration_file``; e.g. the simulator's ``mount:`` and ``sim:`` blocks)
CAMERA_KEYS = ("fx", "fy", "cx", "cy", "width", "height", "distortion")


def read_calibration(path: Path) -> tuple[Intrinsics, np.ndarray | None]:
    """Intrinsics and optional distortion coefficients from a calibration YAML.

    Raises ``DataError`` naming the file; readers turn it into a ``Problem`` of the sequence.
    """
    intr, dist, _ = read_calibration_file(path)
    return intr, dist


def read_calibration_file(path: Path) -> tuple[Intrinsics, np.ndarray | None, dict]:
    """``read_calibration`` and the file's other keys (not ``CAMERA_KEYS``), as a dict:
    what a writer added with ``write_calibration(..., **extra)``."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: calibration file not found") from None
    except yaml.YAMLError as exc:
        raise DataError(f"{path}: not valid YAML ({exc})") from None
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a calibration YAML (not text)") from None
    except IsADirectoryError:
        raise DataError(f"{path}: is a folder, not a calibration file") from None
    if not isinstance(data, Mapping):
        raise DataError(f"{path}: expected a mapping with fx, fy, cx, cy, width, height")
    missing = [k for k in ("fx", "fy", "cx", "cy", "width", "height") if k not in data]
    if missing:
        raise DataError(
            f"{path}: missing {', '.join(missing)} (need fx, fy, cx, cy, width, height)"
        )
    try:
        intr = Intrinsics(
            float(data["fx"]),
            float(data["fy"]),
            float(data["cx"]),
            float(data["cy"]),
            int(data["width"]),
            int(data["height"]),
        )
    except (TypeError, ValueError) as exc:
        raise DataError(f"{path}: {exc}") from None
    if not (-0.5 <= intr.cx <= intr.width - 0.5 and -0.5 <= intr.cy <= intr.height - 0.5):
        raise DataError(
            f"{path}: the principal point (cx={intr.cx:g}, cy={intr.cy:g}) is outside the "
            f"{intr.width}x{intr.height} image; cx and cy are pixels of that image (were they "
            "written for another image size?)"
        )
    dist = data.get("distortion")
    if dist is not None:
        try:
            dist = np.asarray(dist, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise DataError(f"{path}: distortion must be a list of numbers") from None
        if not np.all(np.isfinite(dist)):
            raise DataError(f"{path}: distortion must be finite numbers, got {dist.tolist()}")
        if dist.size not in (4, 5, 8, 12, 14):
            raise DataError(
                f"{path}: distortion has {dist.size} values; OpenCV takes 4, 5, 8, 12 or 14 "
                "(k1, k2, p1, p2[, k3[, ...]])"
            )
        if not np.any(dist):
            dist = None
    return intr, dist, {str(k): v for k, v in data.items() if k not in CAMERA_KEYS}


def write_calibration(
    path: Path, intrinsics: Intrinsics, distortion: Iterable[float] | None = None, **extra
) -> None:
    data: dict = {
        k: (float(v) if isinstance(v, float) else v) for k, v in intrinsics.as_dict().items()
    }
    if distortion is not None:
        data["distortion"] = [float(x) for x in distortion]
    data.update(extra)
    write_text(path, yaml.safe_dump(data, sort_keys=False), "the calibration")
