"""steerlab's own generic recording format (``dataset=folder``; the simulator writes it too).

Layout::

    <root>/<split>/<sequence>/calibration.yaml
    <root>/<split>/<sequence>/frames.csv
    <root>/<split>/<sequence>/images/<file>

``<split>`` is ``train``, ``val`` or ``test``. Without split folders, the sequence folders sit
directly under ``<root>`` and are split by sequence with a seeded ratio.

``frames.csv`` has a header line. Required columns: ``image`` (file name under ``images/``),
``timestamp_s`` (seconds, increasing). ``steering_deg`` (steering-wheel angle in degrees,
negative = left, within +-720: ``data.frame_checks.MAX_STEERING_DEG``) is required in the train and
val splits (a sequence there without it is a problem of that sequence: an error, or left out
and counted with ``on_bad_frame=skip``); a test sequence without it is unlabelled.
Optional: ``frame`` (integer index), ``speed_mps``, ``throttle``, ``brake``, and
``expert_deg`` (the noise-free command of the expert that drove, degrees: the simulator writes
it; an empty or unreadable cell is a frame without one, never a problem of the frame).

``calibration.yaml``: ``fx, fy, cx, cy`` (pixels), ``width, height`` (the image size they apply
to), optional ``distortion: [k1, k2, p1, p2, k3]`` (OpenCV order); any other key is kept as
the sequence's ``metadata`` (the simulator's ``mount:`` and ``sim:`` blocks).
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping
from pathlib import Path

import cv2
import numpy as np

from steerlab.data.calibration import read_calibration_file, write_calibration
from steerlab.data.camera import Crop, Intrinsics
from steerlab.data.problems import DatasetScan, Problem
from steerlab.data.readers.common import (
    LabelParser,
    check_split_ratios,
    file_problem,
    root_missing,
    subdirs,
)
from steerlab.data.sequence import SPLITS, Sequence, split_by_ratio
from steerlab.errors import DataError

FRAMES_FILE = "frames.csv"
CALIBRATION_FILE = "calibration.yaml"
IMAGES_DIR = "images"
REQUIRED_COLUMNS = ("image", "timestamp_s")
OPTIONAL_SIGNALS = ("speed_mps", "throttle", "brake")
EXPERT_COLUMN = "expert_deg"
#: the splits whose sequences must be labelled (a test split may be unlabelled)
LABELLED_SPLITS = ("train", "val")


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
        ok, encoded = cv2.imencode(".jpg", img[..., ::-1], params)
        if not ok:
            raise DataError(f"{seq_dir / IMAGES_DIR / name}: OpenCV could not encode the image")
        # written by Python, not cv2.imwrite: a full disk is an OSError that says so
        (seq_dir / IMAGES_DIR / name).write_bytes(encoded.tobytes())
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
def read_sequence(
    seq_dir: Path, split: str, name: str, crop: Crop, problems: list[Problem]
) -> Sequence | None:
    """One sequence folder; problems are appended to ``problems`` (None if it is unreadable)."""
    seq_dir = Path(seq_dir)
    path = seq_dir / FRAMES_FILE
    try:
        intr, dist, metadata = read_calibration_file(seq_dir / CALIBRATION_FILE)
    except DataError as exc:
        problems.append(file_problem(seq_dir / CALIBRATION_FILE, exc, name))
        intr, dist, metadata = None, None, {}
    labels = LabelParser(path, name, problems)
    with open(path, newline="", encoding="utf-8-sig", errors="replace") as fh:  # a BOM is accepted
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            labels.problem("empty file; expected a header line")
            return None
        header = [h.strip() for h in header]
        missing = [c for c in REQUIRED_COLUMNS if c not in header]
        if missing:
            labels.problem(f"header lacks {', '.join(missing)}; found {', '.join(header)}", line=1)
            return None
        rows: list[tuple[int, list[str]]] = [
            (lineno, [c.strip() for c in row])
            for lineno, row in enumerate(reader, start=2)
            if row and any(c.strip() for c in row)
        ]
    if not rows:
        labels.problem("no frames (only a header line)")
        return None
    col = {k: i for i, k in enumerate(header)}
    lines = [lineno for lineno, _ in rows]
    for i, (lineno, row) in enumerate(rows):
        if len(row) != len(header):
            labels.problem(f"{len(row)} fields, header has {len(header)}", lineno, [i])

    def field(row: list[str], key: str) -> str:
        j = col[key]
        return row[j] if j < len(row) else ""

    def column(key: str) -> np.ndarray:
        return np.array(
            [labels.number(field(row, key), key, ln, i) for i, (ln, row) in enumerate(rows)]
        )

    timestamps = column("timestamp_s")
    labels.timestamps(timestamps, lines, "timestamp_s")
    with np.errstate(over="ignore"):  # beyond float32: infinite, named by data.frame_checks
        steering = column("steering_deg").astype(np.float32) if "steering_deg" in col else None
    if steering is None and split in LABELLED_SPLITS:  # never trained on without a word
        labels.problem(
            f"header lacks steering_deg, which a {split} sequence needs (found "
            f"{', '.join(header)}); add the column, or pass dataset.on_bad_frame=skip to leave "
            "the sequence out (counted in data/dropped_frames)",
            line=1,
        )
    extras = {k: column(k).astype(np.float32) for k in OPTIONAL_SIGNALS if k in col}
    expert = (
        _reference([field(r, EXPERT_COLUMN) for _, r in rows]) if EXPERT_COLUMN in col else None
    )
    if intr is None:
        return None
    return Sequence(
        name=name,
        split=split,
        image_paths=[seq_dir / IMAGES_DIR / field(row, "image") for _, row in rows],
        timestamps_s=timestamps,
        steering_deg=steering,
        intrinsics=intr,
        crop=crop,
        distortion=dist,
        extras=extras,
        sources=[f"{path}:{ln}" for ln in lines],
        expert_deg=expert,
        metadata=metadata,
    )


def _reference(texts: list[str]) -> np.ndarray:
    """An optional reference column (``expert_deg``) as float32: NaN for a cell that is empty,
    not a number or not finite (a frame without a value; not a problem of the frame)."""
    out = np.full(len(texts), np.nan, dtype=np.float32)
    for i, text in enumerate(texts):
        try:
            out[i] = float(text)
        except ValueError:
            continue
    out[~np.isfinite(out)] = np.nan
    return out


def sequence_dirs(folder: Path, problems: list[Problem], prefix: str) -> list[Path]:
    """The sequence folders (those with a frames file) in ``folder``; a folder without one is a
    problem named ``prefix + its name``."""
    out = []
    for d in subdirs(folder):
        if (d / FRAMES_FILE).is_file():
            out.append(d)
        else:
            problems.append(
                Problem(str(d / FRAMES_FILE), "frames file not found", None, prefix + d.name)
            )
    return out


def read_folder_dataset(
    root: Path,
    crop: Crop = Crop(),
    split_ratios: tuple[float, float, float] = (0.7, 0.15, 0.15),
    split_seed: int = 0,
) -> DatasetScan:
    """All sequences under ``root`` by split (``train``/``val``/``test``), and their problems."""
    split_ratios = check_split_ratios(split_ratios)
    root = Path(root)
    problems: list[Problem] = []
    out: dict[str, list[Sequence]] = {s: [] for s in SPLITS}
    scan = DatasetScan(root, out, problems)
    if root_missing(root, problems):
        return scan
    split_dirs = {s: root / s for s in SPLITS if (root / s).is_dir()}
    if split_dirs:
        for split in SPLITS:
            if split not in split_dirs:
                problems.append(Problem(str(root / split), f"missing split folder {split}/"))
                continue
            for d in sequence_dirs(split_dirs[split], problems, f"{split}/"):
                scan.files += [d / FRAMES_FILE, d / CALIBRATION_FILE]
                seq = read_sequence(d, split, f"{split}/{d.name}", crop, problems)
                if seq is not None:
                    out[split].append(seq)
    else:
        dirs = {d.name: d for d in sequence_dirs(root, problems, "")}
        if not dirs:
            problems.append(
                Problem(
                    str(root),
                    f"no sequences found (expected <split>/<sequence>/{FRAMES_FILE} "
                    f"or <sequence>/{FRAMES_FILE})",
                )
            )
        for split, names in split_by_ratio(list(dirs), split_ratios, split_seed).items():
            for n in names:
                scan.files += [dirs[n] / FRAMES_FILE, dirs[n] / CALIBRATION_FILE]
                seq = read_sequence(dirs[n], split, n, crop, problems)
                if seq is not None:
                    out[split].append(seq)
    return scan
