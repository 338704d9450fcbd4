"""One training run from its plan (``training.plan.TrainingPlan``, made from the composed
config by ``cli.training_plan.plan_training``): fit, then validate and test the best
checkpoint, write the artifacts, and (``closed_loop.enabled``) drive it in the simulator.

The order of everything that draws random numbers is fixed (seed, module, data), so a
deterministic run (``trainer.precision=32-true trainer.deterministic=true``) reproduces its
metrics. Reading the data draws none; it comes before the module, whose checkpoint stores the
data's frame contract (``SteeringDataModule.contract``, built where the raw frames' size is
known). ``run_state.json`` follows the run (``steerlab.runs.resume``)."""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import lightning as L
from lightning.fabric.utilities.exceptions import MisconfigurationException

from steerlab.compat.internals import logger_tracking_uri
from steerlab.errors import as_user_error
from steerlab.evaluation.drive_options import ClosedLoopOptions
from steerlab.runs.checkpoints import load_steering_checkpoint
from steerlab.runs.contract import (
    DATA_TIME_METRIC,
    NO_VALUE,
    TAG_CONFIG_FINGERPRINT,
    WALL_TIME_METRIC,
    config_run_name,
    mlflow_metric_name,
)
from steerlab.runs.datasets import log_dataset_inputs
from steerlab.runs.resume import start_run_state, write_run_state
from steerlab.runs.sweeps import mark_run_failed
from steerlab.runs.tracking import (
    SteerlabMLFlowLogger,
    check_sqlite_store,
    mlflow_logger_configs,
    resolve_tracking_uri,
)
from steerlab.training.artifacts import drive_after_training, write_artifacts
from steerlab.training.builders import (
    apply_compute,
    build_datamodule,
    build_loggers,
    build_module,
    build_source,
    build_trainer,
    data_scope,
    reusable_run,
    split_datasets,
    training_run_tags,
)
from steerlab.training.callbacks import best_checkpoint
from steerlab.training.logged_model import log_run_model
from steerlab.training.plan import TrainingPlan

log = logging.getLogger("steerlab.train")
# Lightning's own use of a deprecated torch API; nothing a steerlab user can act on.
warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\).*")


def train(plan: TrainingPlan, init_weights: str | Path | None = None) -> dict[str, float]:
    """Train, validate and test the run ``plan`` decided; returns its metrics (``val/...``,
    ``test/``).

    ``init_weights``: a steerlab checkpoint whose weights the network starts from (fine-tuning,
    as DAgger's ``dagger.init=finetune`` does) instead of its initialisation; the optimiser and
    the schedule start afresh."""
    t0 = time.perf_counter()
    config = plan.config
    # a damaged or locked store, before any data
    for lcfg in mlflow_logger_configs(config.get("logger")):
        uri = resolve_tracking_uri(lcfg.get("tracking_uri"))
        check_sqlite_store(uri, "logger.mlflow.tracking_uri")
    reused = reusable_run(config, plan.results_fingerprint)
    if reused is not None:
        return reused_metrics(config, reused)
    apply_compute(plan.node("compute"))
    point = plan.resume
    if point is not None:
        log.info("resuming %s from %s", point.output_dir, point.checkpoint)
    L.seed_everything(config["seed"], workers=True)
    out_dir = plan.output_dir
    out_dir.mkdir(parents=True, exist_ok=True)

    source, dm, module = data_and_module(config, init_weights)
    name = config_run_name(config, source.name)
    t_data = time.perf_counter() - t0
    frames = float(dm.split_steering("train").size)  # labelled training frames

    loggers = build_loggers(plan.lightning, config, name, point)
    trainer = build_trainer(plan.lightning, loggers)
    for lg in loggers:
        lg.log_hyperparams(plan.params)
    mlflow = next((lg for lg in loggers if isinstance(lg, SteerlabMLFlowLogger)), None)
    if trainer.is_global_zero:
        start_run_state(
            out_dir,
            plan.run_fingerprint,
            mlflow_run_id=mlflow.run_id if mlflow is not None else None,
            tracking_uri=logger_tracking_uri(mlflow) if mlflow is not None else None,
            resumed=point is not None,
        )
    if mlflow is not None:
        tags = training_run_tags(
            config, source.name, source.root, plan.job, plan.results_fingerprint
        )
        mlflow.set_tags(tags)
        mlflow.log_metrics(
            {"data/dropped_frames": float(dm.cache.dropped_frames), "data/train_frames": frames}
        )
        log_dataset_inputs(mlflow.experiment, mlflow.run_id, split_datasets(source, dm))
    try:
        metrics, t_fit = fit_and_test(plan, trainer, module, dm, name, mlflow)
    except BaseException as exc:
        if trainer.is_global_zero:  # the reason in run_state.json and in MLflow's tag error
            user_error = as_user_error(exc, (MisconfigurationException,))
            mark_run_failed(
                out_dir,
                user_error or exc,
                logger_tracking_uri(mlflow) if mlflow is not None else None,
                mlflow.run_id if mlflow is not None else None,
            )
        raise
    total = time.perf_counter() - t0
    metrics[WALL_TIME_METRIC] = total
    if trainer.is_global_zero:
        if mlflow is not None:  # the whole run: data, fit, test, artifacts and the drive
            mlflow.log_metrics({WALL_TIME_METRIC: total, DATA_TIME_METRIC: t_data})
        write_run_state(out_dir, status="finished")
    log.info("data %.1fs, fit %.1fs, total %.1fs", t_data, t_fit, total)
    return metrics


