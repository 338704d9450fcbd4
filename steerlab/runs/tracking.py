"""MLflow tracking: the default SQLite store, metric names MLflow accepts, artifact helpers.

MLflow metric names may not contain '@', so ``val/acc@5`` is stored as ``val/acc_at_5``
(``mlflow_metric_name``); everywhere else (console, checkpoints, Lightning) the name keeps '@'.

Parallel sweeps (``-m hydra/launcher=joblib``, SLURM) share one SQLite store. MLflow creates
the store's tables, and Lightning the experiment, on first use without any lock between
processes, so two jobs starting together can race. ``prepare_store`` does both once, under a
file lock beside the database; the Hydra callback ``PrepareMLflowStore`` calls it before a
multirun's jobs start, and every ``SteerlabMLFlowLogger`` calls it again (a no-op once done).
Writes after that are serialised by SQLite itself: MLflow sets ``PRAGMA busy_timeout = 20000``
(20 s) on every session it opens.
"""

from __future__ import annotations

import logging
import os
import sqlite3
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from filelock import FileLock
from lightning.pytorch.loggers import MLFlowLogger

from steerlab.errors import ConfigError
from steerlab.runs.contract import EXPERIMENT_KIND, TAG_EXPERIMENT_KIND, mlflow_metric_name

log = logging.getLogger(__name__)

DEFAULT_STORE = "outputs/mlflow.db"
#: the longest param value MLflow stores (longer values are cut)
MAX_PARAM_LENGTH = 6000

# ``mlflow`` itself is imported inside the functions that talk to a store: it takes about a
# second to import, and every command loads this module (its Hydra callbacks) with or without
# an MLflow run.


def resolve_tracking_uri(uri: str | None = None) -> str:
    """``uri``, else ``$MLFLOW_TRACKING_URI``, else the SQLite store under ``outputs/``.

    A relative SQLite path is made absolute, so the store does not depend on the working folder.
    """
    uri = uri or os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{DEFAULT_STORE}"
    prefix = "sqlite:///"
    if uri.startswith(prefix):
        path = uri[len(prefix) :]
        if not path.startswith("/"):
            path = str(Path(path).resolve())
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        uri = prefix + path
    return uri


#: the MLflow UI's view of model training. MLflow 3.18's UI shows an experiment by the
#: browser's *workflow type* (the sidebar's GenAI / model training switch, kept in the
#: browser; a fresh browser starts on GenAI, whose experiment page is the tracing onboarding)
#: unless the address says ``workflowType=machine_learning``; older 3.x UIs go by the
#: experiment's ``mlflow.experimentKind`` tag, which ``prepare_store`` sets. Measured with
#: headless Chromium: tests/test_mlflow_ui_browser.py.
UI_WORKFLOW = "workflowType=machine_learning"


def ui_address(
    experiment_id: str, run_id: str | None = None, base: str = "", tab: str | None = None
) -> str:
    """The MLflow UI address of an experiment's runs table (or of one run, or of one of the
    run's tabs, e.g. ``model-metrics``) in the model training view:
    ``<base>/#/experiments/<id>/runs[/<run id>[/<tab>]]?workflowType=machine_learning``."""
    page = "/".join(p for p in ("runs", run_id, tab if run_id else None) if p)
    return f"{base.rstrip('/')}/#/experiments/{experiment_id}/{page}?{UI_WORKFLOW}"


def sqlite_path(uri: str) -> Path | None:
    """The database file of a ``sqlite:///`` URI (None for any other store)."""
    prefix = "sqlite:///"
    return Path(uri[len(prefix) :].split("?", 1)[0]) if uri.startswith(prefix) else None


#: seconds a store check waits for another process's write lock
STORE_LOCK_TIMEOUT_S = 30.0


def check_sqlite_store(uri: str, option: str = "tracking_uri") -> None:
    """An SQLite MLflow store that exists must be an SQLite database this process can read and
    write: a damaged file, another kind of file, or a store another process holds locked for
    longer than ``STORE_LOCK_TIMEOUT_S`` is a one-line ``ConfigError`` naming the file and what
    to do (MLflow's own error is a chain of SQLAlchemy tracebacks). A missing file is fine:
    MLflow creates the store."""
    db = sqlite_path(uri)
    if db is None or not db.is_file():
        return
    try:
        con = sqlite3.connect(str(db), timeout=STORE_LOCK_TIMEOUT_S)
        try:
            con.execute("SELECT count(*) FROM sqlite_master").fetchone()
            con.execute("BEGIN IMMEDIATE")  # the write lock MLflow will need
            con.rollback()
        finally:
            con.close()
    except sqlite3.OperationalError as exc:
        if "locked" in str(exc) or "busy" in str(exc):
            raise ConfigError(
                f"{option}={uri}: the MLflow store is locked by another process (waited "
                f"{STORE_LOCK_TIMEOUT_S:g} s); wait for it to finish, or log elsewhere with "
                "MLFLOW_TRACKING_URI=sqlite:////other/mlflow.db"
            ) from None
        raise ConfigError(f"{option}={uri}: cannot open the MLflow store ({exc})") from None
    except sqlite3.DatabaseError as exc:
        raise ConfigError(
            f"{option}={uri}: not an SQLite database ({exc}): the MLflow store is damaged or "
            f"another file; move {db} aside (MLflow then starts a new store there) or log "
            "elsewhere with MLFLOW_TRACKING_URI"
        ) from None


