"""An MLflow store filled with runs shaped like ``steerlab.train``'s, for the report tests.

``fill_store`` writes no checkpoints and trains nothing: each run gets the tags, a few params,
the test/val/baseline (and closed-loop ``drive/...``, see ``drive_metrics``) metrics
``metrics_fn`` returns (steerlab names, '@' mapped to '_at_' as ``steerlab.runs.tracking``
does), and a small ``predictions/predictions_test.csv`` artifact. ``fill_dagger`` adds what
``python -m steerlab.dagger`` logs: a parent run and one training run per iteration.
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

from steerlab.cli.experiment_grid import ComposedExperiment
from steerlab.reporting.grid import ExpectedGrid
from steerlab.runs.contract import (
    MODEL_POLICY,
    TAG_COMMAND,
    TAG_DAGGER_ITERATION,
    TAG_OUTPUT_DIR,
    TAG_PARENT_RUN_ID,
    dagger_run_names,
    drive_metric_name,
    mlflow_metric_name,
    run_name,
)

#: the fixed group of each paper experiment (what its ``override /group:`` sets); a grid that
#: sweeps both (closed_loop) fixes none; the drive ablation (variant) fixes both to the defaults
FIXED = {
    "loss": {"fusion": "none"},
    "fusion": {"loss": "steeringloss2"},
    "fusion+loss": {},
    "variant": {"loss": "steeringloss2", "fusion": "none"},
    "fusion+camera": {"loss": "steeringloss2"},
}
#: the variants of conf/variant/ that set fusion.at (their runs are tagged with it)
VARIANT_FUSION = {"orientations": "input"}
MINUTE_MS = 60_000


_TEMPLATE: list[Path] = []


def grid_of(experiment: str) -> ExpectedGrid:
    """``ComposedExperiment(experiment).grid()``, composed once per test process (each call
    gets a copy): the report library's functions take the grid in place of the experiment's
    name, and composing it costs a Hydra composition per row (about a second for table 1)."""
    return copy.deepcopy(_composed_grid(experiment))


@functools.cache
def _composed_grid(experiment: str) -> ExpectedGrid:
    return ComposedExperiment(experiment).grid()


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
    minutes: Callable[[dict], float] | None = None,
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
    apart in grid order and end 0.5 s later, or ``minutes(run)`` minutes later.

    A grid of ``variant`` rows (the drive ablation) gives every run a ``variant`` tag; its runs
    all have the same name, so ``leave_out`` and the like then take ``<name>@<variant>`` and
    the result's keys are those; ``camera`` rows (the camera table) likewise, ``<name>@<camera>``.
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
            spec["fusion"] = VARIANT_FUSION.get(spec.get("variant"), spec["fusion"])
            name = run_name(dataset, spec["loss"], spec["fusion"], seed)
            key = f"{name}@{spec['variant']}" if "variant" in spec else name
            key = f"{name}@{spec['camera']}" if "camera" in spec else key
            if key in leave_out:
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
                **({"variant": spec["variant"]} if "variant" in spec else {}),
                **({"camera": spec["camera"]} if "camera" in spec else {}),
            }
            start = start_ms + 1000 * k
            run_id = _log_run(client, exp_id, name, tags, metrics_fn(spec), start)
            if predictions:
                folder = Path(tmp) / key
                folder.mkdir()
                csv_path = write_predictions(
                    folder / "predictions_test.csv", split_frames(dataset), 0.8 + 0.05 * i, 0.5
                )
                client.log_artifact(run_id, str(csv_path), "predictions")
            ids[key] = run_id
            if key in running:
                continue
            status = "FAILED" if key in failed else "FINISHED"
            end = start + (500 if minutes is None else round(minutes(spec) * MINUTE_MS))
            client.set_terminated(run_id, status, end_time=end)
    return ids


def _log_run(
    client: MlflowClient, exp_id: str, name: str, tags: dict, metrics: dict, start: int
) -> str:
    """A new RUNNING run with ``tags``, the params of its grid tags and ``metrics`` (steerlab
    names; None not logged); returns its id."""
    run = client.create_run(exp_id, start_time=start, tags=tags, run_name=name)
    params = {
        "dataset/name": tags["dataset"],
        "loss/name": tags["loss"],
        "fusion/at": tags["fusion"],
        "seed": tags["seed"],
    }
    metrics = {"data/dropped_frames": 0.0, **metrics}
    client.log_batch(
        run.info.run_id,
        metrics=[
            Metric(mlflow_metric_name(m), float(v), start, 0)
            for m, v in metrics.items()
            if v is not None
        ],
        params=[Param(p, v) for p, v in params.items()],
        tags=[RunTag("best_checkpoint", f"{tags['output_dir']}/best.ckpt")],
    )
    return run.info.run_id


def fill_dagger(
    tracking_uri: str,
    experiment: str,
    seeds: Sequence[int],
    metrics_fn: Callable[[dict], dict[str, float]],
    *,
    variant: str,
    iterations: int,
    train_minutes: Callable[[int, int], float],
    collect_minutes: float,
    leave_out: Collection[tuple[int, int]] = (),
    budget: str = "-",
    start_ms: int = 1_750_000_000_000,
) -> dict[tuple[int, int | None], str]:
    """What ``python -m steerlab.dagger experiment=<experiment> variant=<variant> seed=S`` logs
    for each seed S (on ``sim``, SteeringLoss2, no fusion), in the MLflow experiment
    ``experiment`` (which must exist): a parent run ``dagger-<run name>`` (tag
    ``command=dagger``) and for iterations 0..``iterations`` a training run
    ``<run name>-dagger<i>`` tagged as a training run of ``variant`` plus ``dagger_iteration=i``
    and ``mlflow.parentRunId``.

    Times, in minutes from the parent's start (which is 1 hour after the previous seed's):
    iteration 0 trains for ``train_minutes(seed, 0)``; each later iteration first collects for
    ``collect_minutes`` (no run), then its run trains for ``train_minutes(seed, i)``; the
    parent ends with the last iteration. ``metrics_fn`` gets ``{"dataset", "loss", "fusion",
    "seed", "variant", "dagger_iteration"}``. ``(seed, i)`` in ``leave_out``: that iteration's
    run is not created (the parent still is). Returns ``{(seed, i): run id}`` and
    ``{(seed, None): parent run id}``.
    """
    client = MlflowClient(tracking_uri)
    exp_id = client.get_experiment_by_name(experiment).experiment_id
    ids: dict[tuple[int, int | None], str] = {}
    for n, seed in enumerate(seeds):
        base = run_name("sim", "steeringloss2", VARIANT_FUSION.get(variant, "none"), seed)
        t0 = start_ms + 60 * MINUTE_MS * n
        folder = f"/outputs/dagger/{seed}"
        parent = client.create_run(
            exp_id,
            start_time=t0,
            tags={TAG_COMMAND: "dagger", TAG_OUTPUT_DIR: folder},
            run_name=dagger_run_names(base),
        ).info.run_id
        ids[(seed, None)] = parent
        t = t0
        for i in range(iterations + 1):
            if i > 0:
                t += round(collect_minutes * MINUTE_MS)
            end = t + round(train_minutes(seed, i) * MINUTE_MS)
            if (seed, i) not in leave_out:
                tags = {
                    "dataset": "sim",
                    "dataset_root": "/data/sim",
                    "loss": "steeringloss2",
                    "fusion": VARIANT_FUSION.get(variant, "none"),
                    "seed": str(seed),
                    "variant": variant,
                    "budget": budget,
                    "experiment": experiment,
                    "output_dir": f"{folder}/iteration_{i}",
                    TAG_DAGGER_ITERATION: str(i),
                    TAG_PARENT_RUN_ID: parent,
                }
                spec = {k: tags[k] for k in ("dataset", "loss", "fusion", "variant")}
                spec.update(seed=int(seed), dagger_iteration=i)
                run_id = _log_run(
                    client, exp_id, dagger_run_names(base, i), tags, metrics_fn(spec), t
                )
                client.set_terminated(run_id, "FINISHED", end_time=end)
                ids[(seed, i)] = run_id
            t = end
        client.set_terminated(parent, "FINISHED", end_time=t)
    return ids
