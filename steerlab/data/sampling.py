"""Balanced sampling of training clips: clips drawn (with replacement) with a weight that evens
out how often clips of each steering magnitude are seen, beside the cost-sensitive losses
(``steerlab.training.losses``) as an answer to data where most labels are "straight".

A clip's magnitude is the mean ``|steering_deg|`` over the frames at its nominal start (jitter
left out); the magnitudes fall in bins ``[k * bin_deg, (k + 1) * bin_deg)``, and a clip's weight
is ``(1 / its bin's share of the clips) ** power``, normalised to sum 1: ``power=0`` draws
uniformly, ``power=1`` draws every occupied bin equally often. Plain numpy and torch, usable
from a notebook::

    weights = clip_weights(clip_dataset, bin_deg=5.0, power=1.0)
    loader = DataLoader(clip_dataset, batch_size=4, sampler=weighted_sampler(weights))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import WeightedRandomSampler

from steerlab.errors import ConfigError

#: the magnitude (degrees) from which a clip counts as a turn in ``draw_shares``
TURN_DEG = 5.0


@dataclass(frozen=True)
class ClipSampling:
    """How training clips are drawn: ``balanced`` by ``clip_weights(bin_deg, power)`` with
    replacement, or (the default) each clip once per epoch in a shuffled order."""

    balanced: bool = False
    bin_deg: float = 5.0
    power: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.balanced, bool):
            raise ConfigError(f"balanced={self.balanced!r} must be true or false", "balanced")
        if not _number(self.bin_deg) or not self.bin_deg > 0:
            raise ConfigError(f"bin_deg={self.bin_deg} must be a number > 0 (degrees)", "bin_deg")
        if not _number(self.power) or not self.power >= 0:
            raise ConfigError(f"power={self.power} must be a number >= 0", "power")


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def clip_magnitudes(steering_deg: np.ndarray, starts: np.ndarray, seq_len: int) -> np.ndarray:
    """Mean ``|steering_deg|`` of the ``seq_len`` frames from each of ``starts`` (indices into
    ``steering_deg``); unlabelled (NaN) frames are left out of a clip's mean, and a clip with no
    labelled frame has magnitude 0."""
    a = np.abs(np.asarray(steering_deg, np.float64))
    labelled = np.isfinite(a)
    total = np.concatenate([[0.0], np.cumsum(np.where(labelled, a, 0.0))])
    count = np.concatenate([[0], np.cumsum(labelled)])
    starts = np.asarray(starts, np.int64)
    n = count[starts + seq_len] - count[starts]
    return (total[starts + seq_len] - total[starts]) / np.maximum(n, 1)


def magnitude_weights(magnitudes: np.ndarray, bin_deg: float, power: float) -> np.ndarray:
    """Each clip's draw probability: ``(1 / share of the clips in its bin) ** power``, where
    the bins are ``[k * bin_deg, (k + 1) * bin_deg)``, normalised to sum 1."""
    magnitudes = np.asarray(magnitudes, np.float64)
    if len(magnitudes) == 0:
        return np.zeros(0)
    bins = np.floor(magnitudes / bin_deg).astype(np.int64)
    _, which, counts = np.unique(bins, return_inverse=True, return_counts=True)
    share = counts[which] / len(magnitudes)
    weights = share ** (-float(power))
    return weights / weights.sum()


def dataset_magnitudes(dataset) -> np.ndarray:
    """``clip_magnitudes`` of a ``steerlab.data.datamodule.ClipDataset``'s clips."""
    starts = np.array([start for _, start, _ in dataset.clips], np.int64)
    return clip_magnitudes(dataset.cache.steering_deg, starts, dataset.seq_len)


def clip_weights(dataset, bin_deg: float = 5.0, power: float = 1.0) -> np.ndarray:
    """The draw probabilities (``magnitude_weights``) of a ``ClipDataset``'s clips."""
    return magnitude_weights(dataset_magnitudes(dataset), bin_deg, power)


def weighted_sampler(weights: np.ndarray) -> WeightedRandomSampler:
    """``len(weights)`` draws per epoch, with replacement, by ``weights``. Its generator is
    seeded from torch's global generator when it is made, so ``seed_everything`` decides the
    draws, and every process of a distributed run (seeded alike) draws the same list, which
    Lightning's ``DistributedSamplerWrapper`` splits between them."""
    seed = int(torch.randint(0, 2**62, ()).item())
    return WeightedRandomSampler(
        torch.as_tensor(weights, dtype=torch.float64),
        num_samples=len(weights),
        replacement=True,
        generator=torch.Generator().manual_seed(seed),
    )


def draw_shares(
    magnitudes: np.ndarray, weights: np.ndarray, turn_deg: float = TURN_DEG
) -> tuple[float, float]:
    """``(weighted, uniform)``: the share of draws that go to clips of magnitude ``>= turn_deg``
    with ``weights``, and with every clip drawn equally often."""
    turns = np.asarray(magnitudes) >= turn_deg
    if len(turns) == 0:
        return 0.0, 0.0
    return float(np.asarray(weights)[turns].sum()), float(turns.mean())
