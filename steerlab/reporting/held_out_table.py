"""The held-out camera table: per grid row, the runs' own test split and drive beside the same
frames and roads through a camera none of them saw (``python -m steerlab.heldout``, metrics
``runs.contract.held_out_metric_name``), and what the new camera costs: each run's held-out
value minus its own, mean over seeds with a Student t 95 % interval over the paired seeds. The
reference rows are the all-zeros baseline and the expert ceiling on the held-out test split and
the expert and zero steering on the held-out drive."""

from __future__ import annotations

import numpy as np
import pandas as pd

from steerlab.reporting.cells import Cell, grid_cell, has_metric, stats_cell, values
from steerlab.reporting.grid import row_header
from steerlab.reporting.paper import dataset_label
from steerlab.reporting.selection import Selection
from steerlab.reporting.statistics import t_interval
from steerlab.reporting.tables import Column, ReportTable, Row, slug
from steerlab.runs.contract import (
    CEILING_REFERENCE,
    REFERENCE_LABELS,
    ZERO_REFERENCE,
    drive_metric_name,
    held_out_metric_name,
    mlflow_metric_name,
    split_metric_name,
)

ACC = split_metric_name("acc@5")
AUTONOMY = drive_metric_name("autonomy")
#: the metric whose presence makes the table
HELD_OUT_MARKERS = (held_out_metric_name(ACC), held_out_metric_name(AUTONOMY))
#: the columns: (key, header, the metric, its metric in the reference rows {row: name})
_DRIVE_REFS = ("expert", "zero")
_OPEN_REFS = {"baseline": ZERO_REFERENCE, "ceiling": CEILING_REFERENCE}
#: the difference columns: (key, header, held-out metric, own metric)
DIFFERENCES = (
    ("test:acc@5:delta", "Δ test acc@5 (pts)", held_out_metric_name(ACC), ACC),
    (
        "drive:autonomy:delta",
        "Δ autonomy (pts)",
        held_out_metric_name(AUTONOMY),
        held_out_metric_name(AUTONOMY, own_camera=True),
    ),
)
REFERENCES = (
    ("baseline", REFERENCE_LABELS[ZERO_REFERENCE]),
    ("ceiling", REFERENCE_LABELS[CEILING_REFERENCE]),
    ("expert", "expert driver"),
    ("zero", "zero steering"),
)
HELD_OUT_NOTE = (
    "Own: the runs' own test split (its cameras) and their own drive of the same roads (the "
    "first roads of each world, as many as the held-out drive drove); held-out: the same test "
    "frames rendered through the held-out camera (tag heldout_camera of each run: its field of "
    "view and principal point, outside the training cameras) and the same roads driven "
    "through it (python -m steerlab.heldout). Mean |bias|: the mean over the test sequences of "
    "|mean error| (the held-out camera has one principal point, so no correlation with cx). "
    "Cells: mean ± std over seeds (n = runs). "
    "Δ: each run's held-out value minus its own (points), mean over seeds [Student t 95 % "
    "interval over the paired seeds; - for fewer than 2]. Reference rows: on the held-out "
    "frames and roads, averaged over the runs."
)


def _open(metric: str, header: str, key: str, held_out: bool = True):
    name = (
        held_out_metric_name(split_metric_name(metric)) if held_out else split_metric_name(metric)
    )
    refs = {
        row: held_out_metric_name(split_metric_name(metric, reference=r))
        for row, r in _OPEN_REFS.items()
    }
    return Column(key, name, header), refs if held_out else {}


def _drive(metric: str, header: str, key: str, own: bool = False):
    name = held_out_metric_name(drive_metric_name(metric), own_camera=own)
    refs = (
        {}
        if own
        else {p: held_out_metric_name(drive_metric_name(metric, policy=p)) for p in _DRIVE_REFS}
    )
    return Column(key, name, header), refs


