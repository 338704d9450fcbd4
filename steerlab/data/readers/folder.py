"""steerlab's own generic recording format (``dataset=folder``; the simulator writes it too).

Layout::

    <root>/<split>/<sequence>/calibration.yaml
    <root>/<split>/<sequence>/frames.csv
    <root>/<split>/<sequence>/images/<file>

``<split>`` is ``train``, ``val`` or ``test``. Without split folders, the sequence folders sit
directly under ``<root>`` and are split by sequence with a seeded ratio.

``frames.csv`` has a header line. Required columns: ``image`` (file name under ``images/``),
``timestamp_s`` (seconds, increasing). ``steering_deg`` (steering-wheel angle in degrees,
negative = left) is required for a labelled sequence; a split without that column is
unlabelled. Optional: ``frame`` (integer index), ``speed_mps``, ``throttle``, ``brake``.

``calibration.yaml``: ``fx, fy, cx, cy`` (pixels), ``width, height`` (the image size they apply
to), optional ``distortion: [k1, k2, p1, p2, k3]`` (OpenCV order).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

import cv2
import numpy as np
import yaml

from steerlab.data.camera import Crop, Intrinsics
from steerlab.data.sequence import SPLITS, Sequence, split_by_ratio
from steerlab.errors import DataError

FRAMES_FILE = "frames.csv"
CALIBRATION_FILE = "calibration.yaml"
IMAGES_DIR = "images"
REQUIRED_COLUMNS = ("image", "timestamp_s")
OPTIONAL_SIGNALS = ("speed_mps", "throttle", "brake")


# --------------------------------------------------------------------------- calibration files
def read_calibration(path: Path) -> tuple[Intrinsics, np.ndarray | None]:
    """Intrinsics and optional distortion coefficients from a calibration YAML."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: calibration file not found") from None
    except yaml.YAMLError as exc:
        raise DataError(f"{path}: not valid YAML ({exc})") from None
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
    dist = data.get("distortion")
    if dist is not None:
        dist = np.asarray(dist, dtype=np.float64).reshape(-1)
        if dist.size not in (4, 5, 8, 12, 14):
            raise DataError(
                f"{path}: distortion has {dist.size} values; OpenCV takes 4, 5, 8, 12 or 14 "
                "(k1, k2, p1, p2[, k3[, ...]])"
            )
        if not np.any(dist):
            dist = None
    return intr, dist


def write_calibration(
    path: Path, intrinsics: Intrinsics, distortion: Iterable[float] | None = None, **extra
) -> None:
    data: dict = {
        k: (float(v) if isinstance(v, float) else v) for k, v in intrinsics.as_dict().items()
    }
    if distortion is not None:
        data["distortion"] = [float(x) for x in distortion]
    data.update(extra)
    Path(path).write_text(yaml.safe_dump(data, sort_keys=False))


