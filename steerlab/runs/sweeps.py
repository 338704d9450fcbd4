"""A sweep (``python -m steerlab.train -m ...``) in which some jobs fail.

A job that fails with an error the user can act on (bad data, a NaN loss, a bad value) must
not stop the sweep, and its failure must be visible where the results are read:

* ``record_failed_job`` (called by ``steerlab.train`` in a multirun) prints the job's one-line
  error, writes it to ``error.txt`` in the job's folder, and marks the job's MLflow run FAILED
  with the message in the tag ``error``. A job that failed before its MLflow run existed (bad
  data is found before training starts) gets a FAILED run with the job's tags (``dataset``,
  ``loss``, ``fusion``, ``seed``, ``budget``, ``experiment``) and params, so
  ``steerlab.report`` lists it as failed in its cell instead of missing.
* ``SweepSummary`` (a Hydra callback, ``conf/hydra/default.yaml``) prints, after the last job,
  which jobs failed and why, and exits with code 2; the other jobs' runs are complete.

Errors that are bugs (any other exception) are recorded the same way and then re-raised, so
Hydra shows their traceback.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

ERROR_FILE = "error.txt"


def in_multirun() -> bool:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def _job_overrides() -> list[str]:
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    return [str(o) for o in HydraConfig.get().overrides.task]


def record_failed_job(cfg: DictConfig, exc: BaseException, tags: dict[str, Any]) -> str:
    """Report and record a failed sweep job (see the module docstring); returns the message."""
    message = str(exc).strip() or type(exc).__name__
    print(f"steerlab: error: {message}", file=sys.stderr)
    out_dir = Path(cfg.paths.output_dir)
    overrides = " ".join(_job_overrides())
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / ERROR_FILE).write_text(f"{overrides}\n{message}\n")
    except OSError as err:  # an unwritable folder may be the very error
        log.warning("could not write %s: %s", out_dir / ERROR_FILE, err)
    try:
        _mark_failed_in_mlflow(cfg, out_dir, message, tags)
    except Exception as err:  # recording must never hide the job's own error
        log.warning("could not record the failed job in MLflow: %s", err)
    return message


def _mark_failed_in_mlflow(cfg: DictConfig, out_dir: Path, message: str, tags: dict) -> None:
    from mlflow import MlflowClient

    from steerlab.runs.resume import read_run_state
    from steerlab.runs.tracking import mlflow_logger_configs, prepare_store, resolve_tracking_uri

    configs = mlflow_logger_configs(cfg)
    if not configs:
        return
    lcfg = configs[0]
    uri = resolve_tracking_uri(OmegaConf.select(lcfg, "tracking_uri"))
    client = MlflowClient(uri)
    run_id = (read_run_state(out_dir) or {}).get("mlflow_run_id")
    error = message[:4900]
    if run_id:  # the run exists: Lightning marks it FAILED when the error came from fit/test
        client.set_tag(run_id, "error", error)
        if client.get_run(run_id).info.status == "RUNNING":
            client.set_terminated(run_id, "FAILED")
        return
    exp_id = prepare_store(
        uri,
        OmegaConf.select(lcfg, "experiment_name") or "lightning_logs",
        OmegaConf.select(lcfg, "artifact_location"),
    )
    all_tags = {**{k: str(v) for k, v in tags.items()}, "error": error}
    run = client.create_run(exp_id, run_name=str(tags.get("run_name", "failed")), tags=all_tags)
    _log_params(client, run.info.run_id, cfg)
    client.set_terminated(run.info.run_id, "FAILED")


def _log_params(client, run_id: str, cfg: DictConfig) -> None:
    from lightning.fabric.utilities.logger import _convert_params, _flatten_dict
    from mlflow.entities import Param

    from steerlab.train import logged_params  # the params a training run logs

    flat = _flatten_dict(_convert_params(logged_params(cfg)))
    items = [Param(k, str(v)[:6000]) for k, v in flat.items()]
    for i in range(0, len(items), 100):
        client.log_batch(run_id, params=items[i : i + 100])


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
