"""``python -m steerlab.train``: compose a run with Hydra, train and test it, log it to MLflow.

Returns the validation metric named by ``optimized_metric`` (for sweepers).
"""

from __future__ import annotations

import logging
import time
import warnings
from pathlib import Path

import hydra
import lightning as L
import numpy as np
from hydra.utils import instantiate
from lightning.fabric.utilities.exceptions import MisconfigurationException
from lightning.pytorch.callbacks import LearningRateMonitor
from omegaconf import DictConfig, OmegaConf

from steerlab.cli.conf_dir import CONF_DIR
from steerlab.data.datamodule import SteeringDataModule
from steerlab.data.sources import SOURCES, DatasetSource, source_from_config
from steerlab.errors import ConfigError, as_user_error, check_choice, exit_on_user_error
from steerlab.evaluation.plots import plot_prediction_trace, plot_steering_distribution
from steerlab.evaluation.predictions import (
    compute_metrics,
    results_table,
    write_per_sequence_csv,
    write_predictions_csv,
    zero_baseline,
)
from steerlab.runs.checkpoints import checked_checkpoint_io
from steerlab.runs.resume import RunAlreadyFinished
from steerlab.runs.sweeps import in_multirun, record_failed_job
from steerlab.runs.tracking import SteerlabMLFlowLogger
from steerlab.training.module import SteeringModule

DATASETS: dict[str, type[DatasetSource]] = SOURCES
log = logging.getLogger("steerlab.train")
# Lightning's own use of a deprecated torch API; nothing a steerlab user can act on.
warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\).*")


def build_source(cfg: DictConfig) -> DatasetSource:
    """The ``DatasetSource`` of ``cfg.dataset`` (its ``name`` picks the reader)."""
    return source_from_config(OmegaConf.to_container(cfg.dataset, resolve=True))


def build_datamodule(cfg: DictConfig, source: DatasetSource) -> SteeringDataModule:
    return SteeringDataModule(
        source,
        cache_dir=cfg.paths.cache_dir,
        orientation_norm=cfg.fusion.norm,
        progress=source.progress,
        **OmegaConf.to_container(cfg.data, resolve=True),
    )


def validate_config(cfg: DictConfig) -> None:
    """Checks of composed values that no library class reports under their config name
    (``fusion.norm`` and ``loss.*`` are checked, under those names, where they are used)."""
    from steerlab.models import FUSIONS

    check_choice("fusion.at", cfg.fusion.at, FUSIONS)
    ctx = cfg.data.eval_context
    if ctx is not None and ctx < 1:
        raise ConfigError(f"data.eval_context={ctx} must be >= 1 or null (stateful)")


def build_module(cfg: DictConfig) -> SteeringModule:
    model = OmegaConf.to_container(cfg.model, resolve=True)
    net = {
        **model["net"],
        "fusion": cfg.fusion.at,
        "input_height": cfg.data.height,
        "input_width": cfg.data.width,
    }
    return SteeringModule(
        net=net,
        loss=OmegaConf.to_container(cfg.loss, resolve=True),
        optimizer=model.get("optimizer"),
        scheduler=model.get("scheduler"),
        eval_context=cfg.data.eval_context,
        preprocess=preprocess_info(cfg),
        channels_last=bool(cfg.get("compute", {}).get("channels_last", False)),
    )


def preprocess_info(cfg: DictConfig) -> dict:
    """What the checkpoint must remember of the data: see ``SteeringModule``'s ``preprocess``."""
    from steerlab.runs.checkpoints import preprocess_from_config

    nodes = ("dataset", "data", "fusion")
    return preprocess_from_config({k: OmegaConf.to_container(cfg[k], resolve=True) for k in nodes})


def preprocess_raw_size(dm: SteeringDataModule, module: SteeringModule) -> list[int] | None:
    """``[width, height]`` of the training data's raw frames (the simulator's from its config)."""
    size = dm.cache.raw_frame_size()
    if size is None:
        return module.hparams.preprocess.get("raw_size")
    return [int(size[0]), int(size[1])]


