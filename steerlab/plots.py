"""Figures of a run: ground truth vs prediction (the paper's plot0) and steering distributions."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_prediction_trace(
    target_deg: np.ndarray,
    series: dict[str, np.ndarray],
    out: Path,
    title: str = "",
    zoom: tuple[int, int] | None = None,
) -> Path:
    """Ground truth and predictions over consecutive frames, with a zoomed panel on the right.

    ``zoom`` is the (first, last) frame of the zoomed panel; by default a 150-frame window
    around the largest |steering| so the interesting part is visible.
    """
    n = len(target_deg)
    if zoom is None:
        centre = int(np.argmax(np.abs(target_deg))) if n else 0
        half = min(75, n // 2)
        lo = max(0, min(centre - half, n - 2 * half))
        zoom = (lo, lo + 2 * half)
    fig, (ax, axz) = plt.subplots(
        1, 2, figsize=(14, 4), gridspec_kw={"width_ratios": [2.2, 1]}, constrained_layout=True
    )
    x = np.arange(n)
    for a, sl in ((ax, slice(None)), (axz, slice(*zoom))):
        a.plot(x[sl], target_deg[sl], color="black", lw=1.6, label="label")
        for name, pred in series.items():
            a.plot(x[sl], pred[sl], lw=1.1, label=name)
        a.set_xlabel("frame (consecutive test frames)")
        a.grid(alpha=0.3)
    ax.axvspan(*zoom, color="grey", alpha=0.12)
    ax.set_ylabel("steering angle (deg)")
    ax.set_title(title or "ground truth vs prediction")
    axz.set_title(f"frames {zoom[0]}-{zoom[1]}")
    ax.legend(loc="upper right", fontsize=8)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return Path(out)


def plot_steering_distribution(
    splits: dict[str, np.ndarray], out: Path, title: str = "", bin_deg: float = 2.0
) -> Path:
    """Histogram of steering angles per split (the paper's distribution figure), log count axis."""
    values = [v for v in splits.values() if len(v)]
    lim = max(10.0, float(np.ceil(max(np.abs(v).max() for v in values)))) if values else 10.0
    bins = np.arange(-lim, lim + bin_deg, bin_deg)
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for name, v in splits.items():
        if len(v):
            ax.hist(v, bins=bins, histtype="step", lw=1.5, label=f"{name} (n={len(v)})")
    ax.set_yscale("log")
    ax.set_xlabel("steering angle (deg)")
    ax.set_ylabel("frames")
    ax.set_title(title or "steering distribution")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return Path(out)
