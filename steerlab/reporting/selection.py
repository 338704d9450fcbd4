"""Which runs a report uses: the runs of one budget (and the data sets asked for) matched to the
experiment's grid, one per expected (data set, row, seed): the latest FINISHED one, else the
latest of any status. What is missing, failed, unfinished, outside the grid or a superseded
duplicate becomes a ``Problem``; nothing is averaged over silently.

Runs are matched by their tags, never by their names (the runs of every ``variant`` of the drive
ablation share one name). A DAgger iteration's training run (tag ``dagger_iteration``) belongs
only to the DAgger row of its iteration; a row of the sweep takes only runs without that tag
(iteration 0 of a DAgger run trains on the expert data alone, with the same tags as the last
variant's own runs, and is not one of them)."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd

from steerlab.errors import ConfigError, DataError
from steerlab.reporting.grid import ExpectedGrid, row_tags, run_label, run_title
from steerlab.reporting.paper import order_datasets
from steerlab.runs.contract import NO_VALUE, TAG_DAGGER_ITERATION

#: grid tags added after runs were first logged: a run without one (``-``) predates it and ran
#: with the group's default, so it fits a grid that does not sweep that group
LATER_TAGS = ("variant", "camera")

#: the columns of ``run_status`` (and ``runs.csv``): one line per expected run
STATUS_COLUMNS = (
    "dataset",
    "row",
    "seed",
    "run_name",
    "status",
    "mlflow_status",
    "run_id",
    "runs",
    "detail",
)


@dataclass(frozen=True)
class Problem:
    """Something the report left out or could not find.

    ``kind``: ``missing`` | ``failed`` | ``unfinished`` (these make a report incomplete) |
    ``outside-grid`` | ``duplicate`` | ``no-predictions`` | ``reused`` (an expected run taken
    from another experiment with the same results fingerprint, ``reporting.borrowed``) (notes).
    """

    kind: str
    what: str
    detail: str = ""
    run_id: str | None = None

    INCOMPLETE = ("missing", "failed", "unfinished")

    def __str__(self) -> str:
        return f"{self.kind}: {self.what}" + (f" ({self.detail})" if self.detail else "")


@dataclass
class Selection:
    """The runs of one report: ``runs`` fit the grid (all statuses); ``status`` has one line per
    expected run (``dataset, row, seed, run_name, status, mlflow_status, run_id, runs``)."""

    grid: ExpectedGrid
    runs: pd.DataFrame
    status: pd.DataFrame
    datasets: list[str]
    budget: str | None
    problems: list[Problem]

    @property
    def complete(self) -> bool:
        return bool((self.status["status"] == "finished").all())

    def chosen(self, dataset: str, row: str | None = None) -> pd.DataFrame:
        """The finished runs used for ``dataset`` (and ``row``), oldest first."""
        st = self.status
        keep = (st["dataset"] == dataset) & (st["status"] == "finished")
        if row is not None:
            keep &= st["row"] == row
        ids = list(st.loc[keep, "run_id"])
        return self.runs[self.runs["run_id"].isin(ids)]


def _budget_counts(runs: pd.DataFrame) -> str:
    counts = runs["budget"].fillna(NO_VALUE).value_counts().sort_index()
    return ", ".join(f"{b} ({n} runs)" for b, n in counts.items())


def select(
    grid: ExpectedGrid,
    runs: pd.DataFrame,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
) -> Selection:
    """Match ``runs`` (from ``load_runs``) to the experiment's grid.

    ``budget=None`` requires the runs to be of one budget (``ConfigError`` listing them
    otherwise); ``datasets`` restricts the columns (default: the data sets in the runs; the
    paper's first). Runs outside the grid and superseded duplicates become notes in ``problems``.
    """
    name = grid.experiment
    runs = runs.copy()
    runs["budget"] = runs["budget"].fillna(NO_VALUE)
    for tag in LATER_TAGS:
        runs[tag] = runs[tag].fillna(NO_VALUE) if tag in runs else NO_VALUE
    if TAG_DAGGER_ITERATION not in runs:
        runs[TAG_DAGGER_ITERATION] = None
    if budget is None:
        budgets = sorted(runs["budget"].unique())
        if len(budgets) > 1:
            raise ConfigError(
                f"the runs of {name} have several budgets: {_budget_counts(runs)}; "
                "choose one with budget=NAME"
            )
        budget = budgets[0] if budgets else None
    else:
        budget = str(budget)
        if len(runs) and not (runs["budget"] == budget).any():
            raise DataError(
                f"budget={budget!r}: no runs of {name} with that budget; "
                f"found {_budget_counts(runs)}"
            )
        runs = runs[runs["budget"] == budget]
    wanted = list(datasets) if datasets else (grid.datasets or [])
    if datasets:
        runs = runs[runs["dataset"].isin(wanted)]
    problems: list[Problem] = []
    fits = []
    keys = ["run_id", "run_name", "experiment", "dataset", "loss", "fusion", "camera", "seed"]
    keys.append("variant")
    for run in runs[[*keys, TAG_DAGGER_ITERATION]].itertuples(index=False):
        why = _outside_grid(grid, run)
        if why:
            problems.append(Problem("outside-grid", str(run.run_name), why, run.run_id))
        fits.append(not why)
    runs = runs[fits] if len(runs) else runs
    present = order_datasets(wanted or runs["dataset"].dropna())
    status, notes = _status(grid, runs, present)
    problems = (
        [
            Problem(r.status, run_title(grid, r.dataset, r.row, r.seed), r.detail, r.run_id)
            for r in status.itertuples(index=False)
            if r.status != "finished"
        ]
        + notes
        + problems
    )
    return Selection(grid, runs.reset_index(drop=True), status, present, budget, problems)


def _outside_grid(grid: ExpectedGrid, run: Any) -> str:
    """Why ``run`` is not one of the grid's runs ("" when it is)."""
    if run.experiment != grid.experiment:
        return f"tag experiment={run.experiment or '(none)'}, not {grid.experiment}"
    for key, value in grid.fixed.items():
        have = getattr(run, key)
        if have != value and not (key in LATER_TAGS and have == NO_VALUE):
            return f"{key}={have}, the experiment fixes {key}={value}"
    iteration = _iteration(getattr(run, TAG_DAGGER_ITERATION))
    keys = grid.row_keys
    found = {k: getattr(run, k) for k in keys}
    if iteration is not None:
        if not grid.dagger_rows:
            return f"a DAgger iteration (dagger_iteration={iteration}); the grid has no DAgger rows"
        found[TAG_DAGGER_ITERATION] = iteration
    if not any(row_tags(grid, r) == found for r in grid.rows):
        why = ", ".join(f"{k}={v}" for k, v in found.items()) + " is not in the grid"
        if iteration == "0":
            why += " (DAgger's iteration 0: expert data only; the variant's row is its own runs)"
        return why
    if pd.isna(run.seed) or int(run.seed) not in grid.seeds:
        return f"seed={run.seed} is not in the grid"
    if grid.datasets and run.dataset not in grid.datasets:
        return f"dataset={run.dataset} is not in the grid"
    return ""


def _iteration(value: Any) -> str | None:
    """A run's ``dagger_iteration`` tag, or None for a run that is not a DAgger iteration's."""
    return None if value is None or pd.isna(value) else str(value)


def _status(
    grid: ExpectedGrid, runs: pd.DataFrame, datasets: list[str]
) -> tuple[pd.DataFrame, list]:
    """One status line per expected run, and a ``duplicate`` note per run chosen among several."""
    lines, notes = [], []
    iterations = runs[TAG_DAGGER_ITERATION].map(_iteration)
    for dataset, row, seed in itertools.product(datasets, grid.rows, grid.seeds):
        label = run_label(grid, dataset, row, seed)
        keep = (runs["dataset"] == dataset) & (runs["seed"] == seed)
        tags = row_tags(grid, row)
        for key, value in tags.items():
            keep &= (iterations if key == TAG_DAGGER_ITERATION else runs[key]) == value
        if TAG_DAGGER_ITERATION not in tags:
            keep &= iterations.isna()
        mine = runs[keep]
        line = {"dataset": dataset, "row": row, "seed": seed, "run_name": label}
        if mine.empty:
            lines.append({**line, "status": "missing", "mlflow_status": "", "run_id": None})
            lines[-1].update(runs=0, detail="no run")
            continue
        finished = mine[mine["status"] == "FINISHED"]
        run = (finished if len(finished) else mine).iloc[-1]  # the latest (runs: oldest first)
        state = str(run["status"])
        kind = {"FINISHED": "finished", "FAILED": "failed"}.get(state, "unfinished")
        detail = "" if kind == "finished" else f"run {run['run_id']}, {state}"
        if kind != "finished" and isinstance(run.get("error"), str) and run["error"]:
            detail += f": {run['error'].splitlines()[0][:200]}"
        lines.append({**line, "status": kind, "mlflow_status": state, "run_id": run["run_id"]})
        lines[-1].update(runs=len(mine), detail=detail)
        if len(mine) > 1:
            others = ", ".join(r for r in mine["run_id"] if r != run["run_id"])
            detail = f"{len(mine)} runs; using {run['run_id']} ({state}), not {others}"
            title = run_title(grid, dataset, row, seed)
            notes.append(Problem("duplicate", title, detail, run["run_id"]))
    return pd.DataFrame(lines, columns=STATUS_COLUMNS), notes


def run_status(
    grid: ExpectedGrid,
    runs: pd.DataFrame,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
) -> pd.DataFrame:
    """One line per expected run: ``dataset, row, seed, run_name, status`` (``finished`` |
    ``failed`` | ``unfinished`` | ``missing``), ``mlflow_status, run_id, runs, detail``."""
    return select(grid, runs, budget, datasets).status