def apply_compute(cfg: DictConfig) -> None:
    """Resolve ``trainer.precision: auto`` in the config (so the run logs what it used) and set
    torch's threads (``compute.threads``)."""
    from steerlab.training.compute import resolve_precision, set_threads

    cfg.trainer.precision = resolve_precision(
        cfg.trainer.get("precision", "32-true"), cfg.trainer.get("accelerator", "auto")
    )
    set_threads(cfg.get("compute", {}).get("threads"))


def _choice(group: str) -> str:
    """The option chosen for a config group in this Hydra run ("-" outside Hydra or if none)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return "-"
    return str(HydraConfig.get().runtime.choices.get(group) or "-")


def run_name(cfg: DictConfig, dataset: str) -> str:
    return cfg.run_name or f"{dataset}-{cfg.loss.name}-{cfg.fusion.at}-s{cfg.seed}"


def resolved_config(cfg: DictConfig) -> dict:
    """The run's configuration with every interpolation resolved, without Hydra's own node."""
    return {
        k: OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
        for k, v in cfg.items_ex(resolve=False)
        if k != "hydra"
    }


def run_fingerprint(cfg: DictConfig) -> dict:
    """What a resumed run must share with the run it continues: the resolved config with the
    run folder replaced by a placeholder (``steerlab.runs.resume``)."""
    from steerlab.runs.resume import _RUN_FOLDER, config_fingerprint

    saved = cfg.paths.output_dir
    cfg.paths.output_dir = _RUN_FOLDER
    try:
        return config_fingerprint(resolved_config(cfg))
    finally:
        cfg.paths.output_dir = saved


def find_resume(cfg: DictConfig, fingerprint: dict):
    """The ``ResumePoint`` of ``resume=...`` (None for a fresh run); points ``paths.output_dir``
    at the resumed run's folder."""
    from steerlab.runs.resume import find_resume_point

    point = find_resume_point(
        cfg.get("resume"), Path(cfg.paths.outputs_dir), fingerprint, sweep=in_multirun()
    )
    if point is not None:
        cfg.paths.output_dir = str(point.output_dir)
        log.info("resuming %s from %s", point.output_dir, point.checkpoint)
    return point


def run_tags(cfg: DictConfig, dataset: str, dataset_root) -> dict[str, object]:
    """The MLflow tags that place a run in an experiment's grid (``steerlab.report``)."""
    return {
        "dataset": dataset,
        "dataset_root": str(dataset_root),
        "loss": cfg.loss.name,
        "fusion": cfg.fusion.at,
        "seed": cfg.seed,
        "budget": _choice("budget"),
        "experiment": _choice("experiment"),
        "precision": cfg.trainer.precision,
        "output_dir": str(cfg.paths.output_dir),
    }


def logged_params(cfg: DictConfig) -> dict:
    """The MLflow params of a run: its resolved config without ``resume`` (a resumed run logs
    the same params into the same run, and MLflow refuses a changed value)."""
    return {k: v for k, v in resolved_config(cfg).items() if k != "resume"}


def _existing_mlflow_run(lcfg: DictConfig, point) -> str:
    """The MLflow run a resumed run continues; it must still be in this store."""
    from mlflow import MlflowClient
    from mlflow.exceptions import MlflowException

    from steerlab.runs.tracking import resolve_tracking_uri

    uri = resolve_tracking_uri(lcfg.get("tracking_uri"))
    try:
        MlflowClient(uri).get_run(point.mlflow_run_id)
    except MlflowException:
        raise ConfigError(
            f"resume: the run in {point.output_dir} logged to MLflow run {point.mlflow_run_id}, "
            f"which is not in the store {uri} (deleted, or MLFLOW_TRACKING_URI changed)"
        ) from None
    return point.mlflow_run_id


