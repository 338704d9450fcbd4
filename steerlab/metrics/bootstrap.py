"""The resampling bootstrap, in one place: the number of replicates, the seed that makes a
report's intervals repeatable, how a replicate draws its units (how often each is drawn, with
replacement, as many as there are) and the percentile interval. ``evaluation.drive_intervals``
resamples roads with it, ``reporting.statistics`` test sequences."""

from __future__ import annotations

import numpy as np

CONFIDENCE = 0.95
#: bootstrap replicates and the random seed that makes a report's intervals repeatable
N_BOOTSTRAP = 2000
BOOTSTRAP_SEED = 0


def draw_counts(rng: np.random.Generator, units: int, n_boot: int) -> np.ndarray:
    """``(n_boot, units)``: how often each of ``units`` is drawn in each replicate, each
    replicate drawing ``units`` of them with replacement."""
    return rng.multinomial(units, np.full(units, 1.0 / units), size=n_boot)


def percentile_interval(
    replicates: np.ndarray, confidence: float = CONFIDENCE
) -> tuple[float, float]:
    """The replicates' ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` percentiles
    (``numpy.percentile``, linear interpolation)."""
    tail = 100.0 * (1.0 - confidence) / 2.0
    lo, hi = np.percentile(replicates, [tail, 100.0 - tail])
    return float(lo), float(hi)
