"""Tiny recordings in steerlab's own folder format (``steerlab.data.readers.folder``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from steerlab.data.camera import Intrinsics
from steerlab.data.readers.folder import write_sequence

#: the sequence lengths of the ``folder_dataset`` fixture
LENGTHS = {"train": [30, 25], "val": [20], "test": [18]}


def make_folder_dataset(
    root: Path,
    lengths: dict[str, list[int]],
    width: int = 80,
    height: int = 40,
    seed: int = 0,
    expert: Callable[[str, int, np.ndarray], np.ndarray | None] | None = None,
    worlds: dict[str, list[str]] | None = None,
) -> Path:
    """Write random-image sequences: ``lengths = {"train": [n, ...], ...}``.

    Each frame's image encodes its index (mean brightness) and its label is a ramp in degrees.
    ``expert(split, j, labels)``: the ``expert_deg`` column of sequence ``j`` of ``split``
    (None: no such column). ``worlds``: ``{split: [world of each sequence]}``, written into
    each calibration file as the simulator writes it (``sim: {scenario: ...}``).
    """
    rng = np.random.default_rng(seed)
    for split, ns in lengths.items():
        for j, n in enumerate(ns):
            intr = Intrinsics(
                60.0 + 5 * j, 60.0, width / 2 - 0.5 + j, height / 2 - 0.5, width, height
            )
            images = [
                np.clip(rng.integers(0, 40, (height, width, 3)) + (i * 7) % 200, 0, 255).astype(
                    np.uint8
                )
                for i in range(n)
            ]
            frames = {
                "timestamp_s": np.arange(n) * 0.1,
                "steering_deg": np.linspace(-30, 30, n) * (1 if j % 2 else -1),
                "speed_mps": np.full(n, 10.0),
            }
            column = expert(split, j, frames["steering_deg"]) if expert else None
            if column is not None:
                frames["expert_deg"] = column
            world = (worlds or {}).get(split)
            extra = {"sim": {"scenario": world[j]}} if world else None
            write_sequence(
                root / split / f"seq_{j:02d}", images, frames, intr, calibration_extra=extra
            )
    return root
