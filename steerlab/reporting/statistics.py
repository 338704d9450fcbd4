"""Whether two rows of a table differ: paired differences over seeds, a Student t interval, a
bootstrap over test sequences, the smallest difference a design can detect and the seeds a gap
needs. Plain functions of numbers and prediction frames (no MLflow); ``comparison`` applies
them to a report's runs.

Definitions (docs/reviewing-results.md, "Is a difference real?"):

* **Paired difference.** For a metric ``m`` and the seeds both rows have, ``d_s = m(row, s) -
  m(reference, s)``: the two runs of a seed share their seed and their data, so pairing takes
  the seed-to-seed spread they share out of the comparison.
* **t interval.** ``mean(d) ± t(1 - a/2, n - 1) * std(d) / sqrt(n)`` (sample std, ``ddof=1``;
  none for n < 2): how far the mean difference could move with other training seeds, for this
  test set.
* **Bootstrap over sequences.** Frames of one sequence are not independent (one road, one
  camera), so the test set is resampled by whole sequences: each replicate draws the test
  sequences with replacement, recomputes the metric of both runs of every seed on the frames of
  the drawn sequences, and averages the differences over the seeds. Runs whose test sets hold
  the same sequences (the seeds of one data set) share each replicate's draw, because they
  share one test set; runs on other sequences are drawn apart. The interval is the replicates'
  2.5 and 97.5 percentiles: how far the difference could move with another test set of the
  same size, for these trained models.
* **Significant** when both intervals exclude zero on the same side: neither another seed nor
  another test set is then likely to reverse the sign.
* **Detectable difference.** The smallest true mean difference a two-sided paired t test at
  level ``a`` finds with probability ``power`` from ``n`` seeds whose differences have standard
  deviation ``s``: ``(t(1 - a/2, n - 1) + t(power, n - 1)) * s / sqrt(n)`` (the usual
  approximation that uses the central t for the power quantile).
* **Seeds needed.** The smallest ``n >= 2`` whose detectable difference is at most ``|gap|``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from steerlab.metrics.bootstrap import (
    BOOTSTRAP_SEED,
    CONFIDENCE,
    N_BOOTSTRAP,
    draw_counts,
    percentile_interval,
)

POWER = 0.8
#: the most seeds ``seeds_needed`` looks at; a larger need is reported as None (out of reach)
MAX_SEEDS = 10_000
#: the metrics a comparison covers: accuracy at 5 deg (%), SD of the predictions and MAE (deg)
COMPARED_METRICS = ("acc@5", "sd", "mae")
#: the accuracy tolerance of ``acc@5``, degrees (|error| < 5 deg counts as a hit)
ACC_TOLERANCE_DEG = 5.0


def t_interval(diffs: Sequence[float], confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The Student t confidence interval of the mean of ``diffs``; (nan, nan) for fewer than 2
    values."""
    d = np.asarray(diffs, dtype=float)
    if d.size < 2:
        return (math.nan, math.nan)
    half = stats.t.ppf(0.5 + confidence / 2, d.size - 1) * d.std(ddof=1) / math.sqrt(d.size)
    return (float(d.mean() - half), float(d.mean() + half))


def detectable_difference(
    std: float, n: int, confidence: float = CONFIDENCE, power: float = POWER
) -> float:
    """The smallest mean difference a paired t test over ``n`` seeds detects with ``power``
    (two-sided, level ``1 - confidence``) when the differences have standard deviation
    ``std``; nan for n < 2 or an unknown std."""
    if n < 2 or not math.isfinite(std):
        return math.nan
    quantiles = stats.t.ppf(0.5 + confidence / 2, n - 1) + stats.t.ppf(power, n - 1)
    return float(quantiles * std / math.sqrt(n))


def seeds_needed(
    std: float, gap: float, confidence: float = CONFIDENCE, power: float = POWER
) -> int | None:
    """The fewest seeds (>= 2) whose ``detectable_difference`` is at most ``|gap|``; None when
    the std or the gap is unknown or zero gap, or more than ``MAX_SEEDS`` would be needed."""
    if not (math.isfinite(std) and math.isfinite(gap)) or gap == 0:
        return None
    if std == 0:
        return 2
    # the normal quantiles are below the t quantiles, so their n is a lower bound to walk from
    z = stats.norm.ppf(0.5 + confidence / 2) + stats.norm.ppf(power)
    n = max(2, math.floor((z * std / abs(gap)) ** 2))
    while n <= MAX_SEEDS:
        if detectable_difference(std, n, confidence, power) <= abs(gap):
            return n
        n += 1
    return None


