"""A whole report: read the experiment's runs, make the tables, write the files, figures and HTML
page into one folder, log them to the summary run (``make_report``), and the text the command
prints (``summary_text``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd

from steerlab.errors import DataError
from steerlab.files import write_text
from steerlab.reporting.borrowed import fill_reused
from steerlab.reporting.closed_loop_table import build_closed_loop_table
from steerlab.reporting.comparison import (
    Comparison,
    compare,
    comparison_frame,
    comparison_table,
)
from steerlab.reporting.figures import distribution_figure, trace_figure
from steerlab.reporting.formats import to_csv, to_latex, to_markdown
from steerlab.reporting.grid import ExpectedGrid, ExperimentConfigs
from steerlab.reporting.held_out_table import build_held_out_table
from steerlab.reporting.html import html_dom_ids, html_report
from steerlab.reporting.mlflow_runs import load_runs, read_predictions, store_uri
from steerlab.reporting.selection import Problem, Selection, select
from steerlab.reporting.summary import SUMMARY_RUN_NAME, log_summary_run
from steerlab.reporting.tables import ReportTable, build_extended_table, build_paper_table
from steerlab.runs.contract import NO_VALUE


@dataclass
class Report:
    """Everything ``make_report`` produced."""

    selection: Selection
    paper: ReportTable
    extended: ReportTable
    figures: dict[str, Path]
    files: list[Path]
    tracking_uri: str
    out: Path
    summary_run_id: str | None = None
    #: the closed-loop table; None when no run drove (``closed_loop_table``)
    closed_loop: ReportTable | None = None
    #: every row against the reference row (``comparison.compare``) and its table
    comparison: Comparison | None = None
    comparison_table: ReportTable | None = None
    #: the held-out camera table; None when no run was evaluated through one
    held_out: ReportTable | None = None

    @property
    def complete(self) -> bool:
        return self.selection.complete

    @property
    def problems(self) -> list[Problem]:
        return self.paper.problems

    def dom_ids(self) -> dict:
        """The element ids of ``report.html`` (see ``html_dom_ids``)."""
        return html_dom_ids(
            self.paper,
            self.extended,
            self.figures,
            self.closed_loop,
            self.comparison_table,
            self.held_out,
        )


def _write_tables(tables: list[ReportTable], sel: Selection, out: Path) -> list[Path]:
    """``<name>_table.{md,tex,csv}`` of each table and ``runs.csv`` (the status of every
    expected run)."""
    files: list[Path] = []
    for table in tables:
        for ext, text in (("md", to_markdown(table)), ("tex", to_latex(table))):
            path = out / f"{table.name}_table.{ext}"
            write_text(path, text)
            files.append(path)
        files.append(out / f"{table.name}_table.csv")
        to_csv(table, files[-1])
    write_text(out / "runs.csv", sel.status.to_csv(index=False))
    files.append(out / "runs.csv")
    return files


def _draw_figures(uri: str, sel: Selection, out: Path) -> dict[str, Path]:
    """``trace_<dataset>.png`` per data set and ``steering_distribution.png``, where drawable."""
    figures: dict[str, Path] = {}
    for d in sel.datasets:
        path = trace_figure(uri, sel, d, out / f"trace_{d}.png", sel.problems)
        if path is not None:
            figures[path.name] = path
    path = distribution_figure(uri, sel, out / "steering_distribution.png")
    if path is not None:
        figures[path.name] = path
    return figures


def make_report(
    experiment: ExperimentConfigs,
    tracking_uri: str | None,
    out: str | Path,
    *,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
    partial: bool = False,
    summary_run: bool = True,
    reference: str | None = None,
    seeds: Sequence[int] | None = None,
) -> Report:
    """Read the runs of ``experiment`` (its configs: the report command's
    ``steerlab.cli.experiment_grid.ComposedExperiment``), write the tables, figures and HTML
    page into ``out``, and (``summary_run``) log them to the MLflow summary run; every row is
    compared with ``reference`` (default: the grid's first row, ``comparison.compare``).
    ``seeds``: the seeds every row should have, in place of the experiment's and budget's. Raises
    ``DataError`` when the store holds no training run of the experiment (after the
    ``budget``/``datasets`` selection)."""
    uri = store_uri(tracking_uri)
    grid, runs = _grid_and_runs(experiment, uri, budget, seeds)
    sel = fill_reused(select(grid, runs, budget, datasets), uri, experiment)
    if sel.runs.empty:
        what = f"budget={sel.budget}" + (f", dataset={','.join(datasets)}" if datasets else "")
        outside = sum(p.kind == "outside-grid" for p in sel.problems)
        raise DataError(
            f"no runs of {experiment.name} ({what}) in {uri} fit its grid"
            + (f" ({outside} runs outside it, e.g. {sel.problems[-1]})" if outside else "")
        )
    paper, extended = build_paper_table(sel, partial), build_extended_table(sel, partial)
    closed_loop = build_closed_loop_table(sel, partial)
    held_out = build_held_out_table(sel, partial)
    comparison = compare(sel, lambda run_id: read_predictions(uri, run_id), reference)
    versus = comparison_table(comparison, sel)
    versus.long_form = comparison_frame(comparison)
    extra = [t for t in (closed_loop, held_out) if t is not None]
    tables = [paper, versus, extended, *extra]

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = _write_tables(tables, sel, out)
    figures = _draw_figures(uri, sel, out)
    files += list(figures.values())
    page = out / "report.html"
    meta = _page_meta(uri, sel)
    write_text(page, html_report(paper, extended, figures, meta, closed_loop, versus, held_out))
    files.append(page)
    report = Report(sel, paper, extended, figures, files, uri, out, closed_loop=closed_loop)
    report.held_out = held_out
    report.comparison, report.comparison_table = comparison, versus
    if summary_run:
        selection = f"budget={sel.budget};datasets={','.join(datasets) if datasets else 'all'}"
        report.summary_run_id = log_summary_run(
            uri,
            grid.mlflow_experiment,
            files,
            paper,
            selection,
            tags={"experiment": experiment.name, "budget": sel.budget or "-"},
            tables=[versus, *extra],
        )
    return report


def _grid_and_runs(
    experiment: ExperimentConfigs, uri: str, budget: str | None, seeds: Sequence[int] | None
) -> tuple[ExpectedGrid, pd.DataFrame]:
    """The experiment's grid (with the seeds of the runs' budget when they have one budget, or
    ``seeds``, said in its title) and its training runs in the store ``uri``; ``DataError``
    when there are none."""
    grid = experiment.grid()
    runs = load_runs(uri, grid.mlflow_experiment)
    if runs.empty:
        raise DataError(
            f"MLflow experiment {grid.mlflow_experiment!r} in {uri} has no training runs; "
            f"run python -m steerlab.train -m experiment={experiment.name} first"
        )
    budgets = [budget] if budget is not None else list(runs["budget"].unique())
    if len(budgets) == 1 and budgets[0] != NO_VALUE:  # the budget may set the seeds
        grid = experiment.grid(budget=str(budgets[0]))
    if seeds:
        chosen = sorted({int(s) for s in seeds})
        listed = ",".join(str(s) for s in chosen)
        title = f"{grid.title} Reported over {len(chosen)} seeds (seeds={listed})."
        grid = replace(grid, seeds=chosen, title=title)
    return grid, runs


def _page_meta(uri: str, sel: Selection) -> dict[str, str]:
    """The facts the HTML page lists above its tables."""
    return {
        "MLflow store": uri,
        "MLflow experiment": sel.grid.mlflow_experiment,
        "budget": sel.budget or "-",
        "data sets": ", ".join(sel.datasets),
        "expected runs": f"{len(sel.status)} ({len(sel.grid.rows)} rows x "
        f"{len(sel.grid.seeds)} seeds x {len(sel.datasets)} data sets)",
        "finished": str(int((sel.status["status"] == "finished").sum())),
        "generated": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }


def summary_text(report: Report) -> str:
    """What the command prints: the paper table (and the closed-loop table, when there is
    one), what is incomplete, where the files went."""
    sel = report.selection
    n_done = int((sel.status["status"] == "finished").sum())
    lines = [
        f"{sel.grid.experiment}: {sel.grid.title}",
        f"budget {sel.budget or '-'}; {n_done} of {len(sel.status)} expected runs finished "
        f"({report.tracking_uri})",
        "",
        to_markdown(report.paper, problems=False).rstrip(),
    ]
    if report.comparison_table is not None:
        versus = to_markdown(report.comparison_table, problems=False).rstrip()
        lines += ["", "Against the reference row:", "", versus]
    if report.closed_loop is not None:
        closed = to_markdown(report.closed_loop, problems=False).rstrip()
        lines += ["", "Closed-loop table:", "", closed]
    if report.held_out is not None:
        held_out = to_markdown(report.held_out, problems=False).rstrip()
        lines += ["", "Held-out camera table:", "", held_out]
    bad = [p for p in report.problems if p.kind in Problem.INCOMPLETE]
    notes = [p for p in report.problems if p.kind not in Problem.INCOMPLETE]
    if bad:
        lines += ["", f"INCOMPLETE: {len(bad)} expected runs did not finish:"]
        lines += [f"  {p}" for p in bad]
    if notes:
        lines += ["", "notes:"] + [f"  {p}" for p in notes]
    lines += ["", f"wrote {report.out}: " + ", ".join(p.name for p in report.files)]
    if report.summary_run_id:
        lines.append(
            f"MLflow: summary run {report.summary_run_id} ({SUMMARY_RUN_NAME}) in experiment "
            f"{sel.grid.mlflow_experiment}"
        )
    return "\n".join(lines)
