"""An MLflow store filled with runs shaped like ``steerlab.train``'s, for the report tests.

``fill_store`` writes no checkpoints and trains nothing: each run gets the tags, a few params,
the test/val/baseline (and closed-loop ``drive/...``, see ``drive_metrics``) metrics
``metrics_fn`` returns (steerlab names, '@' mapped to '_at_' as ``steerlab.runs.tracking``
does), and a small ``predictions/predictions_test.csv`` artifact.
"""

from __future__ import annotations

import atexit
import copy
import csv
import functools
import itertools
import shutil
import tempfile
from collections.abc import Callable, Collection, Sequence
from pathlib import Path

import numpy as np
from mlflow import MlflowClient
from mlflow.entities import Metric, Param, RunTag

from steerlab.reporting.grid import expected_grid
from steerlab.runs.contract import MODEL_POLICY, drive_metric_name, mlflow_metric_name, run_name

#: the fixed group of each paper experiment (what its ``override /group:`` sets); a grid that
#: sweeps both (closed_loop) fixes none
FIXED = {"loss": {"fusion": "none"}, "fusion": {"loss": "steeringloss2"}, "fusion+loss": {}}


_TEMPLATE: list[Path] = []


def grid_of(experiment: str) -> dict:
    """``expected_grid(experiment)``, composed once per test process (each call gets a copy):
    the report library's functions take the grid in place of the experiment's name, and
    composing it costs a Hydra composition per row (about a second for table 1)."""
    return copy.deepcopy(_composed_grid(experiment))


@functools.cache
def _composed_grid(experiment: str) -> dict:
    return expected_grid(experiment)


def new_store(path: Path) -> str:
    """A new, empty SQLite MLflow store at ``path``; returns its URI.

    MLflow builds a store's tables on first use (seconds); this copies a store built once per
    test process instead.
    """
    if not _TEMPLATE:
        folder = tempfile.mkdtemp(prefix="report_store_")
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        template = Path(folder) / "empty.db"
        MlflowClient(f"sqlite:///{template}").search_experiments()  # creates the tables
        _TEMPLATE.append(template)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(_TEMPLATE[0], path)
    return f"sqlite:///{path}"


def split_frames(dataset: str, lengths: Sequence[int] = (30, 30)) -> list[tuple[str, int, float]]:
    """``(sequence, frame, target_deg)`` of a data set's test split: one sine per sequence,
    amplitude 10 deg for ``sim`` and 30 deg otherwise, so the two distributions differ."""
    amp = 10.0 if dataset == "sim" else 30.0
    rows = []
    for j, n in enumerate(lengths):
        t = np.arange(n)
        for f, y in zip(t, amp * np.sin(2 * np.pi * t / n + j), strict=True):
            rows.append((f"seq_{j:02d}", int(f), float(y)))
    return rows


def drive_metrics(
    model: dict[str, dict[str, float]],
    expert: dict[str, dict[str, float]] | None = None,
    zero: dict[str, dict[str, float]] | None = None,
) -> dict[str, float]:
    """Closed-loop metrics under the run contract's names (``drive_metric_name``): each
    argument maps ``"overall"`` or a scenario to ``{metric: value}``; the model's become
    ``drive/<where>/<metric>``, the expert's ``drive/expert/<where>/<metric>``, zero steering's
    ``drive/zero/<where>/<metric>``."""
    out = {}
    for policy, by_where in ((MODEL_POLICY, model), ("expert", expert), ("zero", zero)):
        for where, values in (by_where or {}).items():
            out.update({drive_metric_name(k, where, policy): float(v) for k, v in values.items()})
    return out