# --------------------------------------------------------------------------- writing sequences
def write_sequence(
    seq_dir: Path,
    images: Iterable[np.ndarray],
    frames: Mapping[str, np.ndarray | list],
    intrinsics: Intrinsics,
    distortion: Iterable[float] | None = None,
    jpeg_quality: int = 95,
    calibration_extra: Mapping | None = None,
) -> Path:
    """Write one sequence: RGB uint8 images (H, W, 3) as JPEGs, ``frames.csv`` and the calibration.

    ``frames`` holds per-frame columns (at least ``timestamp_s``; usually ``steering_deg``);
    the ``frame`` and ``image`` columns are added here.
    """
    seq_dir = Path(seq_dir)
    (seq_dir / IMAGES_DIR).mkdir(parents=True, exist_ok=True)
    names = []
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
    for i, img in enumerate(images):
        if img.shape[:2] != (intrinsics.height, intrinsics.width):
            raise DataError(
                f"{seq_dir}: frame {i} is {img.shape[1]}x{img.shape[0]}, calibration says "
                f"{intrinsics.width}x{intrinsics.height}"
            )
        name = f"{i:06d}.jpg"
        if not cv2.imwrite(str(seq_dir / IMAGES_DIR / name), img[..., ::-1], params):
            raise DataError(f"{seq_dir / IMAGES_DIR / name}: could not write image")
        names.append(name)
    columns = {k: list(v) for k, v in frames.items()}
    for k, v in columns.items():
        if len(v) != len(names):
            raise DataError(f"{seq_dir}: column {k} has {len(v)} values for {len(names)} images")
    header = ["frame", "image", *[k for k in columns if k not in ("frame", "image")]]
    with open(seq_dir / FRAMES_FILE, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i, name in enumerate(names):
            w.writerow([i, name, *[_fmt(columns[k][i]) for k in header[2:]]])
    write_calibration(
        seq_dir / CALIBRATION_FILE, intrinsics, distortion, **(calibration_extra or {})
    )
    return seq_dir


def _fmt(x) -> str:
    return f"{float(x):.6f}" if isinstance(x, (float, np.floating)) else str(x)


# --------------------------------------------------------------------------- reading
def read_sequence(seq_dir: Path, split: str, name: str, crop: Crop) -> Sequence:
    seq_dir = Path(seq_dir)
    intr, dist = read_calibration(seq_dir / CALIBRATION_FILE)
    path = seq_dir / FRAMES_FILE
    if not path.is_file():
        raise DataError(f"{path}: frames file not found")
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise DataError(f"{path}: empty file; expected a header line")
        header = [h.strip() for h in header]
        missing = [c for c in REQUIRED_COLUMNS if c not in header]
        if missing:
            raise DataError(
                f"{path}:1: header lacks {', '.join(missing)}; found {', '.join(header)}"
            )
        rows = []
        for lineno, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(header):
                raise DataError(f"{path}:{lineno}: {len(row)} fields, header has {len(header)}")
            rows.append((lineno, dict(zip(header, (c.strip() for c in row), strict=True))))
    if not rows:
        raise DataError(f"{path}: no frames")

    def column(key: str) -> np.ndarray:
        out = np.empty(len(rows), dtype=np.float64)
        for i, (lineno, row) in enumerate(rows):
            try:
                out[i] = float(row[key])
            except ValueError:
                raise DataError(f"{path}:{lineno}: {key}={row[key]!r} is not a number") from None
            if not np.isfinite(out[i]):
                raise DataError(f"{path}:{lineno}: {key}={row[key]!r} is not finite")
        return out

    timestamps = column("timestamp_s")
    bad = np.nonzero(np.diff(timestamps) <= 0)[0]
    if bad.size:
        lineno = rows[bad[0] + 1][0]
        raise DataError(f"{path}:{lineno}: timestamp_s does not increase")
    steering = column("steering_deg").astype(np.float32) if "steering_deg" in header else None
    extras = {k: column(k).astype(np.float32) for k in OPTIONAL_SIGNALS if k in header}
    images = [seq_dir / IMAGES_DIR / row["image"] for _, row in rows]
    for (lineno, row), img in zip(rows, images, strict=True):
        if not img.is_file():
            raise DataError(f"{path}:{lineno}: image {row['image']!r} not found in {img.parent}")
    return Sequence(
        name=name,
        split=split,
        image_paths=images,
        timestamps_s=timestamps,
        steering_deg=steering,
        intrinsics=intr,
        crop=crop,
        distortion=dist,
        extras=extras,
    )


def _sequence_dirs(folder: Path) -> list[Path]:
    return sorted(
        (p for p in folder.iterdir() if p.is_dir() and (p / FRAMES_FILE).is_file()),
        key=lambda p: _natural_key(p.name),
    )


def _natural_key(name: str) -> tuple:
    return (0, int(name), "") if name.isdigit() else (1, 0, name)


def read_folder_dataset(
    root: Path,
    crop: Crop = Crop(),
    split_ratios: tuple[float, float, float] = (0.7, 0.15, 0.15),
    split_seed: int = 0,
) -> dict[str, list[Sequence]]:
    """All sequences under ``root`` by split (``train``/``val``/``test``)."""
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"dataset root {root} does not exist or is not a folder")
    split_dirs = {s: root / s for s in SPLITS if (root / s).is_dir()}
    out: dict[str, list[Sequence]] = {s: [] for s in SPLITS}
    if split_dirs:
        for split, folder in split_dirs.items():
            for d in _sequence_dirs(folder):
                out[split].append(read_sequence(d, split, f"{split}/{d.name}", crop))
    else:
        dirs = {d.name: d for d in _sequence_dirs(root)}
        for split, names in split_by_ratio(list(dirs), split_ratios, split_seed).items():
            out[split] = [read_sequence(dirs[n], split, n, crop) for n in names]
    if not any(out.values()):
        raise DataError(
            f"{root}: no sequences found (expected <split>/<sequence>/{FRAMES_FILE} "
            f"or <sequence>/{FRAMES_FILE})"
        )
    return out


def dataset_fingerprint_files(root: Path) -> list[tuple[str, int, int]]:
    """(relative path, size, mtime_ns) of every file under ``root``: what a cache key depends on."""
    root = Path(root)
    out = []
    for dirpath, _, files in os.walk(root):
        for f in files:
            p = Path(dirpath) / f
            st = p.stat()
            out.append((str(p.relative_to(root)), st.st_size, st.st_mtime_ns))
    out.sort()
    return out
