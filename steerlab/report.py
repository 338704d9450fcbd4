"""Experiment reports: the paper's tables from the training runs recorded in MLflow.

Command line (Hydra, ``conf/report.yaml``)::

    python -m steerlab.report experiment=table1 [budget=standard] [dataset=livi|[livi,pandora]]
                              [tracking_uri=URI] [out=DIR] [partial=true] [summary_run=false]
    python -m steerlab.report experiment=closed_loop      # or camera_shift: + the closed-loop table

Library (plain Python, e.g. in a notebook)::

    from steerlab.report import load_runs, paper_table, to_markdown
    runs = load_runs("sqlite:///outputs/mlflow.db", "table1", budget="standard")
    print(to_markdown(paper_table("table1", runs)))

What is expected comes from the experiment's config, ``conf/experiment/<name>.yaml``: the sweep
grid ``hydra.sweeper.params`` (e.g. ``loss: mae,mse,steeringloss,steeringloss2`` and
``seed: 0,1,2``) and the groups it fixes (``override /fusion: none``); see ``expected_grid``.
A grid sweeps ``loss`` or ``fusion`` (table1..3, camera_shift) or both (closed_loop: one row per
combination, the first key written the outer loop, labelled e.g. "RGB · SteeringLoss2").
The runs are those of the MLflow experiment named by its ``task_name`` whose tags (``dataset``,
``loss``, ``fusion``, ``seed``, ``budget``, ``experiment``) place them in that grid.

Rules (they never average silently over what happened to finish):

* A table cell is ``mean ± std (n=k)`` over the seeds: accuracy in % of test frames, SD (of the
  predictions), MAE and RMSE in degrees; ``std`` is the sample standard deviation over seeds
  (``ddof=1``), left out when ``n=1``. ``n`` counts the values averaged (a run whose |label|
  bucket was empty has no value for that bucket's accuracy).
* Each expected (data set, row, seed) is matched to one run: the latest FINISHED one; without
  one, the latest run of any status. A cell whose seeds did not all finish says ``k/n seeds``
  (or ``missing`` when no run exists at all) and every missing, FAILED or unfinished
  (RUNNING, SCHEDULED, KILLED) run is listed. ``partial=True`` shows the mean over the finished
  seeds instead, marked ``[k/n seeds]``. An incomplete report still exits 0, saying so.
* Columns: the data sets present in the runs (or those asked for with ``dataset=``), the paper's
  data sets first; beside each paper-table cell the paper's published value (``-`` for a data
  set the paper does not have, e.g. ``sim``). The all-zeros baseline row averages
  ``baseline_zero/test/*`` over all the finished runs of each data set.
* ``budget=null`` accepts the runs of a single budget; when the experiment holds runs of several
  budgets (tags ``smoke``, ``standard``, ``paper``, ``-``) it stops and asks for one: averaging
  over budgets would mix models trained for different lengths.
* Runs of the MLflow experiment that do not fit the grid (another experiment tag, fusion, loss or
  seed) are listed as notes and left out; so are earlier duplicates of a run.
* The summary run: each report logs its files to a run named ``report`` (tags
  ``steerlab.report=true``, ``steerlab.report.selection=budget=...;datasets=...``) in the same
  MLflow experiment, with the paper table as an MLflow table (``paper_table.json``). A report
  of the same selection deletes the previous summary run first (MLflow's soft delete; ``mlflow
  gc`` purges it), so there is one summary run per selection. ``load_runs`` ignores these runs.
* The closed-loop table (``closed_loop_table``) exists when the selected runs drove (metric
  ``drive/overall/autonomy``, logged by ``steerlab.train`` with ``closed_loop.enabled=true``):
  per grid row the open-loop val/test acc@5 (%) and test MAE (deg) beside the closed-loop
  autonomy (%), interventions/km, mean and max |lateral| (m), collisions, whiteness (deg/s) and
  the autonomy of each driven scenario, with the same cell rules; reference rows: the expert
  driver, zero steering (``drive/expert/...``, ``drive/zero/...``) and the all-zeros baseline.

Files written to ``out``: ``paper_table.{md,tex,csv}``, ``extended_table.{md,tex,csv}``,
``closed_loop_table.{md,tex,csv}`` (only when there is one; CSV in long form: one line per cell
with mean, std, n, expected, status and paper value), ``runs.csv``
(every expected run and its status), ``trace_<dataset>.png``, ``steering_distribution.png`` and
``report.html`` (self-contained: figures as ``data:`` URIs, inline CSS, no scripts, opens
offline). ``html_dom_ids`` lists the element ids a browser test can look for.
"""

from __future__ import annotations

import base64
import html
import itertools
import os
import re
import sys
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import pandas as pd
import yaml
from omegaconf import DictConfig, ListConfig, OmegaConf

from steerlab.cli.conf_dir import CONF_DIR
from steerlab.errors import ConfigError, DataError, check_choice, exit_on_user_error
from steerlab.runs.contract import mlflow_metric_name

#: tag that marks a summary run (``load_runs`` skips these runs)
SUMMARY_TAG = "steerlab.report"
#: tag naming the selection (budget, data sets) a summary run reports on
SELECTION_TAG = "steerlab.report.selection"
SUMMARY_RUN_NAME = "report"
#: the tags ``steerlab.train`` sets on a run, as columns of ``load_runs``
TAG_COLUMNS = (
    "dataset",
    "dataset_root",
    "loss",
    "fusion",
    "seed",
    "budget",
    "experiment",
    "output_dir",
    "best_checkpoint",
    "error",  # why a run FAILED (steerlab/runs/sweeps.py)
)
RUN_COLUMNS = ("run_id", "run_name", "status", "start_time", "end_time", "artifact_uri")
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
#: the groups a grid row can vary, and the config key that becomes the run's tag
ROW_GROUPS = {"loss": "name", "fusion": "at"}

PAPER_DATASETS = ("livi", "pandora")
DATASET_LABELS = {"livi": "LiVi-Set", "pandora": "PandoraDriving"}
PAPER_METRICS = ("acc@5", "sd")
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
)
METRIC_HEADERS = {
    **{f"acc@{t}": f"acc@{t} (%)" for t in range(1, 6)},
    "sd": "SD (deg)",
    "mae": "MAE (deg)",
    "rmse": "RMSE (deg)",
    "acc@5_y0-5": "acc@5 |y| 0-5 (%)",
    "acc@5_y5-20": "acc@5 |y| 5-20 (%)",
    "acc@5_y20-inf": "acc@5 |y| >=20 (%)",
}
ROW_LABELS = {
    "loss": {
        "mae": "MAE",
        "mse": "MSE",
        "steeringloss": "SteeringLoss",
        "steeringloss2": "SteeringLoss2",
    },
    "fusion": {"none": "none (RGB)"},
}
#: the parts of a row label where a grid sweeps both loss and fusion ("RGB · SteeringLoss2")
COMBINED_LABELS = {
    "loss": ROW_LABELS["loss"],
    "fusion": {
        "none": "RGB",
        "input": "orientations at input",
        **{f"conv{k}": f"orientations after conv{k}" for k in range(1, 6)},
    },
}
EXPERIMENT_ROW_LABELS = {
    "table2": {"none": "RGB", "input": "RGB + orientations"},
    "camera_shift": COMBINED_LABELS["fusion"],
    "camera_shift_wide": COMBINED_LABELS["fusion"],
}
#: joins the parts of a two-key row: its label ("RGB · MAE") and its tag values ("none+mae")
LABEL_JOIN = " · "
ROW_JOIN = "+"