def artifact_uri(location: str | Path | None) -> str | None:
    """An artifact location as MLflow stores it: a local path becomes an absolute file URI."""
    if location and "://" not in str(location):
        return Path(location).resolve().as_uri()
    return str(location) if location else None


def is_server_uri(uri: str) -> bool:
    """A tracking URI served by ``mlflow server`` (http/https), not a store opened in-process."""
    return uri.startswith(("http://", "https://"))


def artifact_location_for(tracking_uri: str, location: str | Path | None) -> str | None:
    """The artifact location new experiments get in this store.

    With an MLflow server, a plain local path (the default ``outputs/mlartifacts``) would put
    each machine's artifacts on its own disk, out of the server's sight: the server's own
    artifact store is used instead (``mlflow server --artifacts-destination``). A location with
    a scheme (``s3://...``, ``file:///shared/...``) is always kept."""
    if location and is_server_uri(tracking_uri) and "://" not in str(location):
        return None
    return artifact_uri(location)


def prepare_store(
    tracking_uri: str | None = None,
    experiment_name: str = "Default",
    artifact_location: str | Path | None = None,
    lock_timeout_s: float = 120.0,
) -> str:
    """Create the store's schema and the experiment if absent; return the experiment's id.
    The experiment is tagged ``mlflow.experimentKind=custom_model_development`` (model
    training: MLflow 3's UI opens it on its runs), also when it exists without that tag.

    Idempotent, and safe to call from several threads or processes at once: for a SQLite store
    the work is done under a file lock (``<database>.lock``). An experiment that exists keeps
    its artifact location; a deleted one is left as it is (MLflow refuses to reuse its name). A new
    one gets ``artifact_location_for(uri, artifact_location)``.
    """
    uri = resolve_tracking_uri(tracking_uri)
    artifact_location = artifact_location_for(uri, artifact_location)
    db = sqlite_path(uri)
    if db is None:
        return _get_or_create_experiment(uri, experiment_name, artifact_location)
    with FileLock(f"{db}.lock", timeout=lock_timeout_s):
        return _get_or_create_experiment(uri, experiment_name, artifact_location)


def _get_or_create_experiment(uri: str, name: str, artifact_location: str | None) -> str:
    from mlflow import MlflowClient
    from mlflow.exceptions import MlflowException

    client = MlflowClient(uri)  # a SQLite store's tables are created here, when absent
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        if exp.lifecycle_stage == "active" and TAG_EXPERIMENT_KIND not in exp.tags:
            # made by an older steerlab (or by hand): the UI would open on GenAI onboarding
            client.set_experiment_tag(exp.experiment_id, TAG_EXPERIMENT_KIND, EXPERIMENT_KIND)
        return exp.experiment_id
    try:
        return client.create_experiment(
            name,
            artifact_location=artifact_location,
            tags={TAG_EXPERIMENT_KIND: EXPERIMENT_KIND},
        )
    except MlflowException as exc:  # created meanwhile by another client (a server store)
        if exc.error_code != "RESOURCE_ALREADY_EXISTS":
            raise
        return client.get_experiment_by_name(name).experiment_id


def mlflow_logger_configs(loggers: Mapping[str, Any] | None) -> list[Mapping[str, Any]]:
    """The MLflow loggers among a config's ``logger`` node (none with ``logger=none`` or
    ``csv``)."""
    return [
        lg
        for lg in (loggers or {}).values()
        if lg is not None and "MLFlowLogger" in str(lg.get("_target_", ""))
    ]


class SteerlabMLFlowLogger(MLFlowLogger):
    """``MLFlowLogger`` with steerlab's metric-name mapping and a resolved SQLite store.

    The store and the experiment are prepared (``prepare_store``) when the logger is made, so
    parallel jobs never race to create them.
    """

    def __init__(self, tracking_uri: str | None = None, **kwargs: Any) -> None:
        tracking_uri = resolve_tracking_uri(tracking_uri)
        kwargs["artifact_location"] = artifact_location_for(
            tracking_uri, kwargs.get("artifact_location")
        )
        if kwargs.get("run_id") is None:
            prepare_store(
                tracking_uri,
                kwargs.get("experiment_name", "lightning_logs"),
                kwargs["artifact_location"],
            )
        super().__init__(tracking_uri=tracking_uri, **kwargs)

    def log_metrics(self, metrics: dict[str, float], step: int | None = None) -> None:
        super().log_metrics({mlflow_metric_name(k): v for k, v in metrics.items()}, step)

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        self.experiment.log_artifact(self.run_id, str(path), artifact_path)

    def set_tags(self, tags: dict[str, Any]) -> None:
        for k, v in tags.items():
            self.experiment.set_tag(self.run_id, k, str(v))


