"""The validation pass: every image checked (present, non-empty, decodable, the size its camera
says), every label within the steering-wheel range (``MAX_STEERING_DEG``), on top of the
problems the reader found while parsing labels.

``read_checked_image`` is shared by the frame cache, which decodes every frame anyway, so a
training run validates while it caches; ``check_images`` is the same pass on its own (for
``steerlab.inspect``).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from steerlab.data.problems import DatasetScan, Problem, empty_split_problems
from steerlab.data.sequence import SPLITS, Sequence


def flagged_frames(problems: list[Problem]) -> dict[str, set[int] | None]:
    """``{sequence: frames}`` that the reader already reported (``None``: the whole sequence)."""
    out: dict[str, set[int] | None] = {}
    for p in problems:
        if p.sequence is None:
            continue
        if p.frames is None:
            out[p.sequence] = None
        elif out.get(p.sequence, set()) is not None:
            out.setdefault(p.sequence, set()).update(p.frames)
    return out


#: the last bytes of a whole image file, by suffix: JPEG's end-of-image marker, PNG's IEND chunk
IMAGE_ENDS = {".jpg": b"\xff\xd9", ".jpeg": b"\xff\xd9", ".png": b"IEND\xaeB`\x82"}
#: how far before the end of a file its end marker may sit (encoders may pad)
END_SLACK = 64


def _image_complete(path: Path, size: int) -> bool:
    """Whether an image file of a kind with an end marker ends with it (others: True)."""
    end = IMAGE_ENDS.get(path.suffix.lower())
    if end is None:
        return True
    try:
        with open(path, "rb") as f:
            f.seek(max(0, size - END_SLACK))
            return end in f.read()
    except OSError:
        return False


def read_checked_image(
    seq: Sequence, j: int, flagged: dict[str, set[int] | None]
) -> tuple[np.ndarray | None, Problem | None]:
    """Frame ``j`` of ``seq`` as a BGR image, or ``None`` and the problem with it.

    A frame whose image is missing is not reported again if the reader already flagged that
    frame (e.g. a label line without an image).
    """
    path = Path(seq.image_paths[j])
    listed = f" (listed at {seq.sources[j]})" if seq.sources is not None else ""

    def problem(message: str) -> Problem:
        return Problem(str(path), message + listed, None, seq.name, (j,))

    try:
        size = path.stat().st_size if path.is_file() else None
    except OSError:
        size = None
    if size is None:
        marks = flagged.get(seq.name, set())
        if seq.name in flagged and (marks is None or j in marks):
            return None, None
        return None, problem("image not found")
    if size == 0:
        return None, problem("image file is empty")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        return None, problem("cannot decode image")
    if not _image_complete(path, size):  # OpenCV decodes a cut JPEG in part, with no error
        return None, problem("truncated image (its end-of-image marker is missing)")
    raw = seq.intrinsics
    if img.shape[:2] != (raw.height, raw.width):
        return None, problem(
            f"image is {img.shape[1]}x{img.shape[0]}, its camera model is for "
            f"{raw.width}x{raw.height} images"
        )
    return img, None


def check_images(
    scan: DatasetScan, threads: int | None = None, progress: bool = False
) -> list[Problem]:
    """Decode every image of the scan once; the problems found (in frame order)."""
    from tqdm.auto import tqdm

    flagged = flagged_frames(scan.problems)
    jobs = [(seq, j) for seq in scan.sequences for j in range(len(seq))]

    def work(job: tuple[Sequence, int]) -> Problem | None:
        return read_checked_image(job[0], job[1], flagged)[1]

    with ThreadPoolExecutor(threads or min(4, os.cpu_count() or 1)) as pool:
        found = list(
            tqdm(
                pool.map(work, jobs),
                total=len(jobs),
                desc="checking images",
                unit="frame",
                disable=not progress,
            )
        )
    return [p for p in found if p is not None]


def all_problems(
    scan: DatasetScan, image_problems: list[Problem], required_splits: tuple[str, ...] = SPLITS
) -> list[Problem]:
    """Reader problems, labels out of range, then image problems, then empty splits: the full
    validation report."""
    labels = [p for seq in scan.sequences for p in label_problems(seq)]
    return [
        *scan.problems,
        *labels,
        *image_problems,
        *empty_split_problems(scan, required_splits),
    ]


#: the largest |steering-wheel angle| a label may have (degrees): two full turns each way,
#: beyond the lock of any production car (about 1.5-2 turns from the centre)
MAX_STEERING_DEG = 720.0


def label_problems(seq: Sequence, bound_deg: float = MAX_STEERING_DEG) -> list[Problem]:
    """A problem per labelled frame whose steering is beyond +-``bound_deg`` or not finite
    (a value too large for float32 is infinite), naming its file, line and value: the reader
    converted it to degrees, so a label in radians or in thousandths shows up here."""
    if seq.steering_deg is None:
        return []
    y = np.asarray(seq.steering_deg, dtype=np.float64)
    bad = np.flatnonzero(~(np.abs(y) <= bound_deg) & ~np.isnan(y))  # NaN: the reader's problem
    out = []
    for i in bad.tolist():
        where = seq.sources[i] if seq.sources else seq.name
        path, _, line = where.rpartition(":") if seq.sources else (where, "", "")
        out.append(
            Problem(
                path or where,
                f"steering {y[i]:.6g} deg is beyond the steering-wheel range +-{bound_deg:g} "
                "deg (a label in other units? the reader converts to degrees)",
                int(line) if line.isdigit() else None,
                seq.name,
                (i,),
            )
        )
    return out
