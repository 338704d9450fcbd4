"""Each row of a report against the table's reference row: paired differences over seeds with
their t and sequence-bootstrap intervals, whether they are significant, the smallest difference
the measured spread could detect and the seeds the paper's own gap would need
(``steerlab.reporting.statistics`` has the definitions).

The reference row is the first row of the experiment's grid (``hydra.sweeper.params``): MAE in
Table 1, RGB in Table 2, fusion at the input in Table 3, RGB in the camera experiments, the
baseline variant in the drive ablation. ``make_report`` turns a ``Comparison`` into the
comparison table (Markdown, LaTeX, CSV, HTML, the summary run) and ``as_json`` into the JSON of
``python -m steerlab.report output=json``."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from steerlab.display.numbers import interval, number
from steerlab.errors import check_choice
from steerlab.reporting.cells import Cell, is_percent
from steerlab.reporting.closed_loop_table import has_drive_metrics
from steerlab.reporting.grid import row_header
from steerlab.reporting.paper import PAPER_METRICS, dataset_label, published
from steerlab.reporting.selection import Selection
from steerlab.reporting.statistics import (
    COMPARED_METRICS,
    SequenceSums,
    detectable_difference,
    excludes_zero,
    seeds_needed,
    sequence_bootstrap,
    t_interval,
)
from steerlab.reporting.tables import Column, ReportTable, Row, slug
from steerlab.runs.contract import drive_metric_name, mlflow_metric_name

#: the closed-loop metrics compared when the runs drove (t interval only: a drive is not split
#: into test sequences)
DRIVE_COMPARED = ("autonomy", "interventions_per_km")
#: how each compared metric is named in the comparison (test metrics by their own name)
LABELS = {
    "acc@5": "acc@5",
    "sd": "SD",
    "mae": "MAE",
    "autonomy": "autonomy",
    "interventions_per_km": "interventions/km",
}
UNITS = {
    "acc@5": "pts",
    "sd": "deg",
    "mae": "deg",
    "autonomy": "pts",
    "interventions_per_km": "/km",
}
COMPARISON_NOTE = (
    "Δ: the mean over seeds of (row - reference) for runs paired by seed (same seed, same data); "
    "acc@5 and autonomy in percentage points, SD and MAE in deg. t 95%: Student t interval over "
    "the paired seeds; boot 95%: bootstrap over whole test sequences (2,000 replicates, the same "
    "draw for every seed of a data set). *: both intervals exclude zero. detectable: the "
    "smallest true Δ a paired t test (5% level, 80% power) finds with this many seeds and this "
    "spread of Δ; paper Δ: the paper's own gap (the mean over LiVi-Set and PandoraDriving on "
    "data sets it does not have); seeds for paper Δ: the seeds that would detect it with the "
    "measured spread of Δ."
)
#: a run's predictions: (run_id) -> the ``predictions_test.csv`` frame, or None
PredictionReader = Callable[[str], pd.DataFrame | None]


@dataclass
class MetricComparison:
    """One metric of a row against the reference, in its displayed unit."""

    metric: str
    n: int  # paired seeds
    diff: float  # mean paired difference (row - reference)
    std: float  # sample std of the paired differences (nan for n < 2)
    ci95: tuple[float, float]
    ci95_bootstrap: tuple[float, float] | None  # None: no predictions (or a drive metric)
    significant: bool
    detectable: float  # smallest detectable mean difference (nan for n < 2)
    paper_gap: float | None  # the paper's row - reference, None where it has none
    seeds_for_paper_gap: int | None


@dataclass
class RowComparison:
    dataset: str
    row: str
    label: str
    reference: str
    seeds: list[int]  # the seeds of the row's finished runs
    #: per metric the values over ``seeds`` (displayed unit); None for a seed without it
    values: dict[str, list[float | None]]
    vs_reference: dict[str, MetricComparison] | None  # None for the reference row itself


@dataclass
class Comparison:
    experiment: str
    reference: str
    metrics: tuple[str, ...]
    rows: list[RowComparison] = field(default_factory=list)


def _metric_column(metric: str) -> str:
    if metric in DRIVE_COMPARED:
        return mlflow_metric_name(drive_metric_name(metric))
    return mlflow_metric_name(f"test/{metric}")


def _by_seed(runs: pd.DataFrame, metric: str) -> dict[int, float]:
    """``{seed: value}`` of the metric (displayed unit) over ``runs`` (finite values only)."""
    col = _metric_column(metric)
    if col not in runs:
        return {}
    scale = 100.0 if is_percent(metric) else 1.0
    out = {}
    for seed, value in zip(runs["seed"], pd.to_numeric(runs[col], errors="coerce"), strict=True):
        if not pd.isna(seed) and np.isfinite(value):
            out[int(seed)] = float(value) * scale
    return out


def _paper_gap(experiment: str, row: str, reference: str, dataset: str, metric: str):
    """The paper's row - reference for ``metric`` on ``dataset``; on a data set the paper does
    not have, the mean of its gaps on its data sets; None where it publishes no value."""
    if metric not in PAPER_METRICS:
        return None

    def gap(d: str) -> float | None:
        a, b = published(experiment, row, d, metric), published(experiment, reference, d, metric)
        return None if a is None or b is None else a - b

    own = gap(dataset)
    if own is not None:
        return own
    gaps = [g for d in ("livi", "pandora") if (g := gap(d)) is not None]
    return float(np.mean(gaps)) if gaps else None


def compare(
    sel: Selection, read_predictions: PredictionReader | None = None, reference: str | None = None
) -> Comparison:
    """Every row of the selection against ``reference`` (default: the grid's first row), per
    data set. ``read_predictions`` gives a run's test predictions for the sequence bootstrap
    (None: no bootstrap intervals)."""
    grid = sel.grid
    reference = reference or grid.rows[0]
    check_choice("reference", reference, grid.rows)
    metrics = COMPARED_METRICS + (DRIVE_COMPARED if has_drive_metrics(sel.runs) else ())
    out = Comparison(grid.experiment, reference, metrics)
    sums: dict[str, SequenceSums | None] = {}

    def sums_of(run_id: str) -> SequenceSums | None:
        if run_id not in sums:
            frame = read_predictions(run_id) if read_predictions else None
            sums[run_id] = None if frame is None else SequenceSums.from_predictions(frame)
        return sums[run_id]

    for dataset in sel.datasets:
        ref_runs = sel.chosen(dataset, reference)
        for row in grid.rows:
            runs = sel.chosen(dataset, row)
            by_seed = {m: _by_seed(runs, m) for m in metrics}
            seeds = sorted({int(s) for s in runs["seed"].dropna()})
            values = {m: [by_seed[m].get(s) for s in seeds] for m in metrics}
            vs = None
            if row != reference:
                vs = {
                    m: _compare_metric(
                        sel,
                        m,
                        runs,
                        ref_runs,
                        by_seed[m],
                        _by_seed(ref_runs, m),
                        sums_of,
                        _paper_gap(grid.experiment, row, reference, dataset, m),
                    )
                    for m in metrics
                }
            label = grid.labels[row]
            out.rows.append(RowComparison(dataset, row, label, reference, seeds, values, vs))
    return out


def _compare_metric(sel, metric, runs, ref_runs, mine, theirs, sums_of, paper_gap):
    paired = sorted(set(mine) & set(theirs))
    diffs = [mine[s] - theirs[s] for s in paired]
    n = len(diffs)
    diff = float(np.mean(diffs)) if diffs else math.nan
    std = float(np.std(diffs, ddof=1)) if n > 1 else math.nan
    ci = t_interval(diffs)
    boot = None
    if metric in COMPARED_METRICS and paired:
        pairs = []
        for s in paired:
            a = sums_of(str(runs.loc[runs["seed"] == s, "run_id"].iloc[0]))
            b = sums_of(str(ref_runs.loc[ref_runs["seed"] == s, "run_id"].iloc[0]))
            if a is None or b is None or a.sequences != b.sequences:
                pairs = []
                break
            pairs.append((a, b))
        if pairs:
            boot = sequence_bootstrap(pairs)[metric]
    significant = excludes_zero(ci, boot) if boot is not None else excludes_zero(ci)
    gap_seeds = None if paper_gap is None else seeds_needed(std, paper_gap)
    return MetricComparison(
        metric,
        n,
        diff,
        std,
        ci,
        boot,
        significant,
        detectable_difference(std, n),
        paper_gap,
        gap_seeds,
    )


# --------------------------------------------------------------------------- outputs


def comparison_table(comparison: Comparison, sel: Selection) -> ReportTable:
    """The comparison as a report table: per data set and row the seeds, for acc@5 Δ (``*``:
    significant), its t and bootstrap intervals, the detectable Δ, the paper's Δ and the seeds
    it needs; for the other metrics Δ and both intervals (``t / bootstrap``)."""
    first, *others = comparison.metrics
    cols = [
        Column("seeds", "seeds", "seeds"),
        Column(f"{first}:diff", first, f"Δ {LABELS[first]} ({UNITS[first]})"),
        Column(f"{first}:t", first, "t 95%"),
        Column(f"{first}:boot", first, "bootstrap 95%"),
        Column(f"{first}:detectable", first, f"detectable ({UNITS[first]})"),
        Column(f"{first}:paper", first, f"paper Δ ({UNITS[first]})"),
        Column(f"{first}:needed", first, "seeds for paper Δ"),
    ]
    for m in others:
        cols += [
            Column(f"{m}:diff", m, f"Δ {LABELS[m]} ({UNITS[m]})"),
            Column(f"{m}:both", m, f"{LABELS[m]} 95% (t / bootstrap)"),
        ]
    rows = []
    for rc in comparison.rows:
        cells = {"seeds": Cell(str(len(rc.seeds)), "ok", n=len(rc.seeds))}
        for m in comparison.metrics:
            c = None if rc.vs_reference is None else rc.vs_reference[m]
            if c is None:
                texts = {"diff": "reference"}
            else:
                boot = "" if c.ci95_bootstrap is None else f" / {interval(c.ci95_bootstrap)}"
                needed = c.seeds_for_paper_gap
                texts = {
                    "diff": number(c.diff, sign=True) + (" *" if c.significant else ""),
                    "t": interval(c.ci95),
                    "boot": interval(c.ci95_bootstrap),
                    "both": interval(c.ci95) + boot,
                    "detectable": number(c.detectable),
                    "paper": number(c.paper_gap, sign=True),
                    "needed": "-" if needed is None else str(needed),
                }
            for col in cols:
                if col.metric == m and col.key != "seeds":
                    part = col.key.split(":", 1)[1]
                    text = texts.get(part, "")
                    cells[col.key] = Cell(text, "ref" if c is None else "ok")
        kind = "reference" if rc.vs_reference is None else "run"
        rid = f"comparison-{slug(rc.dataset)}-{slug(rc.row)}"
        labels = [dataset_label(rc.dataset), rc.label]
        rows.append(Row(rid, rc.row, labels, kind, cells, rc.dataset))
    return ReportTable(
        "comparison",
        comparison.experiment,
        f"{sel.grid.title}: each row against {sel.grid.labels[comparison.reference]}",
        ["data set", row_header(sel.grid)],
        cols,
        rows,
        [COMPARISON_NOTE],
        sel.problems,
    )


def _finite(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def _pair(iv: tuple[float, float] | None) -> list[float | None] | None:
    return None if iv is None else [_finite(iv[0]), _finite(iv[1])]


def comparison_frame(comparison: Comparison) -> pd.DataFrame:
    """The comparison in long form (``comparison_table.csv``): one line per data set, row and
    metric with the row's mean and std over seeds and, against the reference, ``n, diff,
    diff_std, ci95_low, ci95_high, boot_low, boot_high, significant, detectable, paper_gap,
    seeds_for_paper_gap`` (empty for the reference row)."""
    lines = []
    for rc in comparison.rows:
        for m in comparison.metrics:
            vals = [v for v in rc.values[m] if v is not None]
            line = {
                "dataset": rc.dataset,
                "row": rc.row,
                "label": rc.label,
                "reference": rc.reference,
                "metric": m,
                "unit": UNITS[m],
                "n_seeds": len(vals),
                "mean": float(np.mean(vals)) if vals else None,
                "std": float(np.std(vals, ddof=1)) if len(vals) > 1 else None,
            }
            c = None if rc.vs_reference is None else rc.vs_reference[m]
            if c is not None:
                boot = c.ci95_bootstrap or (None, None)
                line.update(
                    n=c.n,
                    diff=_finite(c.diff),
                    diff_std=_finite(c.std),
                    ci95_low=_finite(c.ci95[0]),
                    ci95_high=_finite(c.ci95[1]),
                    boot_low=boot[0],
                    boot_high=boot[1],
                    significant=c.significant,
                    detectable=_finite(c.detectable),
                    paper_gap=c.paper_gap,
                    seeds_for_paper_gap=c.seeds_for_paper_gap,
                )
            lines.append(line)
    return pd.DataFrame(lines)


def as_json(comparison: Comparison, budget: str | None = None) -> dict:
    """The object ``python -m steerlab.report output=json`` prints: ``{"experiment",
    "reference_row", "budget", "rows": [{"row", "label", "dataset", "n_seeds", "seeds",
    "metrics": {metric: {"mean", "std", "values"}}, "vs_reference": {metric: {"diff",
    "ci95", "ci95_bootstrap", "significant", "n", "std", "detectable", "paper_gap",
    "seeds_for_paper_gap"}} | null}]}``; numbers in the displayed units (accuracy in %,
    differences in points), null where a value does not exist."""
    rows = []
    for rc in comparison.rows:
        metrics = {}
        for m in comparison.metrics:
            vals = [v for v in rc.values[m] if v is not None]
            metrics[m] = {
                "mean": float(np.mean(vals)) if vals else None,
                "std": float(np.std(vals, ddof=1)) if len(vals) > 1 else None,
                "values": rc.values[m],
            }
        vs = None
        if rc.vs_reference is not None:
            vs = {
                m: {
                    "diff": _finite(c.diff),
                    "ci95": _pair(c.ci95),
                    "ci95_bootstrap": _pair(c.ci95_bootstrap),
                    "significant": c.significant,
                    "n": c.n,
                    "std": _finite(c.std),
                    "detectable": _finite(c.detectable),
                    "paper_gap": c.paper_gap,
                    "seeds_for_paper_gap": c.seeds_for_paper_gap,
                }
                for m, c in rc.vs_reference.items()
            }
        rows.append(
            {
                "row": rc.row,
                "label": rc.label,
                "dataset": rc.dataset,
                "n_seeds": len(rc.seeds),
                "seeds": rc.seeds,
                "metrics": metrics,
                "vs_reference": vs,
            }
        )
    return {
        "experiment": comparison.experiment,
        "reference_row": comparison.reference,
        "budget": budget,
        "rows": rows,
    }