# The paper's published values: Wan, Song, Lu, "Incorporating Orientations into End-to-end
# Driving Model for Steering Control", Tables 1-3 (accuracy at 5 degrees in %, SD of the
# predictions in degrees) on LiVi-Set (``livi``) and PandoraDriving (``pandora``). Keys: the
# experiment, then the row's tag value (``loss`` for table1, ``fusion`` for table2 and table3).
PAPER_VALUES: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "table1": {
        "mae": {"livi": (66.3, 5.34), "pandora": (72.2, 9.58)},
        "mse": {"livi": (56.3, 12.97), "pandora": (69.4, 15.34)},
        "steeringloss": {"livi": (61.8, 16.37), "pandora": (69.7, 15.57)},
        "steeringloss2": {"livi": (67.0, 14.73), "pandora": (76.4, 22.99)},
    },
    "table2": {
        "none": {"livi": (67.0, 14.73), "pandora": (76.4, 22.99)},
        "input": {"livi": (67.9, 15.12), "pandora": (77.9, 25.52)},
    },
    "table3": {
        "input": {"livi": (67.9, 15.12), "pandora": (77.9, 25.52)},
        "conv1": {"livi": (68.0, 15.07), "pandora": (75.5, 23.67)},
        "conv2": {"livi": (68.0, 14.90), "pandora": (72.3, 26.20)},
        "conv3": {"livi": (68.6, 14.75), "pandora": (78.1, 21.92)},
        "conv4": {"livi": (68.4, 15.10), "pandora": (77.2, 22.73)},
        "conv5": {"livi": (68.5, 14.91), "pandora": (75.5, 22.14)},
    },
}

CELL_NOTE = (
    "Cells: mean ± std over seeds (sample std, ddof=1; no std when n=1), n = values averaged. "
    "acc@t: % of test frames with |error| < t deg (acc@5 |y| A-B: among frames with "
    "A <= |label| < B deg); SD: population SD of the predictions, deg; MAE, RMSE: deg. "
    "'k/n seeds': only k of the n expected runs finished; 'missing': no run (see the list)."
)
PAPER_NOTE = "paper: the published value (Wan, Song, Lu); '-' where the paper has none."


# --------------------------------------------------------------------------- expected grid
def list_experiments(conf_dir: Path = CONF_DIR) -> list[str]:
    """The experiments a report can be made for (``conf/experiment/*.yaml``)."""
    return sorted(p.stem for p in (Path(conf_dir) / "experiment").glob("*.yaml"))


def _sweep_values(where: str, value: Any) -> list[str]:
    """The values of one sweeper parameter: ``a,b,c``, ``choice(a,b)``, ``range(0,3)``, a list."""
    if isinstance(value, list | tuple):
        values = [str(v) for v in value]
    elif isinstance(value, bool) or value is None:
        raise ConfigError(f"{where}={value!r} is not a list of values")
    elif isinstance(value, int | float):
        values = [str(value)]
    else:
        text = str(value).strip()
        m = re.fullmatch(r"range\(\s*(-?\d+)\s*(?:,\s*(-?\d+)\s*)?(?:,\s*(-?\d+)\s*)?\)", text)
        if m:
            nums = [int(g) for g in m.groups() if g is not None]
            values = [str(v) for v in range(*nums)]
        else:
            m = re.fullmatch(r"choice\((.*)\)", text)
            text = m.group(1) if m else text
            values = [v.strip().strip("'\"") for v in text.split(",")]
    if not values or any(v == "" for v in values):
        raise ConfigError(f"{where}={value!r}: cannot read the values (give a,b,c or range(a,b))")
    return values


def _train_choices(conf_dir: Path) -> dict[str, str]:
    """The group options ``conf/train.yaml`` chooses by default (``{"loss": "steeringloss2"}``)."""
    doc = yaml.safe_load((conf_dir / "train.yaml").read_text()) or {}
    choices = {}
    for entry in doc.get("defaults") or []:
        if isinstance(entry, dict):
            for key, value in entry.items():
                if re.fullmatch(r"\w+", str(key)) and value is not None:
                    choices[str(key)] = str(value)
    return choices


def _tag_value(conf_dir: Path, group: str, option: str) -> str:
    """The tag a run of ``group=option`` carries (``fusion=none`` -> its ``at``, ``none``)."""
    path = conf_dir / group / f"{option}.yaml"
    key = ROW_GROUPS.get(group, "name")
    if path.is_file():
        doc = yaml.safe_load(path.read_text()) or {}
        if isinstance(doc, dict) and key in doc:
            return str(doc[key])
    return option


def expected_grid(experiment: str, conf_dir: Path = CONF_DIR) -> dict[str, Any]:
    """What ``python -m steerlab.train -m experiment=<experiment>`` runs, from its config file.

    Returns ``{"experiment", "mlflow_experiment" (its task_name), "title" (the file's first
    comment), "row_keys" (the swept groups, as written: ["loss"], ["fusion"] or, for
    closed_loop, ["fusion", "loss"]), "row_key" (them joined by ``+``: "loss", "fusion",
    "fusion+loss"), "rows" (row names, in sweep order: the tag value, or the tag values joined
    by ``+`` for two keys, e.g. "none+steeringloss2"; the first key is the outer loop, as in
    Hydra's basic sweeper), "row_tags" (row -> {group: tag value}), "labels" (row -> display
    name, "RGB · SteeringLoss2" for two keys), "seeds" (ints), "fixed" (the tag value of a
    group that is not swept, e.g. {"fusion": "none"}), "datasets" (tag values if the sweep
    names data sets, else None)}``. A run is in row ``r`` when all of ``row_tags[r]`` match.
    """
    conf_dir = Path(conf_dir)
    check_choice("experiment", experiment, list_experiments(conf_dir))
    path = conf_dir / "experiment" / f"{experiment}.yaml"
    text = path.read_text()
    doc = yaml.safe_load(text) or {}
    params = ((doc.get("hydra") or {}).get("sweeper") or {}).get("params") or {}
    values = {
        str(k): _sweep_values(f"{path.name}: hydra.sweeper.params.{k}", v)
        for k, v in params.items()
    }
    chosen = _train_choices(conf_dir)
    for entry in doc.get("defaults") or []:
        if isinstance(entry, dict):
            for key, value in entry.items():
                m = re.fullmatch(r"override\s+/?(\w+)", str(key))
                if m and value is not None:
                    chosen[m.group(1)] = str(value)
    try:
        seeds = [int(s) for s in values.pop("seed", [str(doc.get("seed", 0))])]
    except ValueError:
        raise ConfigError(f"{path.name}: hydra.sweeper.params.seed must be integers") from None
    datasets = values.pop("dataset", None)
    if datasets is not None:
        datasets = [_tag_value(conf_dir, "dataset", d) for d in datasets]
    if not values or any(k not in ROW_GROUPS for k in values):
        raise ConfigError(
            f"{path.name}: a report needs {' and/or '.join(ROW_GROUPS)} swept (besides seed and "
            f"dataset) and nothing else; hydra.sweeper.params sweeps {sorted(values) or 'none'}"
        )
    row_keys = list(values)
    tag_values = [[_tag_value(conf_dir, k, o) for o in values[k]] for k in row_keys]
    row_tags = {
        ROW_JOIN.join(combo): dict(zip(row_keys, combo, strict=True))
        for combo in itertools.product(*tag_values)
    }
    rows = list(row_tags)
    fixed = {
        g: _tag_value(conf_dir, g, chosen[g]) for g in ROW_GROUPS if g not in values and g in chosen
    }
    if len(row_keys) == 1:
        (row_key,) = row_keys
        labels = {
            r: EXPERIMENT_ROW_LABELS.get(experiment, {}).get(r) or ROW_LABELS[row_key].get(r) or r
            for r in rows
        }
    else:
        labels = {
            r: LABEL_JOIN.join(COMBINED_LABELS[k].get(v) or v for k, v in row_tags[r].items())
            for r in rows
        }
    comments = [
        line.lstrip("#").strip()
        for line in text.splitlines()
        if line.startswith("#") and "@package" not in line
    ]
    return {
        "experiment": experiment,
        "mlflow_experiment": str(doc.get("task_name", "train")),
        "title": comments[0] if comments else experiment,
        "row_keys": row_keys,
        "row_key": ROW_JOIN.join(row_keys),
        "rows": rows,
        "row_tags": row_tags,
        "labels": labels,
        "seeds": seeds,
        "fixed": fixed,
        "datasets": datasets,
    }