def write_predictions(path: Path, frames: list[tuple[str, int, float]], gain: float, bias: float):
    """``predictions_test.csv`` as ``steerlab.evaluation.write_predictions_csv`` writes it."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["sequence", "frame", "target_deg", "prediction_deg"])
        for seq, f, y in frames:
            w.writerow([seq, f, f"{y:.4f}", f"{gain * y + bias:.4f}"])
    return path


def fill_store(
    tracking_uri: str,
    experiment: str,
    grid: dict[str, Sequence],
    metrics_fn: Callable[[dict], dict[str, float]],
    *,
    datasets: Sequence[str] = ("sim",),
    fixed: dict[str, str] | None = None,
    budget: str = "standard",
    leave_out: Collection[str] = (),
    failed: Collection[str] = (),
    running: Collection[str] = (),
    experiment_tag: str | None = None,
    artifact_root: Path | None = None,
    predictions: bool = True,
    start_ms: int = 1_700_000_000_000,
) -> dict[str, str]:
    """Create one run per (dataset, row, seed) of ``grid`` (``{"loss": [...], "seed": [...]}``,
    ``{"fusion": [...], "seed": [...]}``, or both groups: ``{"fusion": [...], "loss": [...],
    "seed": [...]}``, the rows being their combinations, the first key outer) in the MLflow
    experiment ``experiment``.

    ``metrics_fn(run)`` gets ``{"dataset", "loss", "fusion", "seed", "row_index",
    "index"}`` (``row_index``: the row's position in the grid; ``index``: each swept group's
    position, e.g. ``{"fusion": 2, "loss": 1}``) and returns metrics by steerlab name
    (``test/acc@5``, ``baseline_zero/test/sd``, ``drive/overall/autonomy``, ...; a value of
    None is not logged). Run names in ``leave_out`` are not created, those in ``failed`` end
    FAILED, those in ``running`` stay RUNNING. Returns ``{run name: run id}``. Runs start 1 s
    apart in grid order.
    """
    client = MlflowClient(tracking_uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        root = artifact_root or Path(tempfile.mkdtemp(prefix="report_artifacts_"))
        exp_id = client.create_experiment(experiment, artifact_location=Path(root).as_uri())
    else:
        exp_id = exp.experiment_id
    row_keys = [k for k in grid if k != "seed"]
    fixed = fixed if fixed is not None else FIXED["+".join(row_keys)]
    rows = list(itertools.product(*(enumerate(grid[key]) for key in row_keys)))
    ids: dict[str, str] = {}
    combos = itertools.product(datasets, enumerate(rows), grid["seed"])
    with tempfile.TemporaryDirectory() as tmp:
        for k, (dataset, (i, row), seed) in enumerate(combos):
            spec = {
                **fixed,
                **{key: value for key, (_, value) in zip(row_keys, row, strict=True)},
                "dataset": dataset,
                "seed": int(seed),
                "row_index": i,
                "index": {key: j for key, (j, _) in zip(row_keys, row, strict=True)},
            }
            name = run_name(dataset, spec["loss"], spec["fusion"], seed)
            if name in leave_out:
                continue
            tags = {
                "dataset": dataset,
                "dataset_root": f"/data/{dataset}",
                "loss": spec["loss"],
                "fusion": spec["fusion"],
                "seed": str(seed),
                "budget": budget,
                "experiment": experiment_tag or experiment,
                "output_dir": f"/outputs/multiruns/x/{k}",
            }
            start = start_ms + 1000 * k
            run = client.create_run(exp_id, start_time=start, tags=tags, run_name=name)
            run_id = run.info.run_id
            params = {
                "dataset/name": dataset,
                "loss/name": spec["loss"],
                "fusion/at": spec["fusion"],
                "seed": str(seed),
            }
            metrics = {"data/dropped_frames": 0.0, **metrics_fn(spec)}
            client.log_batch(
                run_id,
                metrics=[
                    Metric(mlflow_metric_name(m), float(v), start_ms + 1000 * k, 0)
                    for m, v in metrics.items()
                    if v is not None
                ],
                params=[Param(p, v) for p, v in params.items()],
                tags=[RunTag("best_checkpoint", f"/outputs/multiruns/x/{k}/best.ckpt")],
            )
            if predictions:
                folder = Path(tmp) / name
                folder.mkdir()
                csv_path = write_predictions(
                    folder / "predictions_test.csv", split_frames(dataset), 0.8 + 0.05 * i, 0.5
                )
                client.log_artifact(run_id, str(csv_path), "predictions")
            ids[name] = run_id
            if name in running:
                continue
            status = "FAILED" if name in failed else "FINISHED"
            client.set_terminated(run_id, status, end_time=start_ms + 1000 * k + 500)
    return ids
