"""The validation pass: every image checked (present, non-empty, decodable, the size its camera
says), on top of the problems the reader found while parsing labels.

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
    """Reader problems, then image problems, then empty splits: the full validation report."""
    return [*scan.problems, *image_problems, *empty_split_problems(scan, required_splits)]