def _grid(experiment: str | dict[str, Any]) -> dict[str, Any]:
    return expected_grid(experiment) if isinstance(experiment, str) else experiment


def row_tags(grid: dict[str, Any], row: str) -> dict[str, str]:
    """The tags a run of grid row ``row`` carries for the swept groups (``{"loss": "mae"}``,
    ``{"fusion": "none", "loss": "mae"}``)."""
    if "row_tags" in grid:
        return dict(grid["row_tags"][row])
    return {grid["row_key"]: row}


def _row_header(grid: dict[str, Any]) -> str:
    """The header of a table's row-label column: ``loss``, ``fusion``, ``fusion · loss``."""
    return LABEL_JOIN.join(grid.get("row_keys") or [grid["row_key"]])


# --------------------------------------------------------------------------- reading MLflow
def _store_uri(tracking_uri: str | None) -> str:
    """``tracking_uri``, else ``$MLFLOW_TRACKING_URI``, else ``outputs/mlflow.db``, with a
    relative SQLite path made absolute (as ``steerlab.runs.tracking.resolve_tracking_uri``) and a
    bare ``*.db`` path read as SQLite; a SQLite file that does not exist is refused (MLflow
    would create an empty store)."""
    uri = tracking_uri or os.environ.get("MLFLOW_TRACKING_URI") or "sqlite:///outputs/mlflow.db"
    if "://" not in uri and uri.endswith(".db"):
        uri = f"sqlite:///{uri}"
    prefix = "sqlite:///"
    if uri.startswith(prefix):
        rest, query = (uri[len(prefix) :].split("?", 1) + [""])[:2]
        path = Path(rest)
        uri = prefix + str(path if path.is_absolute() else path.resolve())
        uri += f"?{query}" if query else ""
        if not path.is_file():
            raise DataError(f"tracking_uri={uri}: no MLflow store there (file not found)")
    return uri


def _client(tracking_uri: str | None):
    from mlflow import MlflowClient

    return MlflowClient(_store_uri(tracking_uri))


def _experiment_id(client, name: str) -> str:
    from mlflow.exceptions import MlflowException

    try:
        exp = client.get_experiment_by_name(name)
    except MlflowException as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataError(f"tracking_uri={client.tracking_uri}: cannot read it ({msg})") from None
    if exp is None:
        raise DataError(
            f"no MLflow experiment {name!r} in {client.tracking_uri}; its runs come from "
            f"python -m steerlab.train -m experiment={name}"
        )
    return exp.experiment_id


def _search_all(client, experiment_id: str) -> list:
    runs, token = [], None
    while True:
        page = client.search_runs([experiment_id], max_results=1000, page_token=token)
        runs.extend(page)
        token = page.token
        if not token:
            return runs


def _time(ms: int | None) -> pd.Timestamp:
    return pd.to_datetime(ms, unit="ms", utc=True) if ms else pd.NaT


def load_runs(tracking_uri: str | None, experiment: str, budget: str | None = None) -> pd.DataFrame:
    """The training runs of the MLflow experiment ``experiment`` (the experiment config's
    ``task_name``: ``table1`` for ``experiment=table1``), oldest first.

    One row per run: ``run_id, run_name, status, start_time, end_time, artifact_uri``, the tags
    ``dataset, dataset_root, loss, fusion, seed`` (int, or <NA>), ``budget, experiment,
    output_dir, best_checkpoint, error`` (None where a run lacks one), and one column per metric
    under its MLflow name (``test/acc_at_5``; NaN where a run has none). Summary runs (tag
    ``steerlab.report=true``) and deleted runs are left out; ``budget`` keeps that budget's runs.
    Raises ``DataError`` when the store or the experiment does not exist.
    """
    client = _client(tracking_uri)
    exp_id = _experiment_id(client, experiment)
    rows = []
    for run in _search_all(client, exp_id):
        tags = run.data.tags
        if tags.get(SUMMARY_TAG) == "true":
            continue
        row = {
            "run_id": run.info.run_id,
            "run_name": run.info.run_name,
            "status": run.info.status,
            "start_time": _time(run.info.start_time),
            "end_time": _time(run.info.end_time),
            "artifact_uri": run.info.artifact_uri,
        }
        row.update({t: tags.get(t) for t in TAG_COLUMNS})
        row.update(run.data.metrics)
        rows.append(row)
    runs = pd.DataFrame(rows)
    for col in (*RUN_COLUMNS, *TAG_COLUMNS):
        if col not in runs:
            runs[col] = pd.Series(dtype=object)
    runs["seed"] = pd.to_numeric(runs["seed"], errors="coerce").astype("Int64")
    runs["budget"] = runs["budget"].fillna("-")  # as steerlab.train tags a run without one
    if budget is not None:
        runs = runs[runs["budget"] == str(budget)]
    return runs.sort_values(["start_time", "run_id"], kind="stable").reset_index(drop=True)


