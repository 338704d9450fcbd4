"""95 % intervals of a drive's autonomy and interventions/km, bootstrapped over roads.

A world's episodes are its held-out roads; one intervention on 8 roads of 500 m moves the
world's autonomy by 2-4 points, so the report says how far the numbers could move with other
roads of the same count. **Bootstrap over roads**: each of ``N_BOOTSTRAP`` replicates draws a
world's episodes with replacement (as many as it drove), sums the drawn episodes' interventions,
elapsed seconds and km, and computes autonomy and interventions/km from those sums exactly as
``closed_loop.summarise`` does from all episodes (``closed_loop.rates_of_sums``: a ratio of
sums, not a mean of per-road ratios). **Overall** is stratified: each replicate draws within
every world (the same draws as the world's own interval) and sums over the worlds, as overall is
summarised over all episodes of all worlds. The interval is the replicates' 2.5 and 97.5
percentiles (``numpy.percentile``, linear interpolation).

A world of one road has no interval (nan; ``null`` in the JSON, left out of MLflow), nor has
overall when every world has one. The draws are reproducible: a world's come from
``BOOTSTRAP_SEED`` and the world's name, so a world's interval does not depend on which other
worlds were driven.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence

import numpy as np

from steerlab.evaluation.closed_loop import EpisodeResult, rates_of_sums
from steerlab.metrics.bootstrap import (
    BOOTSTRAP_SEED,
    CONFIDENCE,
    N_BOOTSTRAP,
    draw_counts,
    percentile_interval,
)
from steerlab.runs.contract import DRIVE_INTERVAL_METRICS, DRIVE_OVERALL, drive_interval_key


def episode_sums(results: Sequence[EpisodeResult]) -> np.ndarray:
    """``(episodes, 3)``: each episode's interventions, elapsed seconds and metres driven, as
    ``summarise`` counts them."""
    rows = [
        (
            float(r.interventions),
            r.time_s.size * r.dt_s,
            float(r.s_m[-1] - r.s_m[0]) if r.s_m.size else 0.0,
        )
        for r in results
    ]
    return np.asarray(rows, dtype=float).reshape(-1, 3)


def interval(
    sums: Sequence[np.ndarray], counts: Sequence[np.ndarray], confidence: float = CONFIDENCE
) -> dict[str, list[float]]:
    """THE formula. ``sums[w]``: world ``w``'s ``episode_sums``; ``counts[w]``: ``(replicates,
    episodes of w)``, how often each episode is in each replicate. Per replicate the drawn
    episodes' sums are added over all the worlds given, and ``rates_of_sums`` gives its
    autonomy and interventions/km; the interval is the replicates' ``(1 - confidence) / 2``
    and ``(1 + confidence) / 2`` percentiles. ``{"autonomy_ci95": [lo, hi],
    "interventions_per_km_ci95": [lo, hi]}`` (nan bounds when a replicate has none)."""
    total = sum(np.asarray(c, dtype=float) @ s for c, s in zip(counts, sums, strict=True))
    per_km, autonomy = rates_of_sums(total[:, 0], total[:, 1], total[:, 2] / 1000.0)
    out = {}
    for metric, reps in zip(DRIVE_INTERVAL_METRICS, _by_metric(autonomy, per_km), strict=True):
        out[drive_interval_key(metric)] = list(percentile_interval(reps, confidence))
    return out


def _by_metric(autonomy: np.ndarray, per_km: np.ndarray) -> tuple[np.ndarray, ...]:
    """The replicates in ``DRIVE_INTERVAL_METRICS`` order."""
    named = {"autonomy": autonomy, "interventions_per_km": per_km}
    return tuple(named[m] for m in DRIVE_INTERVAL_METRICS)


def resample_counts(world: str, episodes: int, n_boot: int, seed: int) -> np.ndarray:
    """``(n_boot, episodes)``: each replicate's draw of ``episodes`` of the world's episodes
    with replacement (how often each is drawn), from ``seed`` and the world's name."""
    rng = np.random.default_rng([int(seed), zlib.crc32(world.encode())])
    return draw_counts(rng, episodes, n_boot)


def road_intervals(
    by_world: Mapping[str, Sequence[EpisodeResult]],
    n_boot: int = N_BOOTSTRAP,
    seed: int = BOOTSTRAP_SEED,
) -> dict[str, dict[str, list[float]]]:
    """Each world's intervals (``interval`` over its own episodes) and ``overall``'s (every
    world resampled within itself, the sums added over the worlds): ``{world: {...},
    "overall": {...}}``."""
    sums = {w: episode_sums(eps) for w, eps in by_world.items() if eps}
    counts = {w: resample_counts(w, len(s), n_boot, seed) for w, s in sums.items()}
    out = {w: _unless_one_road([sums[w]], [counts[w]]) for w in sums}
    if sums:
        out[DRIVE_OVERALL] = _unless_one_road(list(sums.values()), list(counts.values()))
    return out


def _unless_one_road(sums: list[np.ndarray], counts: list[np.ndarray]) -> dict:
    """``interval``, or nan bounds (``null`` in the JSON) when every world has one road: a
    single road's resamples are all that road, which says nothing about other roads."""
    if all(len(s) < 2 for s in sums):
        return {drive_interval_key(m): [math.nan, math.nan] for m in DRIVE_INTERVAL_METRICS}
    return interval(sums, counts)
