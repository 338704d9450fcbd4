"""The report's figures, from the runs' ``predictions_test.csv`` artifacts: ground truth vs
prediction per data set (one line per grid row) and the test steering distribution."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from steerlab.display.plots import plot_prediction_trace, plot_steering_distribution
from steerlab.reporting.grid import run_title
from steerlab.reporting.mlflow_runs import read_predictions
from steerlab.reporting.paper import dataset_label
from steerlab.reporting.selection import Problem, Selection


def representative_runs(sel: Selection, dataset: str) -> list[tuple[str, str, int]]:
    """Per grid row, its finished run of the lowest seed: ``[(row, run_id, seed), ...]``."""
    out = []
    for r in sel.grid.rows:
        st = sel.status[
            (sel.status["dataset"] == dataset)
            & (sel.status["row"] == r)
            & (sel.status["status"] == "finished")
        ].sort_values("seed")
        if len(st):
            out.append((r, st.iloc[0]["run_id"], int(st.iloc[0]["seed"])))
    return out


def trace_figure(
    tracking_uri: str | None,
    sel: Selection,
    dataset: str,
    out: str | Path,
    problems: list[Problem] | None = None,
) -> Path | None:
    """Ground truth vs prediction over the consecutive test frames of ``dataset``, one line per
    grid row (its lowest finished seed), with a zoomed panel (the paper's plot0/plot1). Frames
    are those of the first row's ``predictions_test.csv``; the other runs are matched by
    (sequence, frame). None (and a ``no-predictions`` problem) when nothing can be drawn."""
    ref: pd.DataFrame | None = None
    series: dict[str, np.ndarray] = {}
    for r, run_id, seed in representative_runs(sel, dataset):
        pred = read_predictions(tracking_uri, run_id)
        what = run_title(sel.grid, dataset, r, seed)
        if pred is None:
            if problems is not None:
                problems.append(Problem("no-predictions", what, "no predictions_test.csv", run_id))
            continue
        if ref is None:
            ref = pred[np.isfinite(pd.to_numeric(pred["target_deg"], errors="coerce"))]
            ref = ref[["sequence", "frame", "target_deg"]].reset_index(drop=True)
            if ref.empty:
                if problems is not None:
                    problems.append(Problem("no-predictions", what, "unlabelled test split"))
                return None
        merged = ref.merge(
            pred[["sequence", "frame", "prediction_deg"]], how="left", on=["sequence", "frame"]
        )
        series[f"{sel.grid.labels[r]} (seed {seed})"] = merged["prediction_deg"].to_numpy(float)
    if ref is None or not series:
        return None
    return plot_prediction_trace(
        ref["target_deg"].to_numpy(float),
        series,
        Path(out),
        title=f"{sel.grid.experiment}, {dataset_label(dataset)}: test ground truth vs prediction",
    )


def distribution_figure(tracking_uri: str | None, sel: Selection, out: str | Path) -> Path | None:
    """The test steering distribution of each data set (the labels of one representative run's
    ``predictions_test.csv``), one histogram per data set; None when there are none."""
    splits = {}
    for d in sel.datasets:
        for _, run_id, _ in representative_runs(sel, d):
            pred = read_predictions(tracking_uri, run_id)
            if pred is not None:
                target = pd.to_numeric(pred["target_deg"], errors="coerce").to_numpy(float)
                if np.isfinite(target).any():
                    splits[f"{dataset_label(d)} test"] = target[np.isfinite(target)]
                    break
    if not splits:
        return None
    return plot_steering_distribution(
        splits, Path(out), title=f"{sel.grid.experiment}: test steering distribution"
    )