# --------------------------------------------------------------------------- completeness
@dataclass(frozen=True)
class Problem:
    """Something the report left out or could not find.

    ``kind``: ``missing`` | ``failed`` | ``unfinished`` (these make a report incomplete) |
    ``outside-grid`` | ``duplicate`` | ``no-predictions`` (notes).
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

    grid: dict[str, Any]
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


def _order_datasets(names: Iterable[str]) -> list[str]:
    names = list(dict.fromkeys(names))
    return [d for d in PAPER_DATASETS if d in names] + sorted(
        d for d in names if d not in PAPER_DATASETS
    )


def dataset_label(name: str) -> str:
    return DATASET_LABELS.get(name, name)


def run_label(grid: dict[str, Any], dataset: str, row: str, seed: int) -> str:
    """The run name ``steerlab.train`` gives that run: ``<dataset>-<loss>-<fusion>-s<seed>``."""
    key = {**grid["fixed"], **row_tags(grid, row)}
    return f"{dataset}-{key.get('loss', '?')}-{key.get('fusion', '?')}-s{seed}"


def _budget_counts(runs: pd.DataFrame) -> str:
    counts = runs["budget"].fillna("-").value_counts().sort_index()
    return ", ".join(f"{b} ({n} runs)" for b, n in counts.items())


def select(
    experiment: str | dict[str, Any],
    runs: pd.DataFrame,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
) -> Selection:
    """Match ``runs`` (from ``load_runs``) to the experiment's grid.

    ``budget=None`` requires the runs to be of one budget (``ConfigError`` listing them
    otherwise); ``datasets`` restricts the columns (default: the data sets in the runs; the
    paper's first). Runs outside the grid and superseded duplicates become notes in ``problems``.
    """
    grid = _grid(experiment)
    name = grid["experiment"]
    runs = runs.copy()
    runs["budget"] = runs["budget"].fillna("-")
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
    wanted = list(datasets) if datasets else (grid["datasets"] or [])
    if datasets:
        runs = runs[runs["dataset"].isin(wanted)]
    problems: list[Problem] = []
    fits = []
    keys = ["run_id", "run_name", "experiment", "dataset", "loss", "fusion", "seed"]
    for run in runs[keys].itertuples(index=False):
        why = _outside_grid(grid, run)
        if why:
            problems.append(Problem("outside-grid", str(run.run_name), why, run.run_id))
        fits.append(not why)
    runs = runs[fits] if len(runs) else runs
    present = _order_datasets(wanted or runs["dataset"].dropna())
    status, notes = _status(grid, runs, present)
    problems = (
        [
            Problem(r.status, r.run_name, r.detail, r.run_id)
            for r in status.itertuples(index=False)
            if r.status != "finished"
        ]
        + notes
        + problems
    )
    return Selection(grid, runs.reset_index(drop=True), status, present, budget, problems)


def _outside_grid(grid: dict[str, Any], run: Any) -> str:
    if run.experiment != grid["experiment"]:
        return f"tag experiment={run.experiment or '(none)'}, not {grid['experiment']}"
    for key, value in grid["fixed"].items():
        if getattr(run, key) != value:
            return f"{key}={getattr(run, key)}, the experiment fixes {key}={value}"
    keys = list(row_tags(grid, grid["rows"][0])) if grid["rows"] else []
    found = {k: getattr(run, k) for k in keys}
    if not any(row_tags(grid, r) == found for r in grid["rows"]):
        return ", ".join(f"{k}={v}" for k, v in found.items()) + " is not in the grid"
    if pd.isna(run.seed) or int(run.seed) not in grid["seeds"]:
        return f"seed={run.seed} is not in the grid"
    if grid["datasets"] and run.dataset not in grid["datasets"]:
        return f"dataset={run.dataset} is not in the grid"
    return ""


def _status(grid: dict, runs: pd.DataFrame, datasets: list[str]) -> tuple[pd.DataFrame, list]:
    lines, notes = [], []
    for dataset, row, seed in itertools.product(datasets, grid["rows"], grid["seeds"]):
        label = run_label(grid, dataset, row, seed)
        keep = (runs["dataset"] == dataset) & (runs["seed"] == seed)
        for key, value in row_tags(grid, row).items():
            keep &= runs[key] == value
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
            notes.append(Problem("duplicate", label, detail, run["run_id"]))
    return pd.DataFrame(lines, columns=STATUS_COLUMNS), notes


def run_status(
    experiment: str | dict[str, Any],
    runs: pd.DataFrame,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
) -> pd.DataFrame:
    """One line per expected run: ``dataset, row, seed, run_name, status`` (``finished`` |
    ``failed`` | ``unfinished`` | ``missing``), ``mlflow_status, run_id, runs, detail``."""
    return select(experiment, runs, budget, datasets).status


# --------------------------------------------------------------------------- tables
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
    key: str  # the row's tag value, or "baseline"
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

    name: str  # "paper" | "extended"
    experiment: str
    title: str
    index: list[str]  # the headers of the label columns
    columns: list[Column]
    rows: list[Row]
    notes: list[str] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)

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
                    line.append(_paper_text(col.metric, cell.paper))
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
                        "unit": _unit(col.metric),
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


def _leaf(metric: str) -> str:
    """The metric's own name without its stage/policy prefix (``drive/overall/autonomy`` ->
    ``autonomy``, ``val/acc@5`` -> ``acc@5``)."""
    return metric.rsplit("/", 1)[-1]


def _is_percent(metric: str) -> bool:
    leaf = _leaf(metric)
    return leaf.startswith("acc") or leaf == "autonomy"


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
    "elapsed_s": "s",
}


def _unit(metric: str) -> str:
    if _is_percent(metric):
        return "%"
    return DRIVE_UNITS.get(_leaf(metric), "deg") if metric.startswith("drive/") else "deg"


def _fmt(metric: str, value: float) -> str:
    """Accuracy and autonomy (%) with 1 decimal, metres with 3, everything else with 2."""
    if _is_percent(metric):
        return f"{value:.1f}"
    if _unit(metric) == "m":
        return f"{value:.3f}"
    return f"{value:.2f}"


def _paper_text(metric: str, value: float | None) -> str:
    return "-" if value is None else _fmt(metric, value)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", str(text))


def _values(runs: pd.DataFrame, name: str, metric: str) -> list[float]:
    col = mlflow_metric_name(f"{name}/{metric}") if name else mlflow_metric_name(metric)
    if col not in runs:
        return []
    scale = 100.0 if _is_percent(metric) else 1.0
    v = pd.to_numeric(runs[col], errors="coerce").to_numpy(dtype=float)
    return [float(x) * scale for x in v if np.isfinite(x)]


def _stats_cell(metric: str, values: list[float], status: str, expected: int) -> Cell:
    if not values:
        return Cell("-", "empty" if status == "ok" else status, n=0, expected=expected)
    mean = float(np.mean(values))
    std = float(np.std(values, ddof=1)) if len(values) > 1 else None
    text = _fmt(metric, mean) + (f" ± {_fmt(metric, std)}" if std is not None else "")
    return Cell(f"{text} (n={len(values)})", status, mean, std, len(values), expected)


def _grid_cell(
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
    values = _values(sel.chosen(dataset, row), prefix, metric)
    cell = _stats_cell(metric, values, "ok", expected)
    if finished < expected:
        cell.text += f" [{finished}/{expected} seeds]"
        cell.status = "partial"
    return cell


def _baseline_cell(sel: Selection, dataset: str, metric: str) -> Cell:
    values = _values(sel.chosen(dataset), "baseline_zero/test", metric)
    return _stats_cell(metric, values, "ref", expected=0)


def paper_table(
    experiment: str | dict[str, Any],
    runs: pd.DataFrame,
    *,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
    partial: bool = False,
) -> ReportTable:
    """The paper's table: one row per grid row (+ the all-zeros baseline), per data set the test
    accuracy at 5 deg (%) and the SD (deg) with the published value beside each."""
    return _paper_table(select(experiment, runs, budget, datasets), partial)


def _paper_table(sel: Selection, partial: bool) -> ReportTable:
    grid = sel.grid
    cols = [
        Column(f"{d}:{m}", m, f"{dataset_label(d)} {METRIC_HEADERS[m]}", dataset=d, paper=True)
        for d in sel.datasets
        for m in PAPER_METRICS
    ]
    published = PAPER_VALUES.get(grid["experiment"], {})
    rows = []
    for r in grid["rows"]:
        cells = {}
        for col in cols:
            cell = _grid_cell(sel, col.dataset, r, col.metric, partial)
            value = published.get(r, {}).get(col.dataset)
            cell.paper = None if value is None else value[PAPER_METRICS.index(col.metric)]
            cells[col.key] = cell
        rows.append(Row(f"paper-{_slug(r)}", r, [grid["labels"][r]], "run", cells))
    base = {c.key: _baseline_cell(sel, c.dataset, c.metric) for c in cols}
    rows.append(Row("paper-baseline", "baseline", ["all-zeros baseline"], "baseline", base))
    return ReportTable(
        "paper",
        grid["experiment"],
        grid["title"],
        [_row_header(grid)],
        cols,
        rows,
        [CELL_NOTE, PAPER_NOTE],
        sel.problems,
    )


def extended_table(
    experiment: str | dict[str, Any],
    runs: pd.DataFrame,
    *,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
    partial: bool = False,
) -> ReportTable:
    """Accuracy at 1..5 deg, MAE, RMSE and the |label|-bucket accuracies: one row per data set
    and grid row (+ the all-zeros baseline of each data set)."""
    return _extended_table(select(experiment, runs, budget, datasets), partial)


def _extended_table(sel: Selection, partial: bool) -> ReportTable:
    grid = sel.grid
    cols = [Column(m, m, METRIC_HEADERS[m]) for m in EXTENDED_METRICS]
    rows = []
    for d in sel.datasets:
        for r in grid["rows"]:
            cells = {c.key: _grid_cell(sel, d, r, c.metric, partial) for c in cols}
            labels = [dataset_label(d), grid["labels"][r]]
            rows.append(Row(f"extended-{_slug(d)}-{_slug(r)}", r, labels, "run", cells, d))
        cells = {c.key: _baseline_cell(sel, d, c.metric) for c in cols}
        labels = [dataset_label(d), "all-zeros baseline"]
        rows.append(Row(f"extended-{_slug(d)}-baseline", "baseline", labels, "baseline", cells, d))
    return ReportTable(
        "extended",
        grid["experiment"],
        grid["title"],
        ["data set", _row_header(grid)],
        cols,
        rows,
        [CELL_NOTE],
        sel.problems,
    )


# --------------------------------------------------------------------------- closed loop
#: the metric whose presence makes a closed-loop table (``steerlab.train`` with
#: ``closed_loop.enabled=true`` logs it)
DRIVE_MARKER = "drive/overall/autonomy"
#: the simulator's driving scenarios in the order of ``conf/closed_loop/default.yaml``
DRIVE_SCENARIOS = ("highway", "rural", "urban", "obstacles")
#: ``drive/<x>/...`` that are not scenarios of the model's driving
DRIVE_NOT_SCENARIOS = ("overall", "expert", "zero")
#: the closed-loop table's columns: (key, metric (steerlab name), header, source)
#: source: "open" (a stage metric of the model), "drive" (``drive/overall/<m>`` of the model)
CLOSED_LOOP_OPEN = (
    ("val:acc@5", "val/acc@5", "val acc@5 (%)"),
    ("test:acc@5", "test/acc@5", "test acc@5 (%)"),
    ("test:mae", "test/mae", "test MAE (deg)"),
)
CLOSED_LOOP_DRIVE = (
    ("autonomy", "autonomy (%)"),
    ("interventions_per_km", "interventions/km"),
    ("mean_abs_lateral_m", "mean |lateral| (m)"),
    ("max_abs_lateral_m", "max |lateral| (m)"),
    ("collisions", "collisions"),
    ("whiteness_deg_s", "whiteness (deg/s)"),
)
CLOSED_LOOP_NOTE = (
    "Cells: mean ± std over seeds (sample std, ddof=1; no std when n=1), n = values averaged; "
    "'k/n seeds': only k of the n expected runs finished; 'missing': no run (see the list). "
    "Open loop: val acc@5 on the validation split (its cameras), test acc@5 and MAE on the test "
    "split (%: share of frames with |error| < 5 deg; deg). Closed loop, the tested weights "
    "driving held-out roads (through the test camera): autonomy = 1 - interventions x 6 s / "
    "elapsed time, in % (overall and per scenario); interventions (lane departures and "
    "collisions) per km driven; mean and max |distance from the planned path|, m; collisions "
    "per run (the count summed over its episodes), mean over seeds; whiteness: RMS rate of "
    "change of the steering, deg/s. "
    "Reference rows: the expert driver and zero steering on the same roads "
    "(drive/expert, drive/zero), the all-zeros baseline on the test split (baseline_zero); "
    "each averaged over all finished runs."
)


def _drive_columns(runs: pd.DataFrame) -> list[str]:
    """The MLflow columns of ``runs`` that hold a value."""
    return [c for c in runs.columns if str(c).startswith("drive/") and runs[c].notna().any()]


def has_drive_metrics(runs: pd.DataFrame) -> bool:
    """Whether any of ``runs`` has a closed-loop metric (``drive/overall/autonomy``)."""
    col = mlflow_metric_name(DRIVE_MARKER)
    return col in runs and bool(pd.to_numeric(runs[col], errors="coerce").notna().any())


def driven_scenarios(runs: pd.DataFrame) -> list[str]:
    """The scenarios the runs' models drove (``drive/<scenario>/autonomy``), the simulator's
    order first, others after in alphabetical order."""
    found = set()
    for col in _drive_columns(runs):
        parts = str(col).split("/")
        if len(parts) == 3 and parts[2] == "autonomy" and parts[1] not in DRIVE_NOT_SCENARIOS:
            found.add(parts[1])
    return [s for s in DRIVE_SCENARIOS if s in found] + sorted(found - set(DRIVE_SCENARIOS))


def closed_loop_table(
    experiment: str | dict[str, Any],
    runs: pd.DataFrame,
    *,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
    partial: bool = False,
) -> ReportTable | None:
    """The closed-loop table (name ``closed_loop``), or None when none of the selected runs
    drove (no ``drive/overall/autonomy``, e.g. table1..3).

    Per data set whose runs drove: one row per grid row with the open-loop ``val acc@5 (%)``,
    ``test acc@5 (%)``, ``test MAE (deg)`` and the closed-loop ``autonomy (%)``,
    ``interventions/km``, ``mean |lateral| (m)``, ``max |lateral| (m)``, ``collisions`` (per
    run), ``whiteness (deg/s)`` and ``autonomy <scenario> (%)`` of each driven scenario (mean ±
    std over seeds, the paper table's cell rules); then the reference rows ``expert driver``
    (``drive/expert/...``), ``zero steering`` (``drive/zero/...``) and the open-loop
    ``all-zeros baseline`` (``baseline_zero/...``), each over all finished runs.
    """
    return _closed_loop_table(select(experiment, runs, budget, datasets), partial)


def _closed_loop_table(sel: Selection, partial: bool) -> ReportTable | None:
    if not has_drive_metrics(sel.runs):
        return None
    grid = sel.grid
    scenarios = driven_scenarios(sel.runs)
    # (column, its metric in each reference row: {row key: steerlab name}); a grid row's cell
    # is the column's metric
    specs: list[tuple[Column, dict[str, str]]] = []
    for key, metric, header in CLOSED_LOOP_OPEN:
        specs.append((Column(key, metric, header), {"baseline": f"baseline_zero/{metric}"}))
    drive = [(m, h, "overall") for m, h in CLOSED_LOOP_DRIVE]
    drive += [("autonomy", f"autonomy {sc} (%)", sc) for sc in scenarios]
    for m, header, where in drive:
        metric = f"drive/{where}/{m}"
        key = metric.removeprefix("drive/").replace("/", ":")
        refs = {p: f"drive/{p}/{where}/{m}" for p in ("expert", "zero")}
        specs.append((Column(key, metric, header), refs))
    cols = [c for c, _ in specs]
    references = (
        ("expert", "expert driver"),
        ("zero", "zero steering"),
        ("baseline", "all-zeros baseline"),
    )
    rows = []
    col = mlflow_metric_name(DRIVE_MARKER)
    drove = sel.runs[pd.to_numeric(sel.runs[col], errors="coerce").notna()]
    for d in [d for d in sel.datasets if (drove["dataset"] == d).any()]:
        for r in grid["rows"]:
            cells = {c.key: _grid_cell(sel, d, r, c.metric, partial, prefix="") for c in cols}
            labels = [dataset_label(d), grid["labels"][r]]
            rows.append(Row(f"closed_loop-{_slug(d)}-{_slug(r)}", r, labels, "run", cells, d))
        done = sel.chosen(d)
        for ref, label in references:
            cells = {
                c.key: _stats_cell(c.metric, _values(done, "", refs[ref]), "ref", 0)
                if ref in refs
                else Cell("-", "ref")
                for c, refs in specs
            }
            row_id = f"closed_loop-{_slug(d)}-{ref}"
            rows.append(Row(row_id, ref, [dataset_label(d), label], "baseline", cells, d))
    return ReportTable(
        "closed_loop",
        grid["experiment"],
        grid["title"],
        ["data set", _row_header(grid)],
        cols,
        rows,
        [CLOSED_LOOP_NOTE],
        sel.problems,
    )


# --------------------------------------------------------------------------- table formats
def _incomplete_lines(problems: Iterable[Problem]) -> list[str]:
    return [str(p) for p in problems if p.kind in Problem.INCOMPLETE]


def to_markdown(table: ReportTable, problems: bool = True) -> str:
    """The table as GitHub Markdown, with its notes and (``problems``) the incomplete runs."""

    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    head = table.header()
    align = ["---"] * len(table.index) + ["---:"] * (len(head) - len(table.index))
    out = [line(head), "|" + "|".join(align) + "|"]
    out += [line(cells) for cells in table.body()]
    out += [""] + table.notes
    bad = _incomplete_lines(table.problems) if problems else []
    if bad:
        out += ["", f"INCOMPLETE: {len(bad)} expected runs did not finish:"]
        out += [f"- {p}" for p in bad]
    return "\n".join(out) + "\n"


_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "|": r"\textbar{}",
    ">=": r"$\geq$",
}


def _latex(text: str) -> str:
    pattern = "|".join(re.escape(k) for k in sorted(_LATEX_SPECIAL, key=len, reverse=True))
    text = re.sub(pattern, lambda m: _LATEX_SPECIAL[m.group(0)], text)
    return text.replace("±", r"$\pm$")


def to_latex(table: ReportTable) -> str:
    """The table as a LaTeX ``tabular`` (needs ``\\usepackage{booktabs}``), notes as comments."""
    head = table.header()
    spec = "l" * len(table.index) + "r" * (len(head) - len(table.index))
    out = [f"% steerlab report: {table.experiment}, {table.name} table ({table.title})"]
    out += [f"% {n}" for n in table.notes]
    out += [f"% {p}" for p in _incomplete_lines(table.problems)]
    out += [f"\\begin{{tabular}}{{{spec}}}", r"\toprule"]
    out.append(" & ".join(_latex(h) for h in head) + r" \\")
    out.append(r"\midrule")
    previous = None
    for row, cells in zip(table.rows, table.body(), strict=True):
        if row.kind == "baseline" and previous != "baseline":
            out.append(r"\midrule")
        previous = row.kind
        out.append(" & ".join(_latex(c) for c in cells) + r" \\")
    out += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(out) + "\n"


def to_csv(table: ReportTable, path: str | Path | None = None) -> str:
    """The table in long form (one line per cell: ``table, row_id, row, label, dataset, metric,
    unit, mean, std, n, expected, status, text, paper``); written to ``path`` if given."""
    text = table.tidy().to_csv(index=False)
    if path is not None:
        Path(path).write_text(text)
    return text


# --------------------------------------------------------------------------- figures
@contextmanager
def _quiet_downloads() -> Iterator[None]:
    """No MLflow download progress bars on stderr."""
    key = "MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR"
    old = os.environ.get(key)
    os.environ[key] = "false"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = old


def read_predictions(
    tracking_uri: str | None, run_id: str, split: str = "test"
) -> pd.DataFrame | None:
    """A run's ``predictions/predictions_<split>.csv`` (``sequence, frame, target_deg,
    prediction_deg``), or None when the run has no such artifact."""
    from mlflow.exceptions import MlflowException

    client = _client(tracking_uri)
    with tempfile.TemporaryDirectory() as tmp, _quiet_downloads():
        try:
            path = client.download_artifacts(run_id, f"predictions/predictions_{split}.csv", tmp)
            frame = pd.read_csv(path)
        except (MlflowException, OSError, pd.errors.ParserError):
            return None
    need = {"sequence", "frame", "target_deg", "prediction_deg"}
    return frame if need <= set(frame.columns) else None


def representative_runs(sel: Selection, dataset: str) -> list[tuple[str, str, int]]:
    """Per grid row, its finished run of the lowest seed: ``[(row, run_id, seed), ...]``."""
    out = []
    for r in sel.grid["rows"]:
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
    from steerlab.evaluation.plots import plot_prediction_trace

    ref: pd.DataFrame | None = None
    series: dict[str, np.ndarray] = {}
    for r, run_id, seed in representative_runs(sel, dataset):
        pred = read_predictions(tracking_uri, run_id)
        what = run_label(sel.grid, dataset, r, seed)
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
        series[f"{sel.grid['labels'][r]} (seed {seed})"] = merged["prediction_deg"].to_numpy(float)
    if ref is None or not series:
        return None
    return plot_prediction_trace(
        ref["target_deg"].to_numpy(float),
        series,
        Path(out),
        title=f"{sel.grid['experiment']}, {dataset_label(dataset)}: "
        "test ground truth vs prediction",
    )


def distribution_figure(tracking_uri: str | None, sel: Selection, out: str | Path) -> Path | None:
    """The test steering distribution of each data set (the labels of one representative run's
    ``predictions_test.csv``), one histogram per data set; None when there are none."""
    from steerlab.evaluation.plots import plot_steering_distribution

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
        splits, Path(out), title=f"{sel.grid['experiment']}: test steering distribution"
    )


# --------------------------------------------------------------------------- HTML
CSS = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #1d1d1f; max-width: 1400px; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #c8c8cc; padding: 0.3em 0.6em; }
thead th { background: #f0f0f3; }
td { text-align: right; white-space: nowrap; }
th[scope=row] { text-align: left; font-weight: normal; white-space: nowrap; }
td.paper-value { color: #555; background: #fafafa; }
td.incomplete, td.missing { background: #ffe9d6; color: #8a3b00; font-weight: bold; }
td.partial { background: #fff6d6; }
tr.baseline-row th, tr.baseline-row td { color: #555; font-style: italic; }
.status-complete { color: #1a6b2a; } .status-incomplete { color: #8a3b00; font-weight: bold; }
p.note { font-size: 0.85em; color: #444; max-width: 60em; }
img.report-figure { max-width: 100%; border: 1px solid #ddd; }
"""


