"""Udacity self-driving car challenge 2 (ROS bag exports), ``dataset=udacity``.

Each recording is a folder with ``interpolated.csv`` (header ``index,timestamp,width,height,
frame_id,filename,angle,torque,speed,lat,long,alt``) and its ``left/``, ``center/``, ``right/``
images (``filename`` is relative to the CSV). ``timestamp`` is in nanoseconds, ``angle`` the
steering-wheel angle in **radians** (converted to degrees here), ``speed`` in m/s. Rows are
filtered by ``frame_id`` (``center_camera`` by default) and ordered by timestamp; each
(recording, camera) is one sequence. A side camera's labels get its ``camera_offset_deg``.
The default crop drops the top 200 rows (sky); no calibration ships with the data, so the
camera is the 60 degree field-of-view assumption unless ``calibration=FILE`` is given.

The final test set (a folder with ``CH2_final_evaluation.csv``: ``frame_id,steering_angle,
public``, images ``center/<frame_id>.jpg``) is read as the labelled test split.

Splits: ``<root>/{train,val,test}/<recording>/`` if those folders exist; otherwise recordings
(``<root>/interpolated.csv`` or ``<root>/<recording>/interpolated.csv``) are assigned whole by a
seeded ratio (into train and val only when an evaluation folder provides the test split).
"""

from __future__ import annotations

import csv
import functools
import math
from pathlib import Path

import numpy as np

from steerlab.data.camera import Crop, Intrinsics
from steerlab.data.problems import DatasetScan, Problem
from steerlab.data.readers.common import (
    LabelParser,
    assign_splits,
    camera_from_options,
    check_split_ratios,
    move_to_split,
    new_scan,
    root_missing,
    split_dirs_if_any,
    subdirs,
)
from steerlab.data.sequence import Sequence
from steerlab.errors import ConfigError

LOG_FILE = "interpolated.csv"
EVALUATION_FILE = "CH2_final_evaluation.csv"
CAMERAS = ("center", "left", "right")
REQUIRED = ("timestamp", "frame_id", "filename", "angle")
DEFAULT_SIZE = (640, 480)


def check_cameras(cameras, offsets: dict | None) -> tuple[tuple[str, ...], dict[str, float]]:
    """Validate the ``cameras`` / ``camera_offset_deg`` options."""
    cams = (cameras,) if isinstance(cameras, str) else tuple(cameras or ())
    if not cams:
        raise ConfigError(f"cameras is empty; choose from: {', '.join(CAMERAS)}", "cameras")
    bad = [c for c in cams if c not in CAMERAS]
    if bad:
        raise ConfigError(f"cameras has {bad}; valid cameras: {', '.join(CAMERAS)}", "cameras")
    offsets = dict(offsets or {})
    unknown = sorted(set(offsets) - set(CAMERAS))
    if unknown:
        raise ConfigError(
            f"camera_offset_deg has unknown keys {unknown}; valid: {', '.join(CAMERAS)}",
            "camera_offset_deg",
        )
    return cams, {c: float(offsets.get(c, 0.0)) for c in CAMERAS}


def read_udacity(
    root: str | Path,
    cameras: tuple[str, ...] | str = ("center",),
    camera_offset_deg: dict[str, float] | None = None,
    crop: Crop = Crop(top=200),
    hfov_deg: float = 60.0,
    calibration: str | Path | None = None,
    split_ratios: tuple[float, float, float] = (0.7, 0.15, 0.15),
    split_seed: int = 0,
) -> DatasetScan:
    """Every recording under ``root`` as sequences by split, with the problems found."""
    cams, offsets = check_cameras(cameras, camera_offset_deg)
    ratios = check_split_ratios(split_ratios)
    root = Path(root)
    scan = new_scan(root, calibration)
    problems = scan.problems

    @functools.cache  # one camera per image size (reads the calibration file once)
    def camera(width: int, height: int):
        return camera_from_options(calibration, hfov_deg, width, height)

    if root_missing(root, problems):
        return scan
    split_dirs = split_dirs_if_any(root, problems)
    if split_dirs is not None:
        for split, folder in split_dirs.items():
            for rec in _recordings(folder):
                seqs = _read_recording(rec, cams, offsets, problems, scan.files)
                move_to_split(seqs, split, problems)
                scan.splits[split] += seqs
    else:
        recordings = _recordings(root)
        if not recordings:
            problems.append(
                Problem(str(root), f"no {LOG_FILE} or {EVALUATION_FILE} in it or its sub-folders")
            )
        groups: dict[str, list[Sequence]] = {}
        evaluation: list[Sequence] = []
        for rec in recordings:
            seqs = _read_recording(rec, cams, offsets, problems, scan.files)
            if (rec / EVALUATION_FILE).is_file() and not (rec / LOG_FILE).is_file():
                evaluation += seqs
            elif seqs:
                groups[rec.name] = seqs
        if evaluation:
            ratios = (ratios[0], ratios[1], 0.0)
        scan.splits = assign_splits(groups, ratios, split_seed, problems)
        move_to_split(evaluation, "test", problems)
        scan.splits["test"] += evaluation
    for seq in scan.sequences:
        seq.intrinsics, seq.distortion = camera(seq.intrinsics.width, seq.intrinsics.height)
        seq.crop = crop
    return scan


