"""The report's tables (``ReportTable``): the paper's table (test accuracy at 5 deg and SD per data
set, the published value beside each) and the extended table (accuracy at 1..5 deg, MAE, RMSE,
the |label|-bucket accuracies); the closed-loop table is in ``closed_loop_table``. Below the
grid rows: the all-zeros baseline, and the expert ceiling where the runs logged it
(``baseline_ceiling/test/...``: the simulator's data; older runs and real data sets have none,
and then the table has no such row)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import pandas as pd

from steerlab.reporting.cells import Cell, baseline_cell, grid_cell, has_metric, paper_text, unit
from steerlab.reporting.grid import ExpectedGrid, row_header
from steerlab.reporting.paper import PAPER_METRICS, PAPER_NOTE, dataset_label, published
from steerlab.reporting.selection import Problem, Selection, select
from steerlab.runs.contract import (
    CAMERA_LEAK_METRICS,
    CEILING_REFERENCE,
    REFERENCE_LABELS,
    ZERO_REFERENCE,
    split_metric_name,
)

EXTENDED_METRICS = (
    "acc@1",
    "acc@2",
    "acc@3",
    "acc@4",
    "acc@5",
    "mae",
    "rmse",
    "acc@5_y0-5",
    "acc@5_y5-20",
    "acc@5_y20-inf",
    *CAMERA_LEAK_METRICS,
)
METRIC_HEADERS = {
    **{f"acc@{t}": f"acc@{t} (%)" for t in range(1, 6)},
    "sd": "SD (deg)",
    "mae": "MAE (deg)",
    "rmse": "RMSE (deg)",
    "acc@5_y0-5": "acc@5 |y| 0-5 (%)",
    "acc@5_y5-20": "acc@5 |y| 5-20 (%)",
    "acc@5_y20-inf": "acc@5 |y| >=20 (%)",
    "bias_corr_cx": "bias r(cx)",
    "bias_corr_pitch": "bias r(pitch)",
    "bias_abs_mean_deg": "mean |bias| (deg)",
}
CELL_NOTE = (
    "Cells: mean ± std over seeds (sample std, ddof=1; no std when n=1), n = values averaged. "
    "acc@t: % of test frames with |error| < t deg (acc@5 |y| A-B: among frames with "
    "A <= |label| < B deg); SD: population SD of the predictions, deg; MAE, RMSE: deg. "
    "bias r(cx), r(pitch): the correlation over the test sequences of each one's mean error "
    "with its camera's cx and pitch; mean |bias|: deg. "
    "'k/n seeds': only k of the n expected runs finished; 'missing': no run (see the list)."
)


@dataclass
class Column:
    key: str
    metric: str
    header: str
    dataset: str | None = None  # None: the row's data set (extended table)
    paper: bool = False  # a "paper" column follows


@dataclass
class Row:
    id: str  # unique in the HTML page: paper-<row>, paper-baseline, extended-<dataset>-<row>
    key: str  # the row's tag value, or "baseline" / "ceiling" (a reference row)
    labels: list[str]
    kind: str  # "run" | "baseline"
    cells: dict[str, Cell]
    dataset: str | None = None

    @property
    def complete(self) -> bool:
        return all(c.status in ("ok", "empty", "ref") for c in self.cells.values())


@dataclass
class ReportTable:
    """A report table; ``frame()`` gives it as displayed, ``tidy()`` one line per cell."""

    name: str  # "paper" | "extended" | "closed_loop"
    experiment: str
    title: str
    index: list[str]  # the headers of the label columns
    columns: list[Column]
    rows: list[Row]
    notes: list[str] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)
    #: the table's CSV where it is not ``tidy()`` (the comparison's numbers, unformatted)
    long_form: pd.DataFrame | None = None

    @property
    def complete(self) -> bool:
        return all(r.complete for r in self.rows)

    def header(self) -> list[str]:
        out = list(self.index)
        for col in self.columns:
            out.append(col.header)
            if col.paper:
                out.append(f"{col.header.split(' (')[0]} paper")
        return out

    def body(self) -> list[list[str]]:
        out = []
        for row in self.rows:
            line = list(row.labels)
            for col in self.columns:
                cell = row.cells[col.key]
                line.append(cell.text)
                if col.paper:
                    line.append(paper_text(col.metric, cell.paper))
            out.append(line)
        return out

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.body(), columns=self.header())

    def tidy(self) -> pd.DataFrame:
        lines = []
        for row in self.rows:
            for col in self.columns:
                c = row.cells[col.key]
                lines.append(
                    {
                        "table": self.name,
                        "row_id": row.id,
                        "row": row.key,
                        "label": row.labels[-1],
                        "dataset": col.dataset or row.dataset,
                        "metric": col.metric,
                        "unit": unit(col.metric),
                        "mean": c.mean,
                        "std": c.std,
                        "n": c.n,
                        "expected": c.expected,
                        "status": c.status,
                        "text": c.text,
                        "paper": c.paper,
                    }
                )
        return pd.DataFrame(lines)

    def row(self, key: str, dataset: str | None = None) -> Row:
        for r in self.rows:
            if r.key == key and (dataset is None or r.dataset == dataset):
                return r
        raise KeyError(key)


def slug(text: str) -> str:
    """``text`` as a piece of an HTML id."""
    return re.sub(r"[^A-Za-z0-9_-]+", "-", str(text))


def reference_rows(
    sel: Selection, cols: list[Column], dataset: str | None, prefix: str
) -> list[Row]:
    """The reference rows under a table's grid rows: the all-zeros baseline
    (``<prefix>-baseline``), and the expert ceiling (``<prefix>-ceiling``) when some of the
    runs of the table's data sets (``dataset``: of that one) logged it. ``dataset`` None: each
    column's own data set."""
    refs = [("baseline", ZERO_REFERENCE)]
    ceiling = [split_metric_name(c.metric, reference=CEILING_REFERENCE) for c in cols]
    datasets = sel.datasets if dataset is None else [dataset]
    if any(has_metric(sel.chosen(d), ceiling) for d in datasets):
        refs.append(("ceiling", CEILING_REFERENCE))
    rows = []
    for key, ref in refs:
        cells = {c.key: baseline_cell(sel, c.dataset or dataset, c.metric, ref) for c in cols}
        label = REFERENCE_LABELS[ref]
        labels = [label] if dataset is None else [dataset_label(dataset), label]
        rows.append(Row(f"{prefix}-{key}", key, labels, "baseline", cells, dataset))
    return rows