def _html_table(table: ReportTable) -> str:
    esc = html.escape
    head = "".join(f'<th scope="col">{esc(h)}</th>' for h in table.header())
    lines = [
        f'<table id="{table.name}-table" class="report-table">',
        f"<thead><tr>{head}</tr></thead>",
        "<tbody>",
    ]
    for row in table.rows:
        cls = f"{row.kind}-row {'complete' if row.complete else 'incomplete'}"
        ds = f' data-dataset="{esc(row.dataset)}"' if row.dataset else ""
        cells = "".join(f'<th scope="row">{esc(label)}</th>' for label in row.labels)
        for col in table.columns:
            c = row.cells[col.key]
            dataset = col.dataset or row.dataset or ""
            cells += (
                f'<td class="cell {c.status}" data-dataset="{esc(dataset)}" '
                f'data-metric="{esc(col.metric)}">{esc(c.text)}</td>'
            )
            if col.paper:
                cells += (
                    f'<td class="paper-value" data-dataset="{esc(dataset)}" '
                    f'data-metric="{esc(col.metric)}">{esc(_paper_text(col.metric, c.paper))}</td>'
                )
        lines.append(
            f'<tr id="{esc(row.id)}" class="{cls}" data-row="{esc(row.key)}"{ds}>{cells}</tr>'
        )
    lines.append("</tbody></table>")
    lines += [f'<p class="note">{esc(n)}</p>' for n in table.notes]
    return "\n".join(lines)


