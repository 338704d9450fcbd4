"""A report table's cells: a metric over a grid row's seeds as ``mean ± std (n=k)`` in its
displayed unit (accuracy and autonomy in %, distances in m, angles in deg, ...), or what keeps a
cell from having one (``k/n seeds``, ``missing``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from steerlab.reporting.mlflow_runs import WALL_TIME
from steerlab.reporting.selection import Selection
from steerlab.runs.contract import (
    ZERO_REFERENCE,
    mlflow_metric_name,
    parse_drive_metric_name,
    split_metric_name,
)

#: units of the closed-loop metrics (``steerlab.evaluation.closed_loop.METRIC_KEYS``) as displayed
DRIVE_UNITS = {
    "km": "km",
    "interventions": "count",
    "interventions_per_km": "1/km",
    "autonomy": "%",
    "mean_abs_lateral_m": "m",
    "max_abs_lateral_m": "m",
    "collisions": "count",
    "lane_departures": "count",
    "whiteness_deg_s": "deg/s",
    "on_policy_acc_5deg": "%",
    "on_policy_acc_5deg_y0-5": "%",
    "on_policy_acc_5deg_y5-20": "%",
    "on_policy_acc_5deg_y20-inf": "%",
    "elapsed_s": "s",
}
#: units of the values the report derives from MLflow's run info (``runs.WALL_TIME``)
RUN_UNITS = {WALL_TIME: "min"}


@dataclass
class Cell:
    """One table cell. ``status``: ``ok`` | ``partial`` (mean over fewer seeds than expected,
    ``partial=True``) | ``incomplete`` (``k/n seeds``) | ``missing`` | ``empty`` (finished, but
    no value) | ``ref`` (a reference row). ``mean``/``std`` are in the displayed unit (%, deg);
    ``paper`` is the published value (paper table only)."""

    text: str
    status: str
    mean: float | None = None
    std: float | None = None
    n: int = 0
    expected: int = 0
    paper: float | None = None


def leaf(metric: str) -> str:
    """The metric's own name without its stage/scenario prefix (``drive/overall/autonomy`` ->
    ``autonomy``, ``val/acc@5`` -> ``acc@5``)."""
    drive = parse_drive_metric_name(metric)
    return drive.metric if drive is not None else metric.rsplit("/", 1)[-1]


def is_percent(metric: str) -> bool:
    """Accuracies and the drive's shares (``DRIVE_UNITS`` "%"): fractions in MLflow, shown in
    %."""
    name = leaf(metric)
    return name.startswith("acc") or DRIVE_UNITS.get(name) == "%"


def unit(metric: str) -> str:
    if is_percent(metric):
        return "%"
    if metric in RUN_UNITS:
        return RUN_UNITS[metric]
    drive = parse_drive_metric_name(metric)
    return DRIVE_UNITS.get(drive.metric, "deg") if drive is not None else "deg"


def fmt(metric: str, value: float) -> str:
    """Accuracy and autonomy (%) and minutes with 1 decimal, metres with 3, everything else
    with 2."""
    if is_percent(metric) or unit(metric) == "min":
        return f"{value:.1f}"
    if unit(metric) == "m":
        return f"{value:.3f}"
    return f"{value:.2f}"


def paper_text(metric: str, value: float | None) -> str:
    return "-" if value is None else fmt(metric, value)


def values(runs: pd.DataFrame, name: str, metric: str) -> list[float]:
    """The finite values of ``name/metric`` (``name=""``: ``metric`` is the whole name) over
    ``runs``, in the displayed unit."""
    col = mlflow_metric_name(f"{name}/{metric}") if name else mlflow_metric_name(metric)
    if col not in runs:
        return []
    scale = 100.0 if is_percent(metric) else 1.0
    v = pd.to_numeric(runs[col], errors="coerce").to_numpy(dtype=float)
    return [float(x) * scale for x in v if np.isfinite(x)]


def stats_cell(metric: str, vals: list[float], status: str, expected: int) -> Cell:
    """``mean ± std (n=k)`` of ``vals`` (sample std, ddof=1; none when k=1), or ``-``."""
    if not vals:
        return Cell("-", "empty" if status == "ok" else status, n=0, expected=expected)
    mean = float(np.mean(vals))
    std = float(np.std(vals, ddof=1)) if len(vals) > 1 else None
    text = fmt(metric, mean) + (f" ± {fmt(metric, std)}" if std is not None else "")
    return Cell(f"{text} (n={len(vals)})", status, mean, std, len(vals), expected)


def grid_cell(
    sel: Selection, dataset: str, row: str, metric: str, partial: bool, prefix: str = "test"
) -> Cell:
    """The cell of a grid row: ``prefix/metric`` (``prefix=""``: ``metric`` is the whole name)
    over the row's seeds, or ``k/n seeds`` / ``missing``."""
    st = sel.status[(sel.status["dataset"] == dataset) & (sel.status["row"] == row)]
    expected = len(st)
    finished = int((st["status"] == "finished").sum())
    present = int((st["status"] != "missing").sum())
    if finished < expected and (not partial or finished == 0):
        if present == 0:
            return Cell("missing", "missing", expected=expected)
        return Cell(f"{finished}/{expected} seeds", "incomplete", n=0, expected=expected)
    cell = stats_cell(metric, values(sel.chosen(dataset, row), prefix, metric), "ok", expected)
    if finished < expected:
        cell.text += f" [{finished}/{expected} seeds]"
        cell.status = "partial"
    return cell


def baseline_cell(
    sel: Selection, dataset: str, metric: str, reference: str = ZERO_REFERENCE
) -> Cell:
    """A reference row's cell over the data set's runs: the all-zeros baseline
    (``baseline_zero/test/<metric>``) or the expert ceiling (``reference="ceiling"``:
    ``baseline_ceiling/test/<metric>``)."""
    name = split_metric_name(metric, reference=reference)
    return stats_cell(metric, values(sel.chosen(dataset), "", name), "ref", 0)


def has_metric(runs: pd.DataFrame, names: list[str]) -> bool:
    """Whether any of ``runs`` has a value of any of the metrics ``names`` (steerlab names):
    e.g. a reference row that older runs did not log (``baseline_ceiling/test/acc@5``)."""
    cols = [mlflow_metric_name(n) for n in names]
    return any(pd.to_numeric(runs[c], errors="coerce").notna().any() for c in cols if c in runs)
