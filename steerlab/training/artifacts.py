"""What a finished training run leaves behind: the resolved config, per-frame predictions and
per-sequence metrics (CSV), plots, the data problems, the test results table on the console
(beside the all-zeros baseline and the expert ceiling, per world when there are several), the
best checkpoint's MLflow tags, and the closed-loop drive of the tested weights."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from steerlab.compat.internals import logger_tracking_uri
from steerlab.data.datamodule import SteeringDataModule
from steerlab.data.frame_contract import FrameContract
from steerlab.display.plots import plot_prediction_trace, plot_steering_distribution
from steerlab.evaluation.camera_leak import camera_leak, leak_line, leak_metrics, sequence_biases
from steerlab.evaluation.drive_options import ClosedLoopOptions
from steerlab.evaluation.drive_report import drive_metrics, format_text
from steerlab.evaluation.driving import run_closed_loop
from steerlab.evaluation.predictions import (
    results_table,
    write_per_sequence_csv,
    write_predictions_csv,
)
from steerlab.evaluation.split_scores import (
    CEILING_NOTE,
    CEILING_ROW,
    ZERO_ROW,
    SplitScores,
    gap_line,
    score_split,
    world_table,
)
from steerlab.files import write_text
from steerlab.runs.contract import (
    NO_VALUE,
    TAG_BEST_CHECKPOINT,
    TAG_BEST_EPOCH,
    TAG_BEST_MONITOR,
    TAG_BEST_SCORE,
    sequence_world,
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
    config_yaml: str,
    max_epochs: int | None,
    module: SteeringModule,
    dm: SteeringDataModule,
    metrics: dict[str, float],
    out_dir: Path,
    name: str,
    mlflow: SteerlabMLFlowLogger | None,
    best: BestEpoch | None,
) -> None:
    """Write the run's files into ``out_dir`` (and log them to ``mlflow``): ``config.yaml``
    (``config_yaml``), predictions, plots, data problems; add the reference rows' test metrics
    (all-zeros baseline, expert ceiling, the gap closed; per world) to ``metrics``; print the
    test results table (``max_epochs``: the trainer's, for the best checkpoint's line)."""
    cache = dm.cache
    arts: list[tuple[Path, str]] = []
    write_text(out_dir / "config.yaml", config_yaml, "the config")
    arts.append((out_dir / "config.yaml", "config"))
    scores = None
    cameras = {s.name: s.intrinsics for s in cache.sequences}
    raw = raw_cameras(cache)
    worlds = {s.name: sequence_world(s.metadata) for s in cache.sequences}
    leak = None
    for stage, items in module.predictions.items():
        if not items:
            continue
        seq_rows = [(cache.sequences[s].name, f, t, p) for s, f, t, p in items]
        path = write_predictions_csv(seq_rows, out_dir / f"predictions_{stage}.csv")
        arts.append((path, "predictions"))
        path = write_per_sequence_csv(
            seq_rows,
            cameras,
            out_dir / f"per_sequence_{stage}.csv",
            scenarios=worlds,
            raw=raw,
        )
        arts.append((path, "predictions"))
        if stage != "test":
            continue
        leak = _log_camera_leak(seq_rows, raw, metrics, mlflow)
        scores = score_split(stage, items, cache)
        if scores is None:
            print(f"\nTest split of {dm.source.name} is unlabelled: predictions in {path.parent}")
        else:
            logged = scores.metrics()
            metrics.update(logged)
            if mlflow is not None:
                mlflow.log_metrics(logged)
            arts.append((_test_trace(seq_rows, out_dir, name), "plots"))
    if cache.skipped:
        report = out_dir / "data_problems.txt"
        write_text(
            report,
            f"{cache.dropped_frames} frames dropped (dataset.on_bad_frame=skip) for:\n"
            + "\n".join(cache.skipped)
            + "\n",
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
    if scores is not None:
        n_test = int(dm.split_steering("test").size)
        print(f"\nTest split of {dm.source.name}: {n_test} frames (best checkpoint)")
        print(results_text(name, scores))
    if leak is not None:
        print(leak)
    if best is not None:
        print(f"\nbest checkpoint ({best.describe(max_epochs)}): {best.path}")
    print(f"\nrun folder: {out_dir}")
    if mlflow is not None:
        _print_mlflow_run(mlflow, name)


def _print_mlflow_run(mlflow, name: str) -> None:
    """Where the run is in MLflow, and the UI command that shows it."""
    uri = logger_tracking_uri(mlflow)
    print(f"MLflow: run {mlflow.run_id} ({name}) in {uri}")
    address = ui_address(mlflow.experiment_id, mlflow.run_id, "http://127.0.0.1:5000")
    print(f"MLflow UI: mlflow ui --backend-store-uri {uri}, then {address}")


def raw_cameras(cache) -> dict[str, dict[str, float | None]]:
    """Per sequence of the cache, its raw camera's ``raw_cx`` (pixels) and its mount's
    ``pitch_deg`` (None where the calibration records none): the per-sequence CSV's columns and
    what the camera leak is measured against."""
    raw_cx = {s.name: (s.raw_intrinsics or {}).get("cx") for s in cache.sequences}
    pitch = {s.name: (s.metadata.get("mount") or {}).get("pitch_deg") for s in cache.sequences}
    return {"raw_cx": raw_cx, "pitch_deg": pitch}


def _log_camera_leak(seq_rows: list, raw: dict, metrics: dict, mlflow) -> str:
    """The test split's camera leak (``evaluation.camera_leak``): into ``metrics`` and MLflow;
    returns its line for the output."""
    cx = {k: math.nan if v is None else float(v) for k, v in raw["raw_cx"].items()}
    leak = camera_leak(seq_rows, cx, raw["pitch_deg"])
    metrics.update(leak_metrics(leak))
    if mlflow is not None:
        mlflow.log_metrics(leak_metrics(leak))
    return leak_line(leak, len(sequence_biases(seq_rows)))


def _test_trace(seq_rows: list, out_dir: Path, name: str) -> Path:
    """The plot of the labelled test frames' ground truth and prediction."""
    target = np.concatenate([r[2] for r in seq_rows])
    pred = np.concatenate([r[3] for r in seq_rows])
    labelled = np.isfinite(target)
    return plot_prediction_trace(
        target[labelled],
        {name: pred[labelled]},
        out_dir / "plot_test_trace.png",
        title=f"{name}: test ground truth vs prediction",
    )