def columns() -> list[tuple[Column, dict[str, str]]]:
    """Each column with its metric in each reference row; the Δ columns have none."""
    return [
        _open("acc@5", "test acc@5, own (%)", "test:acc@5:own", held_out=False),
        _open("acc@5", "test acc@5, held-out (%)", "test:acc@5"),
        (Column(DIFFERENCES[0][0], DIFFERENCES[0][2], DIFFERENCES[0][1]), {}),
        _open("mae", "test MAE, held-out (deg)", "test:mae"),
        _open("bias_abs_mean_deg", "mean |bias|, held-out (deg)", "test:bias_abs_mean_deg"),
        _drive("autonomy", "autonomy, own (%)", "drive:autonomy:own", own=True),
        _drive("autonomy", "autonomy, held-out (%)", "drive:autonomy"),
        (Column(DIFFERENCES[1][0], DIFFERENCES[1][2], DIFFERENCES[1][1]), {}),
        _drive("interventions_per_km", "interventions/km, held-out", "drive:interventions_per_km"),
        _drive("on_policy_acc_5deg", "on-policy acc@5, held-out (%)", "drive:on_policy"),
    ]


def paired_differences(runs: pd.DataFrame, held_out: str, own: str) -> list[float]:
    """Each run's ``held_out`` minus ``own`` (steerlab names), in points, where it has both."""
    cols = [mlflow_metric_name(n) for n in (held_out, own)]
    if not all(c in runs for c in cols):
        return []
    a, b = (pd.to_numeric(runs[c], errors="coerce").to_numpy(dtype=float) for c in cols)
    keep = np.isfinite(a) & np.isfinite(b)
    return [float(x) for x in (a[keep] - b[keep]) * 100.0]


def difference_cell(diffs: list[float], status: Cell) -> Cell:
    """``mean [t lo, hi] (n=k)`` of the paired differences; ``status`` (the held-out metric's
    own cell) keeps ``k/n seeds`` and ``missing``."""
    if status.status not in ("ok", "partial"):
        return status
    if not diffs:
        return Cell("-", "empty")
    mean = float(np.mean(diffs))
    lo, hi = t_interval(diffs)
    bounds = "-" if not np.isfinite(lo) else f"{lo:+.1f}, {hi:+.1f}"
    std = float(np.std(diffs, ddof=1)) if len(diffs) > 1 else None
    return Cell(f"{mean:+.1f} [{bounds}] (n={len(diffs)})", status.status, mean, std, len(diffs))


def build_held_out_table(sel: Selection, partial: bool) -> ReportTable | None:
    """The held-out camera table (name ``held_out_camera``), or None when no selected run was
    evaluated through a held-out camera."""
    if not has_metric(sel.runs, list(HELD_OUT_MARKERS)):
        return None
    specs = columns()
    cols = [c for c, _ in specs]
    deltas = {key: (h, o) for key, _, h, o in DIFFERENCES}
    rows = []
    for d in sel.datasets:
        for r in sel.grid.rows:
            cells = {}
            for c in cols:
                cell = grid_cell(sel, d, r, c.metric, partial, prefix="")
                if c.key in deltas:
                    cell = difference_cell(
                        paired_differences(sel.chosen(d, r), *deltas[c.key]), cell
                    )
                cells[c.key] = cell
            labels = [dataset_label(d), sel.grid.labels[r]]
            rows.append(Row(f"held_out_camera-{slug(d)}-{slug(r)}", r, labels, "run", cells, d))
        done = sel.chosen(d)
        for ref, label in REFERENCES:
            names = [refs[ref] for _, refs in specs if ref in refs]
            if not has_metric(done, names):
                continue
            cells = {}
            for c, refs in specs:
                cells[c.key] = (
                    stats_cell(c.metric, values(done, "", refs[ref]), "ref", 0)
                    if ref in refs
                    else Cell("-", "ref")
                )
            row_id = f"held_out_camera-{slug(d)}-{ref}"
            rows.append(Row(row_id, ref, [dataset_label(d), label], "baseline", cells, d))
    return ReportTable(
        "held_out_camera",
        sel.grid.experiment,
        sel.grid.title,
        ["data set", row_header(sel.grid)],
        cols,
        rows,
        [HELD_OUT_NOTE],
        sel.problems,
    )