def paper_table(
    grid: ExpectedGrid,
    runs: pd.DataFrame,
    *,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
    partial: bool = False,
) -> ReportTable:
    """The paper's table: one row per grid row (+ the all-zeros baseline), per data set the test
    accuracy at 5 deg (%) and the SD (deg) with the published value beside each."""
    return build_paper_table(select(grid, runs, budget, datasets), partial)


def build_paper_table(sel: Selection, partial: bool) -> ReportTable:
    """``paper_table`` of a selection made already."""
    grid = sel.grid
    cols = [
        Column(f"{d}:{m}", m, f"{dataset_label(d)} {METRIC_HEADERS[m]}", dataset=d, paper=True)
        for d in sel.datasets
        for m in PAPER_METRICS
    ]
    rows = []
    for r in grid.rows:
        cells = {}
        for col in cols:
            cell = grid_cell(sel, col.dataset, r, col.metric, partial)
            cell.paper = published(grid.experiment, r, col.dataset, col.metric)
            cells[col.key] = cell
        rows.append(Row(f"paper-{slug(r)}", r, [grid.labels[r]], "run", cells))
    rows += reference_rows(sel, cols, None, "paper")
    return ReportTable(
        "paper",
        grid.experiment,
        grid.title,
        [row_header(grid)],
        cols,
        rows,
        [CELL_NOTE, PAPER_NOTE],
        sel.problems,
    )


def extended_table(
    grid: ExpectedGrid,
    runs: pd.DataFrame,
    *,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
    partial: bool = False,
) -> ReportTable:
    """Accuracy at 1..5 deg, MAE, RMSE and the |label|-bucket accuracies: one row per data set
    and grid row (+ the all-zeros baseline of each data set)."""
    return build_extended_table(select(grid, runs, budget, datasets), partial)


def build_extended_table(sel: Selection, partial: bool) -> ReportTable:
    """``extended_table`` of a selection made already."""
    grid = sel.grid
    cols = [Column(m, m, METRIC_HEADERS[m]) for m in EXTENDED_METRICS]
    rows = []
    for d in sel.datasets:
        for r in grid.rows:
            cells = {c.key: grid_cell(sel, d, r, c.metric, partial) for c in cols}
            labels = [dataset_label(d), grid.labels[r]]
            rows.append(Row(f"extended-{slug(d)}-{slug(r)}", r, labels, "run", cells, d))
        rows += reference_rows(sel, cols, d, f"extended-{slug(d)}")
    return ReportTable(
        "extended",
        grid.experiment,
        grid.title,
        ["data set", row_header(grid)],
        cols,
        rows,
        [CELL_NOTE],
        sel.problems,
    )
