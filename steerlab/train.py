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
from steerlab.cli.training_plan import plan_training, resolved_config
from steerlab.errors import as_user_error
from steerlab.runs.contract import logged_params
from steerlab.runs.resume import RunAlreadyFinished
from steerlab.runs.sweeps import record_failed_job
from steerlab.search import SWEEPER_PLUGIN
from steerlab.training.builders import failed_job_tags
from steerlab.training.plan import TrainingPlan
from steerlab.training.run import train

log = logging.getLogger("steerlab.train")
#: the plan of the job this process is running, by its config's id: a job that fails after
#: it was planned is recorded as planned (a resumed job in the folder it resumes, with its
#: MLflow run; the precision it resolved)
_job_plans: dict[int, TrainingPlan] = {}


def job_failed(cfg: DictConfig, exc: Exception) -> None:
    """A failed sweep job: recorded as a FAILED MLflow run; a bug is raised again (Hydra shows
    its traceback), a user error is not (the sweep summary lists it, exit 2 at the end)."""
    if isinstance(exc, RunAlreadyFinished):  # resume=true over a sweep: this job is complete
        log.info("resume=true: this job finished before, in %s; skipped", exc.folder)
        return None
    user_error = as_user_error(exc, (MisconfigurationException,))
    job = hydra_job()
    plan = _job_plans.pop(id(cfg), None)
    if plan is not None:
        folder, config = plan.output_dir, plan.config
    else:  # refused before it was planned
        folder, config = Path(cfg.paths.output_dir), resolved_config(cfg)
    record_failed_job(
        folder,
        user_error or exc,
        failed_job_tags(config, job),
        logged_params(config),
        config.get("logger"),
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
    plan = _job_plans[id(cfg)] = plan_training(cfg, hydra_job())
    metrics = train(plan)
    _job_plans.pop(id(cfg), None)
    value = metrics.get(cfg.optimized_metric)
    return None if value is None else float(value)


if __name__ == "__main__":
    main()