def results_text(name: str, scores: SplitScores) -> str:
    """The test results table of model ``name`` (its row, the all-zeros baseline's, the expert
    ceiling's where it exists), the share of the gap it closes, and a table per world when the
    split has several."""
    s = scores.overall
    rows = {name: s.model, ZERO_ROW: s.zeros}
    if s.ceiling is not None:
        rows[CEILING_ROW] = s.ceiling
    lines = [results_table(rows)]
    if s.ceiling is not None:
        lines += [CEILING_NOTE, gap_line(s)]
    elif scores.missing_expert:
        lines.append(
            f"no {CEILING_ROW}: {scores.missing_expert} of {s.frames} labelled test frames "
            "have no expert_deg"
        )
    if scores.worlds:
        lines += ["", f"Test split by world ({len(scores.worlds)} worlds):", world_table(scores)]
    return "\n".join(lines)


def drive_after_training(
    opts: ClosedLoopOptions,
    module: SteeringModule,
    contract: FrameContract,
    out_dir: Path,
    name: str,
    mlflow: SteerlabMLFlowLogger | None,
) -> dict[str, float]:
    """Closed-loop driving of the tested (best) weights with the data's frame ``contract``, as
    ``opts`` (the run's ``closed_loop`` node) say; metrics ``drive/...`` into the run."""
    t0 = time.perf_counter()
    report = run_closed_loop(module.net, contract, opts, out_dir / "drive", name)
    metrics = drive_metrics(report)
    if mlflow is not None:
        mlflow.log_metrics(metrics)
        for path in report["artifacts"]:
            mlflow.log_artifact(Path(path), "drive")
    print(f"\nClosed loop ({time.perf_counter() - t0:.0f} s, {out_dir / 'drive'}):")
    print(format_text(report))
    return metrics