def data_and_module(config: Mapping[str, Any], init_weights: str | Path | None = None):
    """``(source, datamodule, module)`` of a resolved config: the data read first (a data set
    with problems stops the run before any MLflow run exists), then the module with the data's
    frame contract (reading the data draws no random numbers: the module's initialisation is
    the same)."""
    source = build_source(config)
    dm = build_datamodule(config, source)
    with data_scope():
        dm.prepare_data()
        dm.setup("fit")
    module = build_module(config, dm.contract)
    if init_weights is not None:
        load_weights(module, init_weights)
    return source, dm, module


def fit_and_test(
    plan: TrainingPlan, trainer, module, dm, name: str, mlflow
) -> tuple[dict[str, float], float]:
    """Fit (from ``plan.resume`` when resuming), test the best checkpoint, write and log the
    artifacts and the model, drive (``closed_loop.enabled``); the metrics and the seconds of
    the fit."""
    config, point, out_dir = plan.config, plan.resume, plan.output_dir
    t0 = time.perf_counter()
    trainer.fit(
        module,
        datamodule=dm,
        ckpt_path=point.checkpoint if point is not None else None,
        weights_only=True,  # a checkpoint cannot run code when it is resumed from
    )
    t_fit = time.perf_counter() - t0
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    metrics["data/train_frames"] = float(dm.split_steering("train").size)
    best = best_checkpoint(trainer)
    if config["test"]:
        metrics.update(evaluate_best(trainer, module, dm, best.path if best else None))
    if trainer.is_global_zero:
        max_epochs = plan.node("trainer").get("max_epochs")
        write_artifacts(
            plan.config_yaml, max_epochs, module, dm, metrics, out_dir, name, mlflow, best
        )
        if config["test"]:  # the tested weights, linked to the test metrics
            log_run_model(config, module, dm, mlflow)
        if config["closed_loop"]["enabled"]:
            opts = ClosedLoopOptions.from_node(dict(config["closed_loop"]))
            metrics.update(drive_after_training(opts, module, dm.contract, out_dir, name, mlflow))
    return metrics, t_fit


def reused_metrics(config: Mapping[str, Any], run) -> dict[str, float]:
    """What a job returns in place of training (``reuse=true``): the metrics of the finished
    run ``run`` that has the job's results (steerlab names where the job asks for one)."""
    metrics = dict(run.data.metrics)
    wanted = str(config["optimized_metric"])
    if mlflow_metric_name(wanted) in metrics:
        metrics[wanted] = metrics[mlflow_metric_name(wanted)]
    tag = run.data.tags.get("experiment", NO_VALUE)  # the config's experiment= choice
    where = (
        f"MLflow experiment {run.info.experiment_id}" if tag == NO_VALUE else f"experiment {tag}"
    )
    log.info(
        "reuse=true: run %s (%s, %s) has this config's results (fingerprint %s); "
        "not training it again",
        run.info.run_id,
        run.info.run_name,
        where,
        run.data.tags.get(TAG_CONFIG_FINGERPRINT, "?"),
    )
    return metrics


def load_weights(module, path: str | Path) -> None:
    """The network weights of the checkpoint ``path`` into ``module`` (same architecture)."""
    net, _ = load_steering_checkpoint(path)
    module.net.load_state_dict(net.state_dict())


def evaluate_best(trainer: L.Trainer, module, dm, ckpt: str | None) -> dict[str, float]:
    """Validate and test the weights of ``ckpt`` (the best checkpoint; None: the module's
    own), so the val and test predictions come from the same weights; their metrics."""
    metrics: dict[str, float] = {}
    for run_eval in (trainer.validate, trainer.test):
        run_eval(module, datamodule=dm, ckpt_path=ckpt, verbose=False, weights_only=True)
        metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})
    return metrics