def _figure_id(name: str) -> str:
    return f"fig-{_slug(Path(name).stem)}"


#: the id of the HTML section holding the closed-loop table
CLOSED_LOOP_SECTION = "closed-loop"


def html_report(
    paper: ReportTable,
    extended: ReportTable,
    figures: dict[str, Path],
    meta: dict[str, str] | None = None,
    closed_loop: ReportTable | None = None,
) -> str:
    """One self-contained HTML page: the tables (the closed-loop table, when there is one, in
    ``<section id="closed-loop">`` after the paper table), the problem list, the figures as
    ``data:`` URIs; inline CSS, no scripts, no external references (``html_dom_ids`` names its
    ids)."""
    esc = html.escape
    problems = paper.problems
    bad = [p for p in problems if p.kind in Problem.INCOMPLETE]
    notes = [p for p in problems if p.kind not in Problem.INCOMPLETE]
    state = "incomplete" if bad else "complete"
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>steerlab report: {esc(paper.experiment)}</title>",
        f"<style>{CSS}</style></head><body>",
        f"<h1>steerlab report: {esc(paper.experiment)}</h1>",
        f"<p>{esc(paper.title)}</p>",
    ]
    if meta:
        items = "".join(f"<li>{esc(k)}: {esc(str(v))}</li>" for k, v in meta.items())
        parts.append(f'<ul id="report-meta">{items}</ul>')
    summary = (
        f"INCOMPLETE: {len(bad)} expected runs did not finish; their cells say so"
        if bad
        else "complete: every expected run finished"
    )
    parts.append(f'<p id="report-status" class="status-{state}">{esc(summary)}</p>')
    if problems:
        items = "".join(
            f'<li class="problem {esc(p.kind)}">{esc(str(p))}</li>' for p in [*bad, *notes]
        )
        parts.append(f'<ul id="problems">{items}</ul>')
    parts += ["<h2>Paper table</h2>", _html_table(paper)]
    if closed_loop is not None:
        parts += [
            f'<section id="{CLOSED_LOOP_SECTION}">',
            "<h2>Closed-loop table</h2>",
            _html_table(closed_loop),
            "</section>",
        ]
    parts += ["<h2>Extended table</h2>", _html_table(extended)]
    parts.append("<h2>Figures</h2>")
    for name, path in figures.items():
        data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
        fid = _figure_id(name)
        parts.append(
            f'<figure id="{fid}"><img id="img-{fid[4:]}" class="report-figure" '
            f'alt="{esc(Path(name).stem)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{esc(Path(name).name)}</figcaption></figure>"
        )
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def html_dom_ids(
    paper: ReportTable,
    extended: ReportTable,
    figures: Iterable[str],
    closed_loop: ReportTable | None = None,
) -> dict:
    """The element ids ``html_report`` writes, for a (browser) test to look for::

    {"tables": ["paper-table", "extended-table"], "status": "report-status",
     "rows": {"paper-table": [...], "extended-table": [...]},  # <tr id=...>
     "figures": [...], "images": [...]}  # <figure id="fig-X">, <img id="img-X" src="data:...">

    With a closed-loop table, "tables" and "rows" also hold ``closed_loop-table`` (after
    ``paper-table``) and ``"sections": ["closed-loop"]`` names its ``<section>`` (else []).

    Rows carry ``class="run-row|baseline-row complete|incomplete"`` and ``data-row``; cells
    ``class="cell <status>"`` (``Cell.status``) with ``data-dataset`` and ``data-metric``;
    paper values ``class="paper-value"``; the problem list is ``<ul id="problems">`` with
    ``<li class="problem <kind>">``.
    """
    figs = [_figure_id(n) for n in figures]
    tables = [paper, extended] if closed_loop is None else [paper, closed_loop, extended]
    return {
        "tables": [f"{t.name}-table" for t in tables],
        "status": "report-status",
        "rows": {f"{t.name}-table": [r.id for r in t.rows] for t in tables},
        "sections": [] if closed_loop is None else [CLOSED_LOOP_SECTION],
        "figures": figs,
        "images": [f"img-{f[4:]}" for f in figs],
    }


