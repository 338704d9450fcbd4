"""Reading an experiment's runs from MLflow (``mlflow.search_runs``, as a pandas DataFrame) and a
run's prediction CSVs. The store is the one ``steerlab.runs.tracking.resolve_tracking_uri``
names; a SQLite store that does not exist is refused rather than created empty."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import mlflow
import pandas as pd
from mlflow import MlflowClient
from mlflow.exceptions import MlflowException

from steerlab.errors import DataError
from steerlab.runs.contract import (
    DAGGER_PREFIX,
    DAGGER_WALL_TIME_METRIC,
    GRID_TAGS,
    NO_VALUE,
    TAG_BEST_CHECKPOINT,
    TAG_COMMAND,
    TAG_DAGGER_ITERATION,
    TAG_DATASET_ROOT,
    TAG_ERROR,
    TAG_OUTPUT_DIR,
    TAG_PARENT_RUN_ID,
    WALL_TIME_METRIC,
)
from steerlab.runs.tracking import check_sqlite_store, resolve_tracking_uri, sqlite_path

#: tag that marks a summary run (``load_runs`` skips these runs)
SUMMARY_TAG = "steerlab.report"
#: the tags ``steerlab.train`` sets on a run (the run contract's), as columns of ``load_runs``
TAG_COLUMNS = (
    *GRID_TAGS,
    TAG_DATASET_ROOT,
    TAG_OUTPUT_DIR,
    TAG_BEST_CHECKPOINT,
    TAG_ERROR,
    TAG_DAGGER_ITERATION,
)
#: the column of ``load_runs`` holding a run's MLflow parent run (tag ``mlflow.parentRunId``)
PARENT_COLUMN = "parent_run_id"
#: the column of ``load_runs`` with each run's wall time in minutes: the run's logged
#: ``time/wall_s`` (data, fit, test and drive), a DAgger iteration's ``time/dagger_wall_s``
#: (since its DAgger run began: the earlier iterations and the driving included); for a run
#: without them (older runs), from MLflow's run info
WALL_TIME = "wall_time_min"


def store_uri(tracking_uri: str | None) -> str:
    """The store ``resolve_tracking_uri`` names (``tracking_uri``, else
    ``$MLFLOW_TRACKING_URI``, else ``outputs/mlflow.db``; a bare ``*.db`` path is a SQLite
    file); ``DataError`` when that SQLite file does not exist (MLflow would create an empty one)."""
    if tracking_uri and "://" not in tracking_uri and tracking_uri.endswith(".db"):
        tracking_uri = f"sqlite:///{tracking_uri}"
    _check_store(sqlite_path(tracking_uri or ""))  # before resolving: that makes the folder
    uri = resolve_tracking_uri(tracking_uri)
    _check_store(sqlite_path(uri))
    check_sqlite_store(uri)  # a damaged or locked store: one line
    return uri


def _check_store(db: Path | None) -> None:
    if db is not None and not db.is_file():
        where = f"sqlite:///{db.resolve()}"
        raise DataError(f"tracking_uri={where}: no MLflow store there (file not found)")


def experiment_id(client: MlflowClient, name: str) -> str:
    """The id of MLflow experiment ``name``; ``DataError`` when it or the store is unreadable."""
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


@contextmanager
def _global_tracking_uri(uri: str) -> Iterator[None]:
    """``mlflow.search_runs`` reads MLflow's global tracking URI: ``uri`` for the block, then
    as it was (a notebook's own ``mlflow.set_tracking_uri`` or ``$MLFLOW_TRACKING_URI`` stays)."""
    env = os.environ.get("MLFLOW_TRACKING_URI")
    explicit = mlflow.is_tracking_uri_set() and mlflow.get_tracking_uri() != env
    previous = mlflow.get_tracking_uri() if explicit else None
    mlflow.set_tracking_uri(uri)
    try:
        yield
    finally:
        mlflow.set_tracking_uri(previous)  # None: back to $MLFLOW_TRACKING_URI or the default
        if env is None:
            os.environ.pop("MLFLOW_TRACKING_URI", None)
        else:
            os.environ["MLFLOW_TRACKING_URI"] = env


def search_runs(tracking_uri: str | None, experiment: str) -> pd.DataFrame:
    """Every active (not deleted) run of MLflow experiment ``experiment``, summary runs
    included, as ``mlflow.search_runs`` gives them (``metrics.<name>``, ``tags.<name>``, ...)."""
    uri = store_uri(tracking_uri)
    exp_id = experiment_id(MlflowClient(uri), experiment)
    with _global_tracking_uri(uri):
        return mlflow.search_runs(experiment_ids=[exp_id], output_format="pandas")


def load_runs(tracking_uri: str | None, experiment: str, budget: str | None = None) -> pd.DataFrame:
    """The training runs of the MLflow experiment ``experiment`` (the experiment config's
    ``task_name``: ``table1`` for ``experiment=table1``), oldest first.

    One row per run: ``run_id, run_name, status, start_time, end_time, artifact_uri``, the tags
    ``dataset, loss, fusion, seed`` (int, or <NA>), ``variant`` and ``budget`` (``-`` for
    none), ``experiment, dataset_root, output_dir, best_checkpoint, error, dagger_iteration``
    (None where a run lacks one; the run contract's ``GRID_TAGS`` and ``TAG_*``),
    ``parent_run_id`` (``mlflow.parentRunId``), ``wall_time_min`` (``WALL_TIME``; NaN for a run
    not ended, or a DAgger iteration whose parent run is not in the experiment), and one column
    per metric under its MLflow name (``test/acc_at_5``; NaN where a run has none). Summary runs
    (tag ``steerlab.report=true``), DAgger parent runs (tag ``command=dagger``: they train
    nothing themselves) and deleted runs are left out; ``budget`` keeps that budget's runs.
    Raises ``DataError`` when the store or the experiment does not exist.
    """
    found = search_runs(tracking_uri, experiment)
    if f"tags.{SUMMARY_TAG}" in found:
        found = found[found[f"tags.{SUMMARY_TAG}"] != "true"]
    runs = found[["run_id", "status", "start_time", "end_time", "artifact_uri"]].copy()
    runs.insert(1, "run_name", found.get("tags.mlflow.runName"))
    for tag in TAG_COLUMNS:
        runs[tag] = found.get(f"tags.{tag}")
    runs[PARENT_COLUMN] = found.get(f"tags.{TAG_PARENT_RUN_ID}")
    metrics = sorted(c for c in found.columns if c.startswith("metrics."))
    runs = pd.concat([runs, found[metrics].rename(columns=lambda c: c[len("metrics.") :])], axis=1)
    runs[WALL_TIME] = wall_minutes(runs)
    parents = found.get(f"tags.{TAG_COMMAND}", pd.Series(None, index=found.index)) == DAGGER_PREFIX
    runs = runs[~parents.to_numpy()].copy()
    runs["seed"] = pd.to_numeric(runs["seed"], errors="coerce").astype("Int64")
    runs["budget"] = runs["budget"].fillna(NO_VALUE)  # as steerlab.train tags a run without one
    runs["variant"] = runs["variant"].fillna(NO_VALUE)  # a run from before variants
    runs["camera"] = runs["camera"].fillna(NO_VALUE)  # a run from before camera=
    if budget is not None:
        runs = runs[runs["budget"] == str(budget)]
    return runs.sort_values(["start_time", "run_id"], kind="stable").reset_index(drop=True)


def wall_minutes(runs: pd.DataFrame) -> pd.Series:
    """Each run's wall time in minutes (``WALL_TIME``): its logged ``time/wall_s`` (a DAgger
    iteration's run, tag ``dagger_iteration``: ``time/dagger_wall_s``); where that metric is
    missing, ``end_time - start_time`` from MLflow (for a DAgger iteration: minus the
    ``start_time`` of its parent run, ``parent_run_id``, looked up in ``runs``; NaN when it is
    not there). NaN for a run that has not ended."""
    start = pd.to_datetime(runs["start_time"], utc=True)
    end = pd.to_datetime(runs["end_time"], utc=True)
    by_id = pd.Series(start.to_numpy(), index=runs["run_id"].to_numpy())
    dagger = runs[TAG_DAGGER_ITERATION].notna().to_numpy()
    parent_start = pd.to_datetime(runs[PARENT_COLUMN].map(by_id), utc=True)
    start = start.where(~dagger, parent_start)
    from_info = (end - start) / pd.Timedelta(minutes=1)
    nan = pd.Series(float("nan"), index=runs.index)
    logged = runs.get(WALL_TIME_METRIC, nan).where(~dagger, runs.get(DAGGER_WALL_TIME_METRIC, nan))
    return (logged / 60.0).fillna(from_info)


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
    client = MlflowClient(store_uri(tracking_uri))
    with tempfile.TemporaryDirectory() as tmp, _quiet_downloads():
        try:
            path = client.download_artifacts(run_id, f"predictions/predictions_{split}.csv", tmp)
            frame = pd.read_csv(path)
        except (MlflowException, OSError, pd.errors.ParserError):
            return None
    need = {"sequence", "frame", "target_deg", "prediction_deg"}
    return frame if need <= set(frame.columns) else None
