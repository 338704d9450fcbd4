"""PandoraDriving, this paper's own data set, ``dataset=pandora``.

Layout::

    <root>/{train,val,test}/<sequence>/match.txt
    <root>/{train,val,test}/<sequence>/00/%08d.jpg     camera 0, 1280x720, 10 Hz

``match.txt`` is a list of 8-line records: a record header (skipped), then 7 tab-separated lines
whose third field is the value of FrameID, navID, Gear_Position, Break_Position,
Steer_Position, Throttle_Position, Matched_navID, in that order. A record's image is
``00/%08d.jpg % Matched_navID``. Steering (degrees) = Steer_Position / 1000 * 180 / pi - 12
(the wheel's centre offset), clipped to [-180, 180]; brake = (Break_Position - 50) / 50;
throttle is Throttle_Position as recorded; timestamp_s = FrameID / 10 Hz. The test split has no
match.txt: its frames are the sorted images, unlabelled. The authors crop rows [-433:-10] and
calibrated the camera (``PANDORA_INTRINSICS``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from steerlab.data.camera import Crop, Intrinsics
from steerlab.data.problems import DatasetScan, Problem
from steerlab.data.readers.common import (
    LabelParser,
    new_scan,
    numbered_images,
    read_calibration_option,
    require_split_dirs,
    subdirs,
    text_lines,
)
from steerlab.data.sequence import Sequence

MATCH_FILE = "match.txt"
FIELDS = (
    "FrameID",
    "navID",
    "Gear_Position",
    "Break_Position",
    "Steer_Position",
    "Throttle_Position",
    "Matched_navID",
)
RECORD_LINES = 1 + len(FIELDS)
PANDORA_INTRINSICS = Intrinsics(1452.267863, 1438.239667, 607.192313, 348.549486, 1280, 720)
PANDORA_CROP = Crop(top=-433, bottom=-10)
STEER_CENTRE_DEG = 12.0
CAMERA_RATE_HZ = 10.0


def steering_deg_from_steer_position(steer_position: np.ndarray) -> np.ndarray:
    """Steer_Position (milliradians at the wheel) to steering degrees, centred and clipped."""
    deg = np.asarray(steer_position, dtype=np.float64) / 1000.0 * 180.0 / math.pi
    return np.clip(deg - STEER_CENTRE_DEG, -180.0, 180.0)


def read_pandora(
    root: str | Path,
    camera: str = "00",
    crop: Crop = PANDORA_CROP,
    calibration: str | Path | None = None,
) -> DatasetScan:
    """Every sequence of a PandoraDriving folder, by split, with the problems found.

    ``calibration`` (a calibration YAML) replaces the built-in ``PANDORA_INTRINSICS``.
    """
    root = Path(root)
    if calibration:
        intrinsics, distortion = read_calibration_option(calibration)
    else:
        intrinsics, distortion = PANDORA_INTRINSICS, None
    scan = new_scan(root, calibration)
    problems = scan.problems
    for split, folder in require_split_dirs(root, problems).items():
        for d in subdirs(folder):
            name = f"{split}/{d.name}"
            img_dir = d / str(camera)
            if not img_dir.is_dir():
                problems.append(
                    Problem(str(img_dir), f"camera folder {camera}/ not found", None, name)
                )
                continue
            match = d / MATCH_FILE
            if match.is_file():
                scan.files.append(match)
                seq = _labelled_sequence(match, img_dir, name, split, problems)
            elif split == "test":
                seq = _unlabelled_sequence(img_dir, name, split, problems)
            else:
                problems.append(
                    Problem(str(match), f"not found ({split} sequences need labels)", None, name)
                )
                seq = None
            if seq is not None:
                seq.intrinsics, seq.distortion, seq.crop = intrinsics, distortion, crop
                scan.splits[split].append(seq)
    return scan


def _labelled_sequence(
    match: Path, img_dir: Path, name: str, split: str, problems: list[Problem]
) -> Sequence | None:
    labels = LabelParser(match, name, problems)
    lines = text_lines(match)
    n_records, rest = divmod(len(lines), RECORD_LINES)
    if rest:
        first = lines[n_records * RECORD_LINES][0]
        labels.problem(
            f"the record starting here is cut short: {rest} of {RECORD_LINES} lines "
            f"(a header line, then {', '.join(FIELDS)})",
            first,
            frames=(),
        )
    if not n_records:
        if not rest:
            labels.problem("empty file: no records")
        return None
    values = np.full((n_records, len(FIELDS)), np.nan)
    header_lines = []
    for r in range(n_records):
        header_lines.append(lines[r * RECORD_LINES][0])
        for k, field in enumerate(FIELDS):
            ln, text = lines[r * RECORD_LINES + 1 + k]
            parts = text.split("\t")
            if len(parts) < 3:
                labels.problem(
                    f"{field}: expected at least 3 tab-separated fields, found {len(parts)}",
                    ln,
                    [r],
                )
                continue
            values[r, k] = labels.number(parts[2].strip(), field, ln, r)
    col = {f: values[:, k] for k, f in enumerate(FIELDS)}
    frame_lines = [lines[r * RECORD_LINES + 1][0] for r in range(n_records)]
    labels.timestamps(col["FrameID"], frame_lines, "FrameID")
    images = [
        img_dir / (f"{int(nav):08d}.jpg" if np.isfinite(nav) else "unknown.jpg")
        for nav in col["Matched_navID"]
    ]
    steer = col["Steer_Position"]
    return Sequence(
        name=name,
        split=split,
        image_paths=images,
        timestamps_s=col["FrameID"] / CAMERA_RATE_HZ,
        steering_deg=steering_deg_from_steer_position(steer).astype(np.float32),
        intrinsics=PANDORA_INTRINSICS,
        extras={
            "brake": ((col["Break_Position"] - 50.0) / 50.0).astype(np.float32),
            "throttle": col["Throttle_Position"].astype(np.float32),
        },
        sources=[f"{match}:{ln}" for ln in header_lines],
    )


def _unlabelled_sequence(
    img_dir: Path, name: str, split: str, problems: list[Problem]
) -> Sequence | None:
    found = numbered_images(img_dir)
    if not found:
        problems.append(Problem(str(img_dir), "no %08d.jpg images", None, name))
        return None
    numbers = sorted(found)
    return Sequence(
        name=name,
        split=split,
        image_paths=[found[k] for k in numbers],
        timestamps_s=np.asarray(numbers, dtype=np.float64) / CAMERA_RATE_HZ,
        steering_deg=None,
        intrinsics=PANDORA_INTRINSICS,
    )
