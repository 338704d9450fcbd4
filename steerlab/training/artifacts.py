"""What a finished training run leaves behind: the resolved config, per-frame predictions and
per-sequence metrics (CSV), plots, the data problems, the test results table on the console,
the best checkpoint's MLflow tags, and the closed-loop drive of the tested weights."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from steerlab.data.datamodule import SteeringDataModule
from steerlab.data.frame_contract import FrameContract
from steerlab.display.plots import plot_prediction_trace, plot_steering_distribution
from steerlab.evaluation.driving import drive_metrics, format_text, run_closed_loop
from steerlab.evaluation.predictions import (
    compute_metrics,
    results_table,
    write_per_sequence_csv,
    write_predictions_csv,
    zero_baseline,
)
from steerlab.runs.contract import (
    NO_VALUE,
    TAG_BEST_CHECKPOINT,
    TAG_BEST_EPOCH,
    TAG_BEST_MONITOR,
    TAG_BEST_SCORE,
    resolved_config,
)
from steerlab.runs.tracking import SteerlabMLFlowLogger, ui_address
from steerlab.training.callbacks import BestEpoch
from steerlab.training.module import SteeringModule


def best_checkpoint_tags(best: BestEpoch | None) -> dict[str, object]:
    """The MLflow tags of the best checkpoint: its path, epoch index, metric and value."""
    if best is None:
        return {TAG_BEST_CHECKPOINT: NO_VALUE}
    return {
        TAG_BEST_CHECKPOINT: best.path,
        TAG_BEST_EPOCH: NO_VALUE if best.epoch is None else best.epoch,
        TAG_BEST_MONITOR: best.monitor,
        TAG_BEST_SCORE: NO_VALUE if best.score is None else best.score,
    }


def write_artifacts(
    cfg: DictConfig,
    module: SteeringModule,
    dm: SteeringDataModule,
    metrics: dict[str, float],
    out_dir: Path,
    name: str,
    mlflow: SteerlabMLFlowLogger | None,
    best: BestEpoch | None,
) -> None:
    """Write the run's files into ``out_dir`` (and log them to ``mlflow``), add the all-zeros
    baseline's test metrics to ``metrics``, and print the test results table."""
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
    if mlflow is not None:
        for path, sub in arts:
            mlflow.log_artifact(path, sub)
        mlflow.set_tags(best_checkpoint_tags(best))
    if rows:
        n_test = int(dm.split_steering("test").size)
        print(f"\nTest split of {dm.source.name}: {n_test} frames (best checkpoint)")
        print(results_table(rows))
    if best is not None:
        print(f"\nbest checkpoint ({best.describe(cfg.trainer.get('max_epochs'))}): {best.path}")
    print(f"\nrun folder: {out_dir}")
    if mlflow is not None:
        print(f"MLflow: run {mlflow.run_id} ({name}) in {mlflow._tracking_uri}")
        address = ui_address(mlflow.experiment_id, mlflow.run_id, "http://127.0.0.1:5000")
        print(f"MLflow UI: mlflow ui --backend-store-uri {mlflow._tracking_uri}, then {address}")


def drive_after_training(
    cfg: DictConfig,
    module: SteeringModule,
    contract: FrameContract,
    out_dir: Path,
    name: str,
    mlflow: SteerlabMLFlowLogger | None,
) -> dict[str, float]:
    """Closed-loop driving of the tested (best) weights with the data's frame ``contract``;
    metrics ``drive/...`` into the run."""
    cl = OmegaConf.to_container(cfg.closed_loop, resolve=True)
    t0 = time.perf_counter()
    report = run_closed_loop(module.net, contract, cl, out_dir / "drive", name)
    metrics = drive_metrics(report)
    if mlflow is not None:
        mlflow.log_metrics(metrics)
        for path in report["artifacts"]:
            mlflow.log_artifact(Path(path), "drive")
    print(f"\nClosed loop ({time.perf_counter() - t0:.0f} s, {out_dir / 'drive'}):")
    print(format_text(report))
    return metrics
