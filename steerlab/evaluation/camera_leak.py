"""The camera leaking into the steering, as numbers: does a sequence's mean error follow its
camera?

An RGB network that reads the camera instead of the road gives each test sequence a bias
(mean of prediction - label, degrees) that follows the camera's principal point and pitch: a
principal point 9 px off centre at fx 190 is a 2.9-degree heading, which the label turns into
about 11 degrees of steering. ``camera_leak`` measures that over a split's sequences:

* ``bias_corr_cx``: the Pearson correlation of each sequence's bias with its raw camera's
  ``cx`` (pixels of the raw frame);
* ``bias_corr_pitch``: the same with its mount's pitch (degrees; the simulator records it);
* ``bias_abs_mean_deg``: the mean |bias| over the sequences (degrees).

A correlation needs at least 3 sequences whose value varies; otherwise it is NaN (not
logged). Names: ``runs.contract.split_metric_name`` (``test/bias_corr_cx``).

    leak = camera_leak(rows, cameras, pitches)   # {"bias_corr_cx": 0.72, ...}
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from steerlab.runs.contract import split_metric_name


def sequence_biases(rows: Sequence[tuple]) -> dict[str, float]:
    """Each labelled sequence's bias (mean of prediction - label, degrees) of ``rows``
    (``(name, frames, target, prediction)``, as the evaluation keeps them)."""
    out = {}
    for name, _, target, pred in rows:
        target, pred = np.asarray(target, float), np.asarray(pred, float)
        if len(target) and np.isfinite(target).all():
            out[name] = float((pred - target).mean())
    return out


def correlation(x: Sequence[float], y: Sequence[float]) -> float:
    """Pearson's r of ``x`` and ``y``; NaN with fewer than 3 pairs or no variation (a spread
    within float rounding of the values, as of one camera's cx for every sequence, is none)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if len(x) < 3 or not (_varies(x) and _varies(y)):
        return math.nan
    return float(np.corrcoef(x, y)[0, 1])


def _varies(v: np.ndarray) -> bool:
    return float(np.ptp(v)) > 1e-9 * max(1.0, float(np.abs(v).max()))


def camera_leak(
    rows: Sequence[tuple],
    cx: Mapping[str, float],
    pitch_deg: Mapping[str, float | None],
) -> dict[str, float]:
    """The module docstring's three numbers over the sequences of ``rows`` (``cx``: each
    sequence's raw-camera cx; ``pitch_deg``: its mount's pitch, None where unknown)."""
    bias = sequence_biases(rows)
    names = sorted(bias)
    b = [bias[n] for n in names]
    pitches = [math.nan if pitch_deg.get(n) is None else float(pitch_deg[n]) for n in names]
    return {
        "bias_corr_cx": correlation(b, [cx.get(n, math.nan) for n in names]),
        "bias_corr_pitch": correlation(b, pitches),
        "bias_abs_mean_deg": float(np.mean(np.abs(b))) if b else math.nan,
    }


def leak_metrics(leak: Mapping[str, float], split: str = "test") -> dict[str, float]:
    """``leak`` under its logged names, NaN values left out."""
    return {split_metric_name(k, split): v for k, v in leak.items() if math.isfinite(v)}


def leak_line(leak: Mapping[str, float], sequences: int) -> str:
    """One line for the training output."""

    def r(v: float) -> str:
        return "-" if not math.isfinite(v) else f"{v:+.2f}"

    return (
        f"camera leak over {sequences} test sequences: their mean error (bias) correlates "
        f"r={r(leak['bias_corr_cx'])} with cx and r={r(leak['bias_corr_pitch'])} with the "
        f"pitch; mean |bias| {leak['bias_abs_mean_deg']:.2f} deg"
    )