def _recordings(folder: Path) -> list[Path]:
    def is_recording(d: Path) -> bool:
        return (d / LOG_FILE).is_file() or (d / EVALUATION_FILE).is_file()

    if is_recording(folder):
        return [folder]
    return [d for d in subdirs(folder) if is_recording(d)]


def _read_recording(
    rec: Path,
    cams: tuple[str, ...],
    offsets: dict[str, float],
    problems: list[Problem],
    files: list[Path],
) -> list[Sequence]:
    if (rec / LOG_FILE).is_file():
        files.append(rec / LOG_FILE)
        return _read_log(rec, cams, offsets, problems)
    files.append(rec / EVALUATION_FILE)
    seq = _read_evaluation(rec, problems)
    return [] if seq is None else [seq]


def _read_csv(path: Path, labels: LabelParser, required: tuple[str, ...]):
    with open(path, newline="", encoding="utf-8-sig", errors="replace") as fh:  # BOM accepted
        reader = csv.reader(fh)
        header = [h.strip() for h in next(reader, [])]
        missing = [c for c in required if c not in header]
        if missing:
            labels.problem(
                f"header lacks {', '.join(missing)}; found {', '.join(header) or 'nothing'}",
                line=1,
            )
            return None, []
        rows = [
            (ln, [c.strip() for c in row])
            for ln, row in enumerate(reader, start=2)
            if row and any(c.strip() for c in row)
        ]
    return {k: i for i, k in enumerate(header)}, rows


def _read_log(
    rec: Path, cams: tuple[str, ...], offsets: dict[str, float], problems: list[Problem]
) -> list[Sequence]:
    path = rec / LOG_FILE
    col, rows = _read_csv(path, LabelParser(path, rec.name, problems), REQUIRED)
    if col is None:
        return []

    def get(row: list[str], key: str) -> str:
        j = col.get(key)
        return row[j] if j is not None and j < len(row) else ""

    out = []
    for cam in cams:
        name = rec.name if len(cams) == 1 else f"{rec.name}/{cam}"
        labels = LabelParser(path, name, problems)
        mine = [(ln, r) for ln, r in rows if get(r, "frame_id") == f"{cam}_camera"]
        if not mine:
            labels.problem(f"no {cam}_camera rows")
            continue
        mine.sort(key=lambda item: _time_key(get(item[1], "timestamp")))  # time order

        def column(key: str, rows=mine, labels=labels) -> np.ndarray:
            return np.array(
                [labels.number(get(r, key), key, ln, i) for i, (ln, r) in enumerate(rows)]
            )

        for i, (ln, row) in enumerate(mine):
            if len(row) != len(col):
                labels.problem(f"{len(row)} fields, header has {len(col)}", ln, [i])
        stamps = column("timestamp")
        lines = [ln for ln, _ in mine]
        labels.timestamps(stamps, lines, "timestamp")
        extras = {"speed_mps": column("speed").astype(np.float32)} if "speed" in col else {}
        out.append(
            _sequence(
                name,
                [rec / get(r, "filename") for _, r in mine],
                stamps * 1e-9,
                np.degrees(column("angle")) + offsets[cam],
                extras,
                [f"{path}:{ln}" for ln in lines],
                *_size(get(mine[0][1], "width"), get(mine[0][1], "height")),
            )
        )
    return out


def _time_key(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.inf


def _read_evaluation(rec: Path, problems: list[Problem]) -> Sequence | None:
    path = rec / EVALUATION_FILE
    labels = LabelParser(path, rec.name, problems)
    col, rows = _read_csv(path, labels, ("frame_id", "steering_angle"))
    if col is None:
        return None
    if not rows:
        labels.problem("no frames (only a header line)")
        return None
    frame_ids, angles, lines = [], [], []
    for i, (ln, row) in enumerate(rows):
        if len(row) != len(col):
            labels.problem(f"{len(row)} fields, header has {len(col)}", ln, [i])
        fid = row[col["frame_id"]] if col["frame_id"] < len(row) else ""
        j = col["steering_angle"]
        frame_ids.append(fid)
        angles.append(labels.number(row[j] if j < len(row) else "", "steering_angle", ln, i))
        lines.append(ln)
    stamps = np.array([labels.number(f, "frame_id", lines[i], i) for i, f in enumerate(frame_ids)])
    labels.timestamps(stamps, lines, "frame_id")
    return _sequence(
        rec.name,
        [rec / "center" / f"{f}.jpg" for f in frame_ids],
        stamps * 1e-9,
        np.degrees(np.array(angles)),
        {},
        [f"{path}:{ln}" for ln in lines],
        *DEFAULT_SIZE,
    )


def _size(width: str, height: str) -> tuple[int, int]:
    try:
        return int(float(width)), int(float(height))
    except ValueError:
        return DEFAULT_SIZE


def _sequence(name, paths, stamps, steering, extras, sources, width, height) -> Sequence:
    return Sequence(
        name=name,
        split="",
        image_paths=paths,
        timestamps_s=np.asarray(stamps, dtype=np.float64),
        steering_deg=np.asarray(steering, dtype=np.float32),
        # the image size; the camera model is set by read_udacity once splits are known
        intrinsics=Intrinsics(1.0, 1.0, 0.0, 0.0, width, height),
        extras=extras,
        sources=sources,
    )
