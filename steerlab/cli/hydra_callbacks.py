"""The Hydra callbacks of ``conf/hydra/default.yaml`` (command-line glue: each reads Hydra's
config and calls ``steerlab.runs`` with values):

- ``CheckRunFolder`` makes the run (or sweep) folder before Hydra does (``runs.folders``): one
  line and exit 2 where it cannot be written; a single run claims a folder of its own;
- ``PrepareMLflowStore`` prepares the MLflow store once before a multirun's jobs start
  (``runs.tracking.prepare_store``);
- ``StandardStartMethod`` gives a job in a joblib (loky) worker the standard process start
  method;
- ``SweepSummary`` names the jobs of a multirun that failed and exits 2 if any did.

(``sweep_check.CheckSweep``, which checks a multirun before it starts, is the first of them.)
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from steerlab.runs.folders import check_run_folder, claim_run_folder, run_folder_message
from steerlab.runs.sweeps import ERROR_FILE
from steerlab.runs.tracking import mlflow_logger_configs, prepare_store, resolve_tracking_uri

log = logging.getLogger(__name__)


class CheckRunFolder(Callback):
    """Hydra callback: make the run (or sweep) folder before Hydra does; exit 2 with one message
    if it cannot be written."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        overrides = OmegaConf.select(config, "hydra.overrides.hydra", default=[]) or []
        explicit = any(str(o).startswith("hydra.run.dir=") for o in overrides)
        if explicit or "LOCAL_RANK" in os.environ:  # a DDP process: its parent's folder
            self._check(config, "hydra.run.dir")
        else:
            self._claim(config, "hydra.run.dir")

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._check(config, "hydra.sweep.dir")

    @staticmethod
    def _claim(config: DictConfig, key: str) -> None:
        """Make this run's folder new (``claim_run_folder``); the config then names it."""
        base = _folder(config, key)
        if base is None:
            return
        try:
            folder = claim_run_folder(base)
        except OSError as exc:
            _exit(run_folder_message(base, key, _outputs(config), exc))
        if folder != base:
            with read_write(config.hydra), open_dict(config.hydra):
                OmegaConf.update(config, key, str(folder))

    @staticmethod
    def _check(config: DictConfig, key: str) -> None:
        folder = _folder(config, key)
        message = None if folder is None else check_run_folder(folder, key, _outputs(config))
        if message:
            _exit(message)


def _folder(config: DictConfig, key: str) -> Path | None:
    folder = OmegaConf.select(config, key)
    return None if folder is None or str(folder) in ("", ".") else Path(str(folder))


def _outputs(config: DictConfig) -> str | None:
    return OmegaConf.select(config, "paths.outputs_dir", default=None)


def _exit(message: str) -> None:
    print(f"steerlab: error: {message}", file=sys.stderr)
    sys.exit(2)


class PrepareMLflowStore(Callback):
    """Hydra callback: prepare the MLflow store once before a multirun's jobs start.

    Registered in ``conf/hydra/default.yaml``. Reads the store, experiment and artifact
    location from the composed logger config (``paths.mlflow_uri``, which
    ``MLFLOW_TRACKING_URI`` overrides, and ``task_name`` by default), exactly as the jobs will
    resolve them. With ``logger=none`` or ``csv`` it does nothing. Options that the sweep
    itself varies (e.g. ``experiment=table1,table2``) are prepared by each job's logger.
    """

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        for lcfg in mlflow_logger_configs(config.get("logger")):
            uri = OmegaConf.select(lcfg, "tracking_uri")
            name = OmegaConf.select(lcfg, "experiment_name") or "lightning_logs"
            exp_id = prepare_store(uri, name, OmegaConf.select(lcfg, "artifact_location"))
            log.info(
                "MLflow store %s: experiment %s (id %s)", resolve_tracking_uri(uri), name, exp_id
            )


class StandardStartMethod(Callback):
    """Hydra callback: give a job in a joblib (loky) worker the standard process start method.

    A loky worker process reports ``multiprocessing.get_start_method() == "loky"``, and the
    children that any stdlib pool in the job starts (the simulator's forkserver pool, DataLoader
    workers) inherit that name but cannot resolve it: they die and the pool restarts them
    forever. Reset to the platform default before the job runs; elsewhere a no-op.
    """

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        method = multiprocessing.get_start_method(allow_none=True)
        if method is not None and method not in multiprocessing.get_all_start_methods():
            multiprocessing.set_start_method(None, force=True)


class SweepSummary(Callback):
    """Hydra callback: after a multirun, name the jobs that failed (their ``error.txt``) and exit
    with code 2 if any did."""

    def __init__(self) -> None:
        self.sweep_dir: Path | None = None

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self.sweep_dir = Path(str(config.hydra.sweep.dir))

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if self.sweep_dir is None or not self.sweep_dir.is_dir():
            return
        failed = sorted(self.sweep_dir.glob(f"**/{ERROR_FILE}"), key=_job_number)
        if not failed:
            return
        jobs = len([p for p in self.sweep_dir.iterdir() if (p / ".hydra").is_dir()])
        lines = [
            f"steerlab: error: {len(failed)} of {jobs} sweep jobs failed (FAILED runs in MLflow; "
            f"the other jobs' results are complete):"
        ]
        for path in failed:
            overrides, _, message = path.read_text().partition("\n")
            first = message.strip().splitlines()[0] if message.strip() else "?"
            lines.append(f"  job {path.parent.name} ({overrides or 'no overrides'}): {first}")
        print("\n".join(lines), file=sys.stderr)
        sys.exit(2)


def _job_number(path: Path) -> tuple[int, str]:
    name = path.parent.name
    return (int(name), name) if name.isdigit() else (sys.maxsize, name)
