"""The in-memory form every reader produces: recorded sequences of frames with labels in degrees."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from steerlab.data.camera import Crop, Intrinsics

SPLITS = ("train", "val", "test")


@dataclass
class Sequence:
    """One continuous, time-ordered recording from one camera.

    ``intrinsics`` describe the raw images on disk; ``crop`` is applied before the resize to the
    network size. ``steering_deg`` is ``None`` for an unlabelled split (e.g. a test set without
    ground truth). ``extras`` holds optional per-frame signals (``speed_mps``, ``throttle``,
    ``brake``), each an array as long as the sequence. ``sources`` optionally names, per frame,
    the ``file:line`` that listed it, so a problem with its image can point at that line.
    ``expert_deg`` is optional too: per frame, the noise-free command of the expert that
    drove the recording (the simulator writes it; NaN where a frame has none), what the
    ceiling row of the test scores is made of. ``metadata``: what the recording says about
    itself beyond its camera (the folder format: the calibration file's other keys, e.g. the
    simulator's ``sim:`` block with its ``scenario``).
    """

    name: str
    split: str
    image_paths: list[Path]
    timestamps_s: np.ndarray
    steering_deg: np.ndarray | None
    intrinsics: Intrinsics
    crop: Crop = field(default_factory=Crop)
    distortion: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    sources: list[str] | None = None
    expert_deg: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.image_paths)

    @property
    def labelled(self) -> bool:
        return self.steering_deg is not None


def split_by_ratio(
    names: list[str], ratios: tuple[float, float, float], seed: int
) -> dict[str, list[str]]:
    """Assign whole sequences to train/val/test with a seeded shuffle (at least one in train)."""
    rng = np.random.default_rng(seed)
    order = [names[i] for i in rng.permutation(len(names))]
    total = sum(ratios)
    n = len(order)
    n_val = int(round(n * ratios[1] / total))
    n_test = int(round(n * ratios[2] / total))
    if n - n_val - n_test < 1:
        n_val, n_test = max(0, n_val - 1), n_test if n_val else max(0, n_test - 1)
    return {
        "test": sorted(order[:n_test]),
        "val": sorted(order[n_test : n_test + n_val]),
        "train": sorted(order[n_test + n_val :]),
    }