def external_references(page: str) -> list[str]:
    """The ``src``/``href``/``url(...)`` targets in ``page`` that are not ``data:`` URIs or
    in-page anchors (an offline page has none)."""
    refs = re.findall(r"""(?:src|href)\s*=\s*["']?([^"'\s>]+)""", page, flags=re.I)
    refs += re.findall(r"""url\(\s*["']?([^"')]+)""", page, flags=re.I)
    refs += re.findall(r"@import\s+[\"']?([^\"';\s]+)", page, flags=re.I)
    return [r for r in refs if not r.startswith(("data:", "#"))]


# --------------------------------------------------------------------------- summary run
def log_summary_run(
    tracking_uri: str | None,
    mlflow_experiment: str,
    files: Iterable[str | Path],
    table: ReportTable,
    selection: str,
    tags: dict[str, str] | None = None,
    tables: Iterable[ReportTable] = (),
) -> str:
    """Log ``files`` and ``table`` (``paper_table.json``, an MLflow table) to a new run named
    ``report`` (tags ``steerlab.report=true``, ``steerlab.report.selection=<selection>``) in the
    MLflow experiment, after deleting the earlier summary runs of the same selection; each of
    ``tables`` (e.g. the closed-loop table) too, as ``<name>_table.json``.
    Returns the new run's id."""
    from mlflow.entities import Param

    client = _client(tracking_uri)
    exp_id = _experiment_id(client, mlflow_experiment)
    for old in _search_all(client, exp_id):
        t = old.data.tags
        if t.get(SUMMARY_TAG) == "true" and t.get(SELECTION_TAG) == selection:
            client.delete_run(old.info.run_id)
    run = client.create_run(
        exp_id,
        run_name=SUMMARY_RUN_NAME,
        tags={SUMMARY_TAG: "true", SELECTION_TAG: selection, **(tags or {})},
    )
    run_id = run.info.run_id
    try:
        client.log_batch(
            run_id,
            params=[
                Param("experiment", table.experiment),
                Param("complete", str(table.complete).lower()),
            ],
        )
        for path in files:
            client.log_artifact(run_id, str(path))
        client.log_table(run_id, data=table.frame(), artifact_file="paper_table.json")
        for extra in tables:
            client.log_table(run_id, data=extra.frame(), artifact_file=f"{extra.name}_table.json")
    except Exception:
        client.set_terminated(run_id, "FAILED")
        raise
    client.set_terminated(run_id, "FINISHED")
    return run_id


# --------------------------------------------------------------------------- the report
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

    @property
    def complete(self) -> bool:
        return self.selection.complete

    @property
    def problems(self) -> list[Problem]:
        return self.paper.problems

    def dom_ids(self) -> dict:
        """The element ids of ``report.html`` (see ``html_dom_ids``)."""
        return html_dom_ids(self.paper, self.extended, self.figures, self.closed_loop)