def train(cfg: DictConfig) -> dict[str, float]:
    """Train, validate and test one configuration; returns its metrics (``val/...``, ``test/``)."""
    from steerlab.runs.resume import start_run_state, write_run_state

    t0 = time.perf_counter()
    validate_config(cfg)
    apply_compute(cfg)
    fingerprint = run_fingerprint(cfg)
    point = find_resume(cfg, fingerprint)
    L.seed_everything(cfg.seed, workers=True)
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    source = build_source(cfg)
    dm = build_datamodule(cfg, source)
    module = build_module(cfg)
    name = run_name(cfg, source.name)
    # the data first: a data set with problems stops the run before any MLflow run exists
    dm.prepare_data()
    dm.setup("fit")
    # the raw frame size the crop was given for, known once the data is read
    module.hparams.preprocess["raw_size"] = preprocess_raw_size(dm, module)
    t_data = time.perf_counter() - t0

    loggers = []
    for lcfg in (cfg.get("logger") or {}).values():
        extra = {}
        if "MLFlowLogger" in lcfg.get("_target_", ""):
            extra = {"run_name": name}
            if point is not None and point.mlflow_run_id:
                extra["run_id"] = _existing_mlflow_run(lcfg, point)
        loggers.append(instantiate(lcfg, **extra))
    callbacks = [instantiate(c) for c in (cfg.get("callbacks") or {}).values()]
    if not loggers:  # nothing to monitor the learning rate into
        callbacks = [c for c in callbacks if not isinstance(c, LearningRateMonitor)]
    trainer: L.Trainer = instantiate(
        cfg.trainer, logger=loggers or False, callbacks=callbacks, plugins=[checked_checkpoint_io()]
    )

    for lg in loggers:
        lg.log_hyperparams(logged_params(cfg))
    mlflow = next((lg for lg in loggers if isinstance(lg, SteerlabMLFlowLogger)), None)
    if trainer.is_global_zero:
        start_run_state(
            out_dir,
            fingerprint,
            mlflow_run_id=mlflow.run_id if mlflow is not None else None,
            tracking_uri=mlflow._tracking_uri if mlflow is not None else None,
            resumed=point is not None,
        )
    if mlflow is not None:
        mlflow.set_tags(run_tags(cfg, source.name, source.root))

    if mlflow is not None:
        mlflow.log_metrics({"data/dropped_frames": float(dm.cache.dropped_frames)})
    try:
        trainer.fit(
            module,
            datamodule=dm,
            ckpt_path=point.checkpoint if point is not None else None,
            weights_only=True,  # a checkpoint cannot run code when it is resumed from
        )
        t_fit = time.perf_counter() - t0 - t_data

        ckpt = trainer.checkpoint_callback
        best = ckpt.best_model_path if ckpt is not None and ckpt.best_model_path else None
        metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
        if cfg.get("test", True):
            # val and test predictions from the same (best) weights
            trainer.validate(
                module, datamodule=dm, ckpt_path=best, verbose=False, weights_only=True
            )
            metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})
            trainer.test(module, datamodule=dm, ckpt_path=best, verbose=False, weights_only=True)
            metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})

        if trainer.is_global_zero:
            _write_artifacts(cfg, trainer, module, dm, metrics, out_dir, name, mlflow)
            if cfg.closed_loop.enabled:
                metrics.update(_drive(cfg, module, out_dir, name, mlflow))
    except BaseException:
        if trainer.is_global_zero:
            write_run_state(out_dir, status="failed")
        raise
    if trainer.is_global_zero:
        write_run_state(out_dir, status="finished")
    log.info("data %.1fs, fit %.1fs, total %.1fs", t_data, t_fit, time.perf_counter() - t0)
    return metrics


