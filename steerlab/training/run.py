"""One training run from its composed config: fit, then validate and test the best checkpoint,
write the artifacts, and (``closed_loop.enabled``) drive it in the simulator.

The order of everything that draws random numbers is fixed (seed, module, data), so a
deterministic run (``trainer.precision=32-true trainer.deterministic=true``) reproduces its
metrics. Reading the data draws none; it comes before the module, whose checkpoint stores the
data's frame contract (``SteeringDataModule.contract``, built where the raw frames' size is
known). ``run_state.json`` follows the run (``steerlab.runs.resume``)."""

from __future__ import annotations

import logging
import time
import warnings
from pathlib import Path

import lightning as L
from lightning.fabric.utilities.exceptions import MisconfigurationException
from omegaconf import DictConfig, OmegaConf

from steerlab.catalog.datasets import generator_version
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
from steerlab.runs.sweeps import HydraJob, mark_run_failed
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
    find_resume,
    reusable_run,
    split_datasets,
    training_run_tags,
)
from steerlab.training.callbacks import best_checkpoint
from steerlab.training.composed import (
    logged_params,
    resolved_config,
    results_fingerprint,
    run_fingerprint,
)
from steerlab.training.logged_model import log_run_model

log = logging.getLogger("steerlab.train")
# Lightning's own use of a deprecated torch API; nothing a steerlab user can act on.
warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\).*")


def train(
    cfg: DictConfig, init_weights: str | Path | None = None, job: HydraJob | None = None
) -> dict[str, float]:
    """Train, validate and test one configuration; returns its metrics (``val/...``, ``test/``).

    ``init_weights``: a steerlab checkpoint whose weights the network starts from (fine-tuning,
    as DAgger's ``dagger.init=finetune`` does) instead of its initialisation; the optimiser and
    the schedule start afresh. ``job``: where the run sits in Hydra (its ``budget`` and
    ``experiment`` tags, a multirun's resume; the command passes
    ``cli.hydra_runtime.hydra_job()``); None: outside Hydra."""
    job = job or HydraJob()
    t0 = time.perf_counter()
    # a damaged or locked store, before any data
    for lcfg in mlflow_logger_configs(cfg.get("logger")):
        uri = resolve_tracking_uri(lcfg.get("tracking_uri"))
        check_sqlite_store(uri, "logger.mlflow.tracking_uri")
    # of the config as composed, and of the data generator's version (runs.fingerprints)
    results = results_fingerprint(cfg, generator_version(cfg.dataset.get("name")))
    reused = reusable_run(cfg, results)
    if reused is not None:
        return reused_metrics(cfg, reused)
    apply_compute(cfg)
    fingerprint = run_fingerprint(cfg)
    point = find_resume(cfg, fingerprint, job)
    L.seed_everything(cfg.seed, workers=True)
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    source, dm, module = data_and_module(cfg, init_weights)
    name = config_run_name(cfg, source.name)
    t_data = time.perf_counter() - t0
    frames = float(dm.split_steering("train").size)  # labelled training frames

    loggers = build_loggers(cfg, name, point)
    trainer = build_trainer(cfg, loggers)
    for lg in loggers:
        lg.log_hyperparams(logged_params(cfg))
    mlflow = next((lg for lg in loggers if isinstance(lg, SteerlabMLFlowLogger)), None)
    if trainer.is_global_zero:
        start_run_state(
            out_dir,
            fingerprint,
            mlflow_run_id=mlflow.run_id if mlflow is not None else None,
            tracking_uri=logger_tracking_uri(mlflow) if mlflow is not None else None,
            resumed=point is not None,
        )
    if mlflow is not None:
        mlflow.set_tags(training_run_tags(cfg, source.name, source.root, job, results))
        mlflow.log_metrics(
            {"data/dropped_frames": float(dm.cache.dropped_frames), "data/train_frames": frames}
        )
        log_dataset_inputs(mlflow.experiment, mlflow.run_id, split_datasets(source, dm))
    try:
        metrics, t_fit = fit_and_test(cfg, trainer, module, dm, point, out_dir, name, mlflow)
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


def data_and_module(cfg: DictConfig, init_weights: str | Path | None = None):
    """``(source, datamodule, module)``: the data read first (a data set with problems stops
    the run before any MLflow run exists), then the module with the data's frame contract
    (reading the data draws no random numbers: the module's initialisation is the same)."""
    source = build_source(cfg)
    dm = build_datamodule(cfg, source)
    with data_scope():
        dm.prepare_data()
        dm.setup("fit")
    module = build_module(cfg, dm.contract)
    if init_weights is not None:
        load_weights(module, init_weights)
    return source, dm, module


def fit_and_test(
    cfg, trainer, module, dm, point, out_dir: Path, name: str, mlflow
) -> tuple[dict[str, float], float]:
    """Fit (from ``point`` when resuming), test the best checkpoint, write and log the
    artifacts and the model, drive (``closed_loop.enabled``); the metrics and the seconds of
    the fit."""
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
    if cfg.test:
        metrics.update(evaluate_best(trainer, module, dm, best.path if best else None))
    if trainer.is_global_zero:
        config_yaml = OmegaConf.to_yaml(resolved_config(cfg))
        max_epochs = cfg.trainer.get("max_epochs")
        write_artifacts(config_yaml, max_epochs, module, dm, metrics, out_dir, name, mlflow, best)
        if cfg.test:  # the tested weights, linked to the test metrics
            log_run_model(cfg, module, dm, mlflow)
        if cfg.closed_loop.enabled:
            node = OmegaConf.to_container(cfg.closed_loop, resolve=True)
            opts = ClosedLoopOptions.from_node(node)
            metrics.update(drive_after_training(opts, module, dm.contract, out_dir, name, mlflow))
    return metrics, t_fit


def reused_metrics(cfg: DictConfig, run) -> dict[str, float]:
    """What a job returns in place of training (``reuse=true``): the metrics of the finished
    run ``run`` that has the job's results (steerlab names where the job asks for one)."""
    metrics = dict(run.data.metrics)
    wanted = str(cfg.optimized_metric)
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