def make_report(
    experiment: str,
    tracking_uri: str | None,
    out: str | Path,
    *,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
    partial: bool = False,
    summary_run: bool = True,
) -> Report:
    """Read the experiment's runs, write the tables, figures and HTML page into ``out``, and
    (``summary_run``) log them to the MLflow summary run. Raises ``DataError`` when the store
    holds no training run of the experiment (after the ``budget``/``datasets`` selection)."""
    grid = expected_grid(experiment)
    uri = _store_uri(tracking_uri)
    runs = load_runs(uri, grid["mlflow_experiment"])
    if runs.empty:
        raise DataError(
            f"MLflow experiment {grid['mlflow_experiment']!r} in {uri} has no training runs; "
            f"run python -m steerlab.train -m experiment={experiment} first"
        )
    sel = select(grid, runs, budget, datasets)
    if sel.runs.empty:
        what = f"budget={sel.budget}" + (f", dataset={','.join(datasets)}" if datasets else "")
        outside = sum(p.kind == "outside-grid" for p in sel.problems)
        raise DataError(
            f"no runs of {experiment} ({what}) in {uri} fit its grid"
            + (f" ({outside} runs outside it, e.g. {sel.problems[-1]})" if outside else "")
        )
    paper, extended = _paper_table(sel, partial), _extended_table(sel, partial)
    closed_loop = _closed_loop_table(sel, partial)
    tables = [paper, extended] if closed_loop is None else [paper, extended, closed_loop]

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    for table in tables:
        for ext, text in (("md", to_markdown(table)), ("tex", to_latex(table))):
            path = out / f"{table.name}_table.{ext}"
            path.write_text(text)
            files.append(path)
        files.append(out / f"{table.name}_table.csv")
        to_csv(table, files[-1])
    sel.status.to_csv(out / "runs.csv", index=False)
    files.append(out / "runs.csv")

    figures: dict[str, Path] = {}
    for d in sel.datasets:
        path = trace_figure(uri, sel, d, out / f"trace_{d}.png", sel.problems)
        if path is not None:
            figures[path.name] = path
    path = distribution_figure(uri, sel, out / "steering_distribution.png")
    if path is not None:
        figures[path.name] = path
    files += list(figures.values())

    meta = {
        "MLflow store": uri,
        "MLflow experiment": grid["mlflow_experiment"],
        "budget": sel.budget or "-",
        "data sets": ", ".join(sel.datasets),
        "expected runs": f"{len(sel.status)} ({len(sel.grid['rows'])} rows x "
        f"{len(sel.grid['seeds'])} seeds x {len(sel.datasets)} data sets)",
        "finished": str(int((sel.status["status"] == "finished").sum())),
        "generated": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }
    page = out / "report.html"
    page.write_text(html_report(paper, extended, figures, meta, closed_loop), encoding="utf-8")
    files.append(page)
    report = Report(sel, paper, extended, figures, files, uri, out, closed_loop=closed_loop)
    if summary_run:
        selection = f"budget={sel.budget};datasets={','.join(datasets) if datasets else 'all'}"
        report.summary_run_id = log_summary_run(
            uri,
            grid["mlflow_experiment"],
            files,
            paper,
            selection,
            tags={"experiment": experiment, "budget": sel.budget or "-"},
            tables=[] if closed_loop is None else [closed_loop],
        )
    return report


def summary_text(report: Report) -> str:
    """What the command prints: the paper table (and the closed-loop table, when there is
    one), what is incomplete, where the files went."""
    sel = report.selection
    n_done = int((sel.status["status"] == "finished").sum())
    lines = [
        f"{sel.grid['experiment']}: {sel.grid['title']}",
        f"budget {sel.budget or '-'}; {n_done} of {len(sel.status)} expected runs finished "
        f"({report.tracking_uri})",
        "",
        to_markdown(report.paper, problems=False).rstrip(),
    ]
    if report.closed_loop is not None:
        closed = to_markdown(report.closed_loop, problems=False).rstrip()
        lines += ["", "Closed-loop table:", "", closed]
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
            f"{sel.grid['mlflow_experiment']}"
        )
    return "\n".join(lines)


# --------------------------------------------------------------------------- command line
#: options that are also config groups of the training command: stored under ``report.``
GROUP_OPTIONS = ("experiment", "budget", "dataset")
OPTIONS = (*GROUP_OPTIONS, "tracking_uri", "out", "partial", "summary_run")
USAGE = "python -m steerlab.report experiment=NAME [budget=NAME] [dataset=NAME] [out=DIR] ..."


def command_line(argv: Sequence[str]) -> list[str]:
    """Hydra overrides for ``argv``: ``experiment=``, ``budget=``, ``dataset=`` become
    ``report.<key>=`` (Hydra would read them as config groups); an unknown option or a missing
    or unknown experiment raises ``ConfigError``."""
    out, experiment = [], None
    for arg in argv:
        m = re.fullmatch(r"([A-Za-z_][\w.]*)=(.*)", arg, flags=re.S)
        if m is None:  # a Hydra flag (--cfg job, --help), or +key= / ~key
            out.append(arg)
            continue
        key, value = m.groups()
        if key in GROUP_OPTIONS or key.startswith("report."):
            key = key.removeprefix("report.")
            if key not in GROUP_OPTIONS:
                check_choice("option", key, OPTIONS)
            if key == "experiment":
                experiment = value
            if key == "dataset" and "," in value and not value.startswith("["):
                value = f"[{value}]"  # dataset=livi,pandora: a list, not a Hydra sweep
            out.append(f"report.{key}={value}")
        elif key in OPTIONS or key.startswith(("paths.", "hydra.")):
            out.append(arg)
        else:
            raise ConfigError(f"unknown option {key!r}; valid: {', '.join(OPTIONS)}")
    if experiment is None and not any(a.startswith("-") for a in argv):
        raise ConfigError(f"experiment is required: {USAGE}")
    if experiment is not None:
        check_choice("experiment", experiment, list_experiments())
    return out


def _names(value: Any) -> list[str] | None:
    if value is None:
        return None
    if isinstance(value, ListConfig | list | tuple):
        names = [str(v) for v in value]
    else:
        names = [v.strip() for v in str(value).split(",") if v.strip()]
    options = sorted(p.stem for p in (CONF_DIR / "dataset").glob("*.yaml"))
    for name in names:
        check_choice("dataset", name, options)
    return names or None


def run(cfg: DictConfig) -> Report:
    """The command: check the options, make the report, print the paper table."""
    if OmegaConf.is_missing(cfg.report, "experiment"):
        raise ConfigError(f"experiment is required: {USAGE}")
    for key in ("partial", "summary_run"):
        if not isinstance(cfg[key], bool):
            raise ConfigError(f"{key}={cfg[key]!r} is not valid; choose one of: true, false")
    budget = cfg.report.budget
    report = make_report(
        str(cfg.report.experiment),
        str(cfg.tracking_uri),
        Path(hydra.utils.to_absolute_path(str(cfg.out))),
        budget=None if budget is None else str(budget),
        datasets=_names(cfg.report.dataset),
        partial=cfg.partial,
        summary_run=cfg.summary_run,
    )
    print(summary_text(report))
    if not report.complete:
        bad = sum(p.kind in Problem.INCOMPLETE for p in report.problems)
        print(
            f"steerlab: warning: {report.paper.experiment} is incomplete: {bad} expected runs "
            "missing, failed or unfinished (listed above)",
            file=sys.stderr,
        )
    return report


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="report")
def hydra_main(cfg: DictConfig) -> None:
    with exit_on_user_error():
        run(cfg)


def main() -> None:
    """``python -m steerlab.report``: the options checked, then the Hydra command."""
    with exit_on_user_error():
        sys.argv = [sys.argv[0], *command_line(sys.argv[1:])]
    hydra_main()


if __name__ == "__main__":
    main()
