"""Udacity's driving simulator recordings, ``dataset=udacity_sim``.

Each recording is a folder with ``driving_log.csv`` (``center,left,right,steering,throttle,
brake,speed``; with or without that header line) and ``IMG/``. Image paths in the log are often
absolute paths from the recording machine (Windows or POSIX): they are resolved by file name
against the ``IMG/`` folder beside the CSV. ``steering`` is normalised to [-1, 1] with 1 = 25
degrees (converted to degrees here); ``speed`` is in mph (converted to m/s); images are 320x160
at about 15 Hz. A side camera's labels get its ``camera_offset_deg`` (the usual 0.2 normalised
units = 5 degrees, towards the lane centre).

Timestamps come from the simulator's file names (``center_2016_12_01_13_30_48_287.jpg``), or
frame number / ``frame_rate_hz`` when a name has none. A recording is split into sequences where
the clock jumps by more than ``max_gap_s`` (recording paused), and into chunks of at most
``chunk_frames`` frames, which are the units assigned to train/val/test by a seeded ratio (unless
``<root>/{train,val,test}/`` folders say which recording belongs where).
"""

from __future__ import annotations

import csv
import re
from datetime import datetime
from pathlib import Path

import numpy as np

from steerlab.data.camera import Crop, Intrinsics
from steerlab.data.problems import DatasetScan, Problem
from steerlab.data.readers.common import (
    LabelParser,
    assign_splits,
    camera_from_options,
    check_split_ratios,
    chunk_problems,
    new_scan,
    root_missing,
    slice_sequence,
    split_dirs_if_any,
    subdirs,
    text_lines,
)
from steerlab.data.readers.udacity import check_cameras
from steerlab.data.sequence import Sequence
from steerlab.errors import ConfigError

LOG_FILE = "driving_log.csv"
IMAGES_DIR = "IMG"
COLUMNS = ("center", "left", "right", "steering", "throttle", "brake", "speed")
FULL_LOCK_DEG = 25.0
MPH_TO_MPS = 0.44704
IMAGE_SIZE = (320, 160)
_STAMP = re.compile(r"(\d{4})_(\d{2})_(\d{2})_(\d{2})_(\d{2})_(\d{2})_(\d{1,3})")


def image_timestamp_s(name: str) -> float | None:
    """Seconds since the epoch (clock of the recording machine) from a simulator file name."""
    m = _STAMP.search(name)
    if m is None:
        return None
    y, mo, d, h, mi, s, ms = (int(g) for g in m.groups())
    try:
        return datetime(y, mo, d, h, mi, s).timestamp() + int(m.group(7).ljust(3, "0")) / 1000
    except ValueError:
        return None


def file_name(recorded: str) -> str:
    """The file name of a recorded path, whether it was written on Windows or POSIX."""
    return re.split(r"[\\/]", recorded.strip())[-1]


def read_udacity_sim(
    root: str | Path,
    cameras: tuple[str, ...] | str = ("center",),
    camera_offset_deg: dict[str, float] | None = None,
    crop: Crop = Crop(top=60, bottom=-25),
    hfov_deg: float = 60.0,
    calibration: str | Path | None = None,
    frame_rate_hz: float = 15.0,
    max_gap_s: float = 1.0,
    chunk_frames: int | None = 300,
    split_ratios: tuple[float, float, float] = (0.7, 0.15, 0.15),
    split_seed: int = 0,
) -> DatasetScan:
    """Every recording under ``root`` as sequences by split, with the problems found."""
    cams, offsets = check_cameras(
        cameras, {"left": 5.0, "right": -5.0} if camera_offset_deg is None else camera_offset_deg
    )
    ratios = check_split_ratios(split_ratios)
    if chunk_frames is not None and int(chunk_frames) < 1:
        raise ConfigError(f"chunk_frames={chunk_frames} must be >= 1 or null", "chunk_frames")
    intrinsics, distortion = camera_from_options(calibration, hfov_deg, *IMAGE_SIZE)
    root = Path(root)
    scan = new_scan(root, calibration)
    problems = scan.problems
    if root_missing(root, problems):
        return scan
    split_dirs = split_dirs_if_any(root, problems)

    def read(rec: Path, prefix: str) -> dict[str, list[Sequence]]:
        scan.files.append(rec / LOG_FILE)
        name = prefix + (rec.name if rec != root else root.name)
        pieces = _read_log(rec, name, cams, offsets, frame_rate_hz, problems)
        groups = _pieces(pieces, name, max_gap_s, chunk_frames, problems)
        for seqs in groups.values():
            for seq in seqs:
                seq.intrinsics, seq.distortion, seq.crop = intrinsics, distortion, crop
        return groups

    if split_dirs is not None:
        for split, folder in split_dirs.items():
            for rec in _recordings(folder):
                for seqs in read(rec, f"{split}/").values():
                    for seq in seqs:
                        seq.split = split
                        scan.splits[split].append(seq)
        return scan
    recordings = _recordings(root)
    if not recordings:
        problems.append(Problem(str(root), f"no {LOG_FILE} in it or its sub-folders"))
    groups: dict[str, list[Sequence]] = {}
    for rec in recordings:
        groups.update(read(rec, ""))
    scan.splits = assign_splits(groups, ratios, split_seed, problems)
    return scan


