"""LiVi-Set "prepared" data (the DBNet / dbnet-2018 challenge layout), ``dataset=livi``.

Layout::

    <root>/{train,val,test}/<i>/dvr_66x200/<n>.jpg     images already at the network size
    <root>/{train,val,test}/<i>/dvr_1920x1080/<n>.jpg  the originals
    <root>/{train,val,test}/<i>/behavior.csv           no header: angle (deg), speed (km/h)

Folders are integers, read in numeric order; each is one time-ordered sequence. Line ``i``
(1-based) of ``behavior.csv`` labels image ``(i-1).jpg``. The test split has no
``behavior.csv``: its sequences are unlabelled (readable for prediction). LiVi-Set ships no
calibration: the released code assumes a 60 degree horizontal field of view with the principal
point at the image centre (``hfov_intrinsics``); ``calibration=FILE`` overrides it. It ships no
timestamps either: frames are numbered at ``frame_rate_hz``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from steerlab.data.camera import Crop
from steerlab.data.problems import DatasetScan, Problem
from steerlab.data.readers.common import (
    LabelParser,
    camera_from_options,
    new_scan,
    numbered_images,
    require_split_dirs,
    subdirs,
    text_lines,
)
from steerlab.data.sequence import Sequence
from steerlab.errors import check_choice

LABELS_FILE = "behavior.csv"
#: image folders and the size of their images (width, height)
IMAGE_SETS = {"dvr_66x200": (200, 66), "dvr_1920x1080": (1920, 1080)}
KMH_TO_MPS = 1.0 / 3.6


def read_livi(
    root: str | Path,
    images: str = "dvr_66x200",
    crop: Crop = Crop(),
    hfov_deg: float = 60.0,
    calibration: str | Path | None = None,
    frame_rate_hz: float = 10.0,
) -> DatasetScan:
    """Every sequence of a LiVi-Set prepared folder, by split, with the problems found."""
    check_choice("images", images, IMAGE_SETS)
    root = Path(root)
    width, height = IMAGE_SETS[images]
    intrinsics, distortion = camera_from_options(calibration, hfov_deg, width, height)
    scan = new_scan(root, calibration)
    problems = scan.problems
    for split, folder in require_split_dirs(root, problems).items():
        for d in subdirs(folder):
            name = f"{split}/{d.name}"
            labels_path = d / LABELS_FILE
            if labels_path.is_file():
                scan.files.append(labels_path)
            found = _read_frames(d, name, split, images, labels_path, problems)
            if found is None:
                continue
            paths, steering, speed, sources = found
            scan.splits[split].append(
                Sequence(
                    name=name,
                    split=split,
                    image_paths=paths,
                    timestamps_s=np.arange(len(paths)) / float(frame_rate_hz),
                    steering_deg=steering,
                    intrinsics=intrinsics,
                    crop=crop,
                    distortion=distortion,
                    extras={} if speed is None else {"speed_mps": speed},
                    sources=sources,
                )
            )
    return scan


def _read_frames(
    d: Path, name: str, split: str, images: str, labels_path: Path, problems: list[Problem]
) -> tuple[list[Path], np.ndarray | None, np.ndarray | None, list[str] | None] | None:
    """(image paths, steering deg, speed m/s, per-frame sources) of one sequence folder."""
    img_dir = d / images
    found = numbered_images(img_dir)
    if not img_dir.is_dir():
        problems.append(Problem(str(img_dir), f"image folder {images}/ not found", None, name))
    elif not found:
        problems.append(Problem(str(img_dir), "no <n>.jpg images", None, name))
    if not labels_path.is_file():
        if split != "test":
            problems.append(
                Problem(str(labels_path), f"not found ({split} sequences need labels)", None, name)
            )
            return None
        if not found:
            return None
        return [found[k] for k in sorted(found)], None, None, None  # unlabelled test sequence

    labels = LabelParser(labels_path, name, problems)
    rows = [(ln, next(csv.reader([text]), [])) for ln, text in text_lines(labels_path)]
    if not rows:
        labels.problem("empty file: no labels")
        return None
    n = max(len(rows), max(found, default=-1) + 1)
    steering = np.full(n, np.nan, dtype=np.float32)
    speed = np.full(n, np.nan, dtype=np.float32)
    for i, (ln, fields) in enumerate(rows):
        if len(fields) != 2:
            labels.problem(f"expected 2 fields (angle,speed), found {len(fields)}", ln, [i])
        if fields:
            steering[i] = labels.number(fields[0].strip(), "angle", ln, i)
        if len(fields) > 1:
            speed[i] = labels.number(fields[1].strip(), "speed", ln, i) * KMH_TO_MPS
    no_image = [i for i in range(len(rows)) if i not in found]
    no_label = sorted(k for k in found if k >= len(rows))
    if no_image or no_label:
        parts = []
        if no_image:
            parts.append(
                "lines without an image: " + _listing([f"{i + 1} ({i}.jpg)" for i in no_image])
            )
        if no_label:
            parts.append("images without a line: " + _listing([f"{k}.jpg" for k in no_label]))
        labels.problem(
            f"{len(rows)} labels for {len(found)} images in {images}/ (line i labels image "
            "(i-1).jpg); " + "; ".join(parts),
            frames=no_image + no_label,
        )
    paths = [found.get(k, img_dir / f"{k}.jpg") for k in range(n)]
    sources = [f"{labels_path}:{k + 1}" if k < len(rows) else str(paths[k]) for k in range(n)]
    return paths, steering, speed, sources


def _listing(items: list, limit: int = 5) -> str:
    text = ", ".join(str(x) for x in items[:limit])
    return text + (f" (+{len(items) - limit} more)" if len(items) > limit else "")