# ------------------------------------------------------------------ runs outside Lightning
class TrackedRun:
    """An MLflow run that a command opens itself (drive, report's summary, a failed sweep job):
    the one way steerlab creates, fills and marks a run outside the Lightning logger. Metric
    names get the MLflow form (``mlflow_metric_name``); param values are cut to
    ``MAX_PARAM_LENGTH``."""

    def __init__(self, client: Any, run_id: str, tracking_uri: str) -> None:
        self.client, self.run_id, self.tracking_uri = client, run_id, tracking_uri

    @classmethod
    def existing(cls, tracking_uri: str | None, run_id: str) -> TrackedRun:
        """A run that exists already (e.g. the Lightning run of a job that failed later)."""
        from mlflow import MlflowClient  # see the module's note on importing mlflow

        uri = resolve_tracking_uri(tracking_uri)
        return cls(MlflowClient(uri), run_id, uri)

    @property
    def status(self) -> str:
        """``RUNNING``, ``FINISHED``, ``FAILED`` or ``KILLED``."""
        return self.client.get_run(self.run_id).info.status

    def log_metrics(self, metrics: dict[str, float], step: int = 0) -> None:
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        batch = [Metric(mlflow_metric_name(k), float(v), now, step) for k, v in metrics.items()]
        for i in range(0, len(batch), 500):  # MLflow's largest batch
            self.client.log_batch(self.run_id, metrics=batch[i : i + 500])

    def log_params(self, params: dict[str, Any]) -> None:
        from mlflow.entities import Param

        batch = [Param(k, str(v)[:MAX_PARAM_LENGTH]) for k, v in params.items()]
        for i in range(0, len(batch), 100):  # MLflow's largest param batch
            self.client.log_batch(self.run_id, params=batch[i : i + 100])

    def set_tags(self, tags: dict[str, Any]) -> None:
        for k, v in tags.items():
            self.client.set_tag(self.run_id, k, str(v))

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        self.client.log_artifact(self.run_id, str(path), artifact_path)

    def end(self, status: str = "FINISHED") -> None:
        self.client.set_terminated(self.run_id, status)


def start_run(
    tracking_uri: str | None,
    experiment_name: str,
    run_name: str,
    tags: dict[str, Any] | None = None,
    artifact_location: str | Path | None = None,
) -> TrackedRun:
    """Create a RUNNING run in ``experiment_name`` (store and experiment prepared if absent)."""
    from mlflow import MlflowClient

    uri = resolve_tracking_uri(tracking_uri)
    exp_id = prepare_store(uri, experiment_name, artifact_location)
    client = MlflowClient(uri)
    tags = {k: str(v) for k, v in (tags or {}).items()}
    run = client.create_run(exp_id, run_name=run_name, tags=tags)
    return TrackedRun(client, run.info.run_id, uri)


@contextmanager
def tracked_run(
    tracking_uri: str | None,
    experiment_name: str,
    run_name: str,
    tags: dict[str, Any] | None = None,
    artifact_location: str | Path | None = None,
) -> Iterator[TrackedRun]:
    """``start_run`` as a block: the run is FINISHED when the block ends, FAILED if it raises."""
    run = start_run(tracking_uri, experiment_name, run_name, tags, artifact_location)
    try:
        yield run
    except BaseException:
        run.end("FAILED")
        raise
    run.end("FINISHED")


def find_run(tracking_uri: str | None, tag: str, value: str) -> Any | None:
    """The newest run (an ``mlflow.entities.Run``) of any experiment in the store whose tag
    ``tag`` is ``value``, or None (also for a store that cannot be searched)."""
    from mlflow import MlflowClient

    client = MlflowClient(resolve_tracking_uri(tracking_uri))
    try:
        for exp in client.search_experiments():
            runs = client.search_runs(
                [exp.experiment_id],
                f"tags.{tag} = '{value}'",
                max_results=1,
                order_by=["attributes.start_time DESC"],
            )
            if runs:
                return runs[0]
    except Exception:  # a store without such runs (or none at all): nothing to find
        return None
    return None


def run_exists(tracking_uri: str | None, run_id: str) -> bool:
    """Whether the store holds the run ``run_id``."""
    from mlflow import MlflowClient
    from mlflow.exceptions import MlflowException

    try:
        MlflowClient(resolve_tracking_uri(tracking_uri)).get_run(run_id)
    except MlflowException:
        return False
    return True