def _recordings(folder: Path) -> list[Path]:
    if (folder / LOG_FILE).is_file():
        return [folder]
    return [d for d in subdirs(folder) if (d / LOG_FILE).is_file()]


def _read_log(
    rec: Path,
    name: str,
    cams: tuple[str, ...],
    offsets: dict[str, float],
    frame_rate_hz: float,
    problems: list[Problem],
) -> list[tuple[str, Sequence]]:
    """One sequence per camera (named ``name`` or ``name/<camera>``), in the log's order."""
    path = rec / LOG_FILE
    lines = text_lines(path)
    rows = [(ln, [c.strip() for c in next(csv.reader([text]), [])]) for ln, text in lines]
    rows = [(ln, r) for ln, r in rows if any(r)]
    if rows and rows[0][1][:1] == ["center"]:
        rows = rows[1:]  # the header line some exports have
    img_dir = rec / IMAGES_DIR
    if not img_dir.is_dir():
        problems.append(Problem(str(img_dir), f"image folder {IMAGES_DIR}/ not found", None, name))
    out = []
    for cam in cams:
        seq_name = name if len(cams) == 1 else f"{name}/{cam}"
        labels = LabelParser(path, seq_name, problems)
        if not rows:
            labels.problem("no frames")
            continue
        j = COLUMNS.index(cam)
        values = {k: np.full(len(rows), np.nan) for k in ("steering", "throttle", "brake", "speed")}
        stamps = np.full(len(rows), np.nan)
        paths = []
        for i, (ln, row) in enumerate(rows):
            if len(row) != len(COLUMNS):
                labels.problem(
                    f"{len(row)} fields, expected {len(COLUMNS)} ({','.join(COLUMNS)})", ln, [i]
                )
            image = file_name(row[j]) if j < len(row) else ""
            paths.append(img_dir / image)
            for k in values:
                c = COLUMNS.index(k)
                if c < len(row):
                    values[k][i] = labels.number(row[c], k, ln, i)
            t = image_timestamp_s(image)
            stamps[i] = i / float(frame_rate_hz) if t is None else t
        line_numbers = [ln for ln, _ in rows]
        labels.timestamps(stamps, line_numbers, "image time")
        seq = Sequence(
            name=seq_name,
            split="",
            image_paths=paths,
            timestamps_s=stamps,
            steering_deg=(values["steering"] * FULL_LOCK_DEG + offsets[cam]).astype(np.float32),
            intrinsics=Intrinsics(1.0, 1.0, 0.0, 0.0, *IMAGE_SIZE),  # set by the caller
            extras={
                "throttle": values["throttle"].astype(np.float32),
                "brake": values["brake"].astype(np.float32),
                "speed_mps": (values["speed"] * MPH_TO_MPS).astype(np.float32),
            },
            sources=[f"{path}:{ln}" for ln in line_numbers],
        )
        out.append((cam, seq))
    return out


def _pieces(
    seqs: list[tuple[str, Sequence]],
    name: str,
    max_gap_s: float,
    chunk_frames: int | None,
    problems: list[Problem],
) -> dict[str, list[Sequence]]:
    """Split each camera's sequence of recording ``name`` at clock gaps and into chunks; the
    cameras' chunks of one stretch of time share a group (so they land in the same split)."""
    groups: dict[str, list[Sequence]] = {}
    multi = len(seqs) > 1
    for cam, seq in seqs:
        cuts = [0, *(np.flatnonzero(np.abs(np.diff(seq.timestamps_s)) > max_gap_s) + 1), len(seq)]
        spans = []
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            step = int(chunk_frames) if chunk_frames else b - a
            spans += [(int(c), int(min(c + step, b))) for c in range(a, b, step)]
        if len(spans) == 1:
            groups.setdefault(name, []).append(seq)
            continue
        keys = [f"{name}/part{k:03d}" for k in range(len(spans))]
        chunks = [
            (key + (f"/{cam}" if multi else ""), a, b)
            for key, (a, b) in zip(keys, spans, strict=True)
        ]
        problems[:] = chunk_problems(problems, seq.name, chunks)
        for key, (chunk, a, b) in zip(keys, chunks, strict=True):
            groups.setdefault(key, []).append(slice_sequence(seq, a, b, chunk))
    return groups
