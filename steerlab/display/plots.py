"""Figures of a run: ground truth vs prediction (the paper's plot0) and steering distributions;
a recording's predicted steering over time (``python -m steerlab.predict``)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from steerlab.files import atomic_path  # noqa: E402

#: the most bins a steering histogram draws
MAX_BINS = 400


def save_figure(fig, out: Path) -> Path:
    """``fig`` as ``out`` (its suffix picks the format), whole or not at all; the figure is
    closed either way."""
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out, "the plot") as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return out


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
    save_figure(fig, out)
    return Path(out)


def plot_steering_over_time(
    time_s: np.ndarray, steering_deg: np.ndarray, out: Path, title: str = ""
) -> Path:
    """Predicted steering angle (degrees, negative = left) against the frames' timestamps."""
    t, v = np.asarray(time_s, dtype=float), np.asarray(steering_deg, dtype=float)
    fig, ax = plt.subplots(figsize=(12, 4), constrained_layout=True)
    ax.axhline(0.0, color="black", lw=0.8, alpha=0.6)
    ax.plot(t, v, lw=1.2, color="tab:green", label=f"prediction ({len(v)} frames)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("steering angle (deg)")
    ax.set_title(title or "predicted steering")
    if len(v):
        ax.set_xlim(float(t.min()), float(t.max()) if t.max() > t.min() else float(t.min()) + 1)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    save_figure(fig, out)
    return Path(out)


def plot_steering_distribution(
    splits: dict[str, np.ndarray], out: Path, title: str = "", bin_deg: float = 2.0
) -> Path:
    """Histogram of steering angles per split (the paper's distribution figure), log count axis."""
    values = [v for v in splits.values() if len(v)]
    lim = max(10.0, float(np.ceil(max(np.abs(v).max() for v in values)))) if values else 10.0
    bin_deg = max(bin_deg, 2 * lim / MAX_BINS)  # wide labels: wider bins, not millions of them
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
    save_figure(fig, out)
    return Path(out)


def plot_trajectory(world, results: dict, out: Path, title: str = "") -> Path:
    """Top-down view of drives on one road: road edges, the planned path, obstacles, and each
    policy's trajectory (``results``: name -> ``EpisodeResult``) with its interventions."""
    road, scene = world.road, world.scene
    s_all = np.concatenate([r.s_m for r in results.values() if r.s_m.size] or [np.zeros(1)])
    lo, hi = float(s_all.min()) - 10, float(s_all.max()) + 10
    s = np.arange(max(lo, 0.0), min(hi, road.length_m), 1.0)
    fig, ax = plt.subplots(figsize=(9, 6))
    half = scene.section.asphalt_half_m
    for off, style in ((-half, "k-"), (half, "k-"), (0.0, "k:")):
        pts = np.array([road.point_at(v, off) for v in s])
        ax.plot(pts[:, 0], pts[:, 1], style, lw=0.8)
    plan = np.array([road.point_at(v, scene.plan(v)) for v in s])
    ax.plot(plan[:, 0], plan[:, 1], "--", color="0.5", lw=1, label="planned path")
    for o in scene.obstacles:
        if not lo - 20 <= o.s_m <= hi:
            continue
        x, y, th = scene.obstacle_pose(o)
        c, sn = np.cos(th), np.sin(th)
        a, b = o.length_m / 2, o.width_m / 2
        corners = np.array([[-a, -b], [a, -b], [a, b], [-a, b], [-a, -b]])
        ax.fill(
            x + corners[:, 0] * c - corners[:, 1] * sn,
            y + corners[:, 0] * sn + corners[:, 1] * c,
            color="tab:orange",
            alpha=0.8,
        )
    for name, r in results.items():
        (line,) = ax.plot(r.x_m, r.y_m, lw=1.3, label=f"{name} ({r.interventions} interventions)")
        for frame, kind in r.events:
            f = min(frame, r.x_m.size - 1)
            ax.plot(
                r.x_m[f],
                r.y_m[f],
                "x" if kind == "lane" else "o",
                color=line.get_color(),
                ms=8,
                mew=2,
            )
    ax.set_aspect("equal", adjustable="datalim")
    ax.invert_yaxis()  # world y points south: keep north up
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, south)")
    ax.set_title(title or "trajectories (x: lane departure, o: collision)")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, out)
    return out


def plot_learning_curve(
    iterations: list[int], autonomy: list[float], interventions_per_km: list[float], out: Path
) -> Path:
    """DAgger's learning curve: closed-loop autonomy (%) and interventions/km per iteration."""
    fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
    ax.plot(iterations, [100 * a for a in autonomy], "o-", color="tab:blue")
    ax.set_xlabel("DAgger iteration (0 = expert data only)")
    ax.set_ylabel("autonomy (%)", color="tab:blue")
    ax.set_ylim(0, 100)
    ax.set_xticks(iterations)
    ax.grid(alpha=0.3)
    right = ax.twinx()
    right.plot(iterations, interventions_per_km, "s--", color="tab:red")
    right.set_ylabel("interventions / km", color="tab:red")
    right.set_ylim(bottom=0, top=max([1.0, *interventions_per_km]) * 1.1)
    ax.set_title("closed loop on the held-out roads")
    save_figure(fig, out)
    return Path(out)
