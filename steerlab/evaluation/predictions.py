"""Per-frame predictions of a run, the all-zeros baseline, the expert ceiling and the end-of-run
results table."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import torch

from steerlab.display.text_table import text_table
from steerlab.files import atomic_path
from steerlab.metrics.steering import steering_metrics

SUMMARY_METRICS = ("acc@5", "sd", "mae", "rmse", "acc@5_y0-5", "acc@5_y5-20", "acc@5_y20-inf")


def write_predictions_csv(
    rows: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]], out: Path
) -> Path:
    """CSV with header ``sequence,frame,target_deg,prediction_deg``, one row per frame
    (``target_deg`` empty for a frame without a label)."""
    with atomic_path(out, "the predictions") as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["sequence", "frame", "target_deg", "prediction_deg"])
        for name, frames, target, pred in rows:
            for f, t, p in zip(frames, target, pred, strict=True):
                target = f"{float(t):.4f}" if np.isfinite(t) else ""  # empty: unlabelled
                pred_text = f"{float(p):.4f}" if np.isfinite(p) else ""  # never a NaN as a number
                w.writerow([name, int(f), target, pred_text])
    return Path(out)


def write_per_sequence_csv(
    rows: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
    intrinsics: dict[str, dict],
    out: Path,
    tolerance_deg: float = 5.0,
    scenarios: dict[str, str | None] | None = None,
    raw: dict[str, dict[str, float | None]] | None = None,
) -> Path:
    """One line per sequence: frames, mean error (bias), MAE, accuracy, and the network-size
    intrinsics of its camera, so camera-dependent errors are visible at a glance; ``raw``:
    further columns by name, each a value per sequence (the raw camera's ``raw_cx`` and the
    mount's ``pitch_deg``: under camera=canonical the network intrinsics are all alike); and a
    last column ``scenario`` (the world it was recorded in, empty where unknown) when
    ``scenarios`` names one for some sequence."""
    scenarios = scenarios or {}
    raw = raw or {}
    with_scenario = any(scenarios.get(name) for name, *_ in rows)
    with atomic_path(out, "the per-sequence table") as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "sequence",
                "frames",
                "bias_deg",
                "mae_deg",
                f"acc@{tolerance_deg:g}",
                "fx",
                "cx",
                "cy",
                *raw,
                *(["scenario"] if with_scenario else []),
            ]
        )
        for name, _, target, pred in rows:
            err = pred - target
            k = intrinsics.get(name, {})
            scores = (
                [
                    f"{err.mean():.3f}",
                    f"{np.abs(err).mean():.3f}",
                    f"{(np.abs(err) < tolerance_deg).mean():.4f}",
                ]
                if np.isfinite(target).all()
                else ["", "", ""]  # unlabelled
            )
            w.writerow(
                [
                    name,
                    len(err),
                    *scores,
                    *(f"{k[c]:.2f}" if c in k else "" for c in ("fx", "cx", "cy")),
                    *(_cell(column.get(name)) for column in raw.values()),
                    *([scenarios.get(name) or ""] if with_scenario else []),
                ]
            )
    return Path(out)


def _cell(value: float | None) -> str:
    return "" if value is None or not np.isfinite(value) else f"{float(value):.3f}"


def compute_metrics(pred: np.ndarray, target: np.ndarray) -> dict[str, float]:
    """The logged metric set for arrays in degrees (computed here, in this process: never
    synchronised with the other processes of a distributed run)."""
    m = steering_metrics(sync_on_compute=False)
    m.update(
        torch.as_tensor(pred, dtype=torch.float32), torch.as_tensor(target, dtype=torch.float32)
    )
    return {k: float(v) for k, v in m.compute().items()}


def zero_baseline(target: np.ndarray) -> dict[str, float]:
    """Metrics of a model that always predicts 0 degrees (straight ahead)."""
    return compute_metrics(np.zeros_like(target), target)


def expert_ceiling(expert: np.ndarray, target: np.ndarray) -> dict[str, float]:
    """Metrics of the expert's noise-free command (``expert``, deg, per frame) as the prediction
    of the label ``target`` (that command plus the driver's noise, rate-limited): what a model
    that reads each frame's state exactly scores (``runs.contract.CEILING_REFERENCE``: a
    reference, not a strict bound)."""
    return compute_metrics(expert, target)


def results_table(
    rows: dict[str, dict[str, float]], keys: tuple[str, ...] = SUMMARY_METRICS
) -> str:
    """A fixed-width text table: one row per model, accuracies in %, angles in degrees."""
    body = []
    for name, metrics in rows.items():
        cells = [name]
        for k in keys:
            v = metrics.get(k, float("nan"))
            if v != v:  # NaN: an empty |label| bucket
                cells.append("-")
            else:
                cells.append(f"{100 * v:.1f}%" if k.startswith("acc") else f"{v:.2f}")
        body.append(cells)
    widths = (max([len(n) for n in rows] + [5]) + 2, *(max(len(k), 7) for k in keys))
    lines = [text_table(["model", *keys], body, min_widths=widths, rule="-")]
    lines.append(
        "acc: % of frames with |error| < 5 deg; sd (of predictions), mae, rmse: deg; "
        "acc@5_yA-B: among frames with A <= |label| < B deg"
    )
    return "\n".join(lines)