# --------------------------------------------------------------------------- sequences
@dataclass(frozen=True)
class SequenceSums:
    """One run's test predictions summed per sequence: the sufficient statistics of the
    compared metrics (frames, hits within ``ACC_TOLERANCE_DEG``, sum of |error|, sum and sum of
    squares of the predictions), one row per sequence in ``sequences`` order."""

    sequences: tuple[str, ...]
    sums: np.ndarray  # (sequences, 5): n, hits, abs_err, pred, pred^2

    @classmethod
    def from_predictions(cls, frame: pd.DataFrame) -> SequenceSums:
        """From a ``predictions_test.csv`` frame (``sequence, target_deg, prediction_deg``)."""
        err = (frame["prediction_deg"] - frame["target_deg"]).abs()
        pred = frame["prediction_deg"].astype(float)
        parts = pd.DataFrame(
            {
                "sequence": frame["sequence"].astype(str),
                "n": 1.0,
                "hits": (err < ACC_TOLERANCE_DEG).astype(float),
                "abs_err": err.astype(float),
                "pred": pred,
                "pred2": pred**2,
            }
        )
        grouped = parts.groupby("sequence", sort=True).sum()
        return cls(tuple(grouped.index), grouped.to_numpy(dtype=float))


def metrics_from_sums(sums: np.ndarray) -> dict[str, np.ndarray]:
    """The compared metrics in their displayed units (acc@5 in %, sd and mae in deg) from
    summed statistics: ``sums[..., 5]`` (the last axis as ``SequenceSums.sums``)."""
    n, hits, abs_err, pred, pred2 = (sums[..., k] for k in range(5))
    mean = pred / n
    var = np.maximum(pred2 / n - mean**2, 0.0)  # population variance, as the test metric
    return {"acc@5": 100.0 * hits / n, "sd": np.sqrt(var), "mae": abs_err / n}


def sequence_bootstrap(
    pairs: Sequence[tuple[SequenceSums, SequenceSums]],
    n_boot: int = N_BOOTSTRAP,
    seed: int = BOOTSTRAP_SEED,
    confidence: float = CONFIDENCE,
) -> dict[str, tuple[float, float]]:
    """The bootstrap interval of the mean paired difference (row - reference) of each compared
    metric over ``pairs`` (one ``(row, reference)`` per seed), resampling whole test sequences
    (see the module docstring); pairs with the same sequences share each draw. Raises
    ``ValueError`` when the two runs of a pair were tested on different sequences."""
    if not pairs:
        return {m: (math.nan, math.nan) for m in COMPARED_METRICS}
    rng = np.random.default_rng(seed)
    draws: dict[tuple[str, ...], np.ndarray] = {}
    total = {m: np.zeros(n_boot) for m in COMPARED_METRICS}
    for row, ref in pairs:
        if row.sequences != ref.sequences:
            raise ValueError("the paired runs were tested on different sequences")
        if row.sequences not in draws:  # counts of each sequence in each replicate
            draws[row.sequences] = draw_counts(rng, len(row.sequences), n_boot)
        counts = draws[row.sequences].astype(float)
        a, b = metrics_from_sums(counts @ row.sums), metrics_from_sums(counts @ ref.sums)
        for m in COMPARED_METRICS:
            total[m] += a[m] - b[m]
    return {m: percentile_interval(total[m] / len(pairs), confidence) for m in COMPARED_METRICS}


def excludes_zero(*intervals: tuple[float, float]) -> bool:
    """True when every interval is known and all lie on the same side of zero."""
    known = [iv for iv in intervals if all(math.isfinite(x) for x in iv)]
    if not known or len(known) < len(intervals):
        return False
    return all(lo > 0 for lo, _ in known) or all(hi < 0 for _, hi in known)