def _write_artifacts(cfg, trainer, module, dm, metrics, out_dir, name, mlflow) -> None:
    cache = dm.cache
    arts: list[tuple[Path, str]] = []
    (out_dir / "config.yaml").write_text(OmegaConf.to_yaml(resolved_config(cfg)))
    arts.append((out_dir / "config.yaml", "config"))
    rows = {}
    cameras = {s.name: s.intrinsics for s in cache.sequences}
    for stage, items in module.predictions.items():
        if not items:
            continue
        seq_rows = [(cache.sequences[s].name, f, t, p) for s, f, t, p in items]
        path = write_predictions_csv(seq_rows, out_dir / f"predictions_{stage}.csv")
        arts.append((path, "predictions"))
        path = write_per_sequence_csv(seq_rows, cameras, out_dir / f"per_sequence_{stage}.csv")
        arts.append((path, "predictions"))
        target = np.concatenate([r[2] for r in seq_rows])
        pred = np.concatenate([r[3] for r in seq_rows])
        labelled = np.isfinite(target)
        target, pred = target[labelled], pred[labelled]
        if stage == "test" and not labelled.any():
            print(f"\nTest split of {dm.source.name} is unlabelled: predictions in {path.parent}")
        elif stage == "test":
            rows[f"{name}"] = compute_metrics(pred, target)
            base = zero_baseline(target)
            rows["all-zeros baseline"] = base
            for k, v in base.items():
                metrics[f"baseline_zero/test/{k}"] = v
            if mlflow is not None:
                mlflow.log_metrics({f"baseline_zero/test/{k}": v for k, v in base.items()})
            plot = plot_prediction_trace(
                target,
                {name: pred},
                out_dir / "plot_test_trace.png",
                title=f"{name}: test ground truth vs prediction",
            )
            arts.append((plot, "plots"))
    if cache.skipped:
        report = out_dir / "data_problems.txt"
        report.write_text(
            f"{cache.dropped_frames} frames dropped (dataset.on_bad_frame=skip) for:\n"
            + "\n".join(cache.skipped)
            + "\n"
        )
        arts.append((report, "data"))
    dist = plot_steering_distribution(
        {s: dm.split_steering(s) for s in ("train", "val", "test")},
        out_dir / "plot_steering_distribution.png",
        title=f"{dm.source.name}: steering distribution",
    )
    arts.append((dist, "plots"))
    best = trainer.checkpoint_callback.best_model_path if trainer.checkpoint_callback else ""
    if mlflow is not None:
        for path, sub in arts:
            mlflow.log_artifact(path, sub)
        mlflow.set_tags({"best_checkpoint": best or "-"})
    if rows:
        n_test = int(dm.split_steering("test").size)
        print(f"\nTest split of {dm.source.name}: {n_test} frames (best checkpoint)")
        print(results_table(rows))
    print(f"\nrun folder: {out_dir}")
    if mlflow is not None:
        print(f"MLflow: run {mlflow.run_id} ({name}) in {mlflow._tracking_uri}")


def _drive(cfg, module, out_dir: Path, name: str, mlflow) -> dict[str, float]:
    """Closed-loop driving of the tested (best) weights; metrics ``drive/...`` into the run."""
    from steerlab.drive import drive_metrics, format_text, run_closed_loop

    cl = OmegaConf.to_container(cfg.closed_loop, resolve=True)
    t0 = time.perf_counter()
    report = run_closed_loop(module.net, module.hparams.preprocess, cl, out_dir / "drive", name)
    metrics = drive_metrics(report)
    if mlflow is not None:
        mlflow.log_metrics(metrics)
        for path in report["artifacts"]:
            mlflow.log_artifact(Path(path), "drive")
    print(f"\nClosed loop ({time.perf_counter() - t0:.0f} s, {out_dir / 'drive'}):")
    print(format_text(report))
    return metrics


def _failed_job_tags(cfg: DictConfig) -> dict[str, object]:
    name = str(cfg.dataset.get("name", "-"))
    tags = run_tags(cfg, name, cfg.dataset.get("root", "-"))
    tags["run_name"] = run_name(cfg, name)
    return tags


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="train")
def main(cfg: DictConfig) -> float | None:
    if not in_multirun():
        with exit_on_user_error(MisconfigurationException):
            metrics = train(cfg)
    else:  # a failed job is recorded and the sweep goes on (steerlab/runs/sweeps.py)
        try:
            metrics = train(cfg)
        except RunAlreadyFinished as done:  # resume=true over a sweep: this job is complete
            log.info("resume=true: this job finished before, in %s; skipped", done.folder)
            return None
        except Exception as exc:
            user_error = as_user_error(exc, (MisconfigurationException,))
            record_failed_job(cfg, user_error or exc, _failed_job_tags(cfg))
            if user_error is None:  # a bug: Hydra shows its traceback
                raise
            return None
    value = metrics.get(cfg.optimized_metric)
    return None if value is None else float(value)


if __name__ == "__main__":
    main()
