"""``python -m steerlab.train``: compose a run with Hydra, train and test it, log it to MLflow
(``steerlab.training.run``).

Returns the validation metric named by ``optimized_metric`` (for sweepers). In a multirun
(``-m``) a job that fails, its config refused by the schema included, is recorded
(``steerlab.runs.sweeps``) and the sweep goes on. ``-m hparams_search=<name>`` searches
hyperparameters with Optuna (``steerlab.search``): each trial is such a job, and the space is
checked against the schema before the study opens (``steerlab.cli.sweep_check``).
"""

from __future__ import annotations

import logging
from pathlib import Path

from lightning.fabric.utilities.exceptions import MisconfigurationException
from omegaconf import DictConfig

from steerlab.cli.hydra_runtime import hydra_job
from steerlab.cli.scaffold import command
from steerlab.errors import as_user_error
from steerlab.runs.resume import RunAlreadyFinished
from steerlab.runs.sweeps import record_failed_job
from steerlab.search import SWEEPER_PLUGIN
from steerlab.training.builders import failed_job_tags
from steerlab.training.composed import logged_params, resolved_config
from steerlab.training.run import train

log = logging.getLogger("steerlab.train")


def job_failed(cfg: DictConfig, exc: Exception) -> None:
    """A failed sweep job: recorded as a FAILED MLflow run; a bug is raised again (Hydra shows
    its traceback), a user error is not (the sweep summary lists it, exit 2 at the end)."""
    if isinstance(exc, RunAlreadyFinished):  # resume=true over a sweep: this job is complete
        log.info("resume=true: this job finished before, in %s; skipped", exc.folder)
        return None
    user_error = as_user_error(exc, (MisconfigurationException,))
    job = hydra_job()
    record_failed_job(
        Path(cfg.paths.output_dir),
        user_error or exc,
        failed_job_tags(cfg, job),
        logged_params(cfg),
        resolved_config(cfg).get("logger"),
        job,
    )
    if user_error is None:
        raise exc
    return None


@command(
    "train",
    user_errors=(MisconfigurationException,),
    job_failed=job_failed,
    plugins=(SWEEPER_PLUGIN,),  # hydra/sweeper=steerlab_optuna (hparams_search=...)
)
def main(cfg: DictConfig) -> float | None:
    metrics = train(cfg, job=hydra_job())
    value = metrics.get(cfg.optimized_metric)
    return None if value is None else float(value)


if __name__ == "__main__":
    main()
