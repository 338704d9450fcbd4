"""A sweep (``python -m steerlab.train -m ...``) in which some jobs fail.

A job that fails with an error the user can act on (bad data, a NaN loss, a bad value) must
not stop the sweep, and its failure must be visible where the results are read:

* ``record_failed_job`` (called by ``steerlab.train`` in a multirun) prints the job's one-line
  error, writes it to ``error.txt`` in the job's folder, and marks the job's MLflow run FAILED
  with the message in the tag ``error``. A job that failed before its MLflow run existed (bad
  data is found before training starts) gets a FAILED run with the job's tags (``dataset``,
  ``loss``, ``fusion``, ``seed``, ``budget``, ``experiment``, and the config's ``tags``) and
  params, so ``steerlab.report`` lists it as failed in its cell instead of missing.
* ``SweepSummary`` (a Hydra callback, ``conf/hydra/default.yaml``) prints, after the last job,
  which jobs failed and why, and exits with code 2; the other jobs' runs are complete.

Errors that are bugs (any other exception) are recorded the same way and then re-raised, so
Hydra shows their traceback.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from steerlab.compat.internals import flat_params
from steerlab.runs.contract import NO_VALUE, TAG_ERROR, TAG_RUN_NAME
from steerlab.runs.resume import read_run_state, write_run_state
from steerlab.runs.tracking import TrackedRun, mlflow_logger_configs, start_run

log = logging.getLogger(__name__)

ERROR_FILE = "error.txt"


@dataclass(frozen=True)
class HydraJob:
    """Where a job runs, as values (``steerlab.cli.hydra_runtime.hydra_job`` reads them from
    Hydra's runtime): the option chosen for each config group, whether it is a job of a
    multirun, and its command-line overrides. ``HydraJob()``: outside Hydra (a notebook)."""

    choices: Mapping[str, str] = field(default_factory=dict)
    multirun: bool = False
    overrides: tuple[str, ...] = ()

    def choice(self, group: str) -> str:
        """The option chosen for ``group`` (``-`` outside Hydra or if none)."""
        return str(self.choices.get(group) or NO_VALUE)


def record_failed_job(
    out_dir: Path,
    exc: BaseException,
    tags: dict[str, Any],
    params: Mapping[str, Any],
    loggers: Mapping[str, Any] | None,
    job: HydraJob,
) -> str:
    """Report and record a failed sweep job (see the module docstring): its run folder, its
    MLflow params (``contract.logged_params``), its ``logger`` node (resolved) and
    its ``job``; returns the message."""
    message = str(exc).strip() or type(exc).__name__
    print(f"steerlab: error: {message}", file=sys.stderr)
    out_dir = Path(out_dir)
    overrides = " ".join(job.overrides)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / ERROR_FILE).write_text(f"{overrides}\n{message}\n")
    except OSError as err:  # an unwritable folder may be the very error
        log.warning("could not write %s: %s", out_dir / ERROR_FILE, err)
    try:
        _mark_failed_in_mlflow(loggers, params, out_dir, message, tags)
    except Exception as err:  # recording must never hide the job's own error
        log.warning("could not record the failed job in MLflow: %s", err)
    return message


def mark_run_failed(
    folder: Path, exc: BaseException, tracking_uri: str | None, run_id: str | None
) -> None:
    """A run that stops on an error: ``run_state.json`` says ``failed`` with the reason
    (``error``), and its MLflow run (if any) is FAILED with the reason in the tag ``error``.
    Each record is tried on its own and a failure to record is a warning: the run's own error
    is what the user must see."""
    message = (str(exc).strip() or type(exc).__name__).splitlines()[0][:4900]
    if isinstance(exc, KeyboardInterrupt):
        message = "interrupted"
    try:
        write_run_state(folder, status="failed", error=message)
    except Exception as err:
        log.warning("could not mark %s failed: %s", Path(folder) / "run_state.json", _line(err))
    if run_id:
        try:
            _end_failed(tracking_uri, run_id, message)
        except Exception as err:
            log.warning("could not mark the MLflow run %s failed: %s", run_id, _line(err))


def _line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0][:300]


def _end_failed(uri: str | None, run_id: str, error: str) -> None:
    run = TrackedRun.existing(uri, run_id)
    run.set_tags({TAG_ERROR: error})
    if run.status == "RUNNING":
        run.end("FAILED")


def _mark_failed_in_mlflow(
    loggers: Mapping[str, Any] | None, params: Mapping, out_dir: Path, message: str, tags: dict
) -> None:
    configs = mlflow_logger_configs(loggers)
    if not configs:
        return
    lcfg = configs[0]
    uri = lcfg.get("tracking_uri")
    run_id = (read_run_state(out_dir) or {}).get("mlflow_run_id")
    error = message[:4900]
    if run_id:  # the run exists: Lightning marks it FAILED when the error came from fit/test
        _end_failed(uri, run_id, error)
        return
    run = start_run(
        uri,
        lcfg.get("experiment_name") or "lightning_logs",
        str(tags.get(TAG_RUN_NAME, "failed")),
        {**dict(lcfg.get("tags") or {}), **tags, TAG_ERROR: error},
        lcfg.get("artifact_location"),
    )
    # the params a training run logs, flattened as Lightning's logger flattens them
    run.log_params(flat_params(dict(params)))
    run.end("FAILED")
