"""DAgger over steerlab's training: iteration 0 trains on the simulator's expert data; each
later iteration drives the current model (``collect``), adds what it recorded to the training
data and trains again (``steerlab.dagger`` is the command).

MLflow: one parent run (``dagger-<run name>``, experiment ``${task_name}`` = ``dagger``) holds
the learning curve (``dagger/autonomy``, ``dagger/interventions_per_km``,
``dagger/train_frames``, ``dagger/collected_frames``; step = iteration) and
``learning_curve.png``; each iteration is a training run (``<run name>-dagger<i>``) under it
(MLflow's ``mlflow.parentRunId`` tag), with its data size, its open-loop metrics and its
closed-loop report (``closed_loop.enabled``: the held-out evaluation roads, as in training).

Resumption (``state``): an interrupted run rerun with ``resume=true`` keeps its complete
iterations and restarts the interrupted one from its beginning; its parent run is continued.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

from steerlab.display.plots import plot_learning_curve
from steerlab.errors import ConfigError
from steerlab.evaluation.closed_loop import InterventionRule
from steerlab.imitation.collect import DriveSpec, beta_at, collect_drives
from steerlab.imitation.options import DaggerOptions
from steerlab.imitation.plan import DaggerPlan, IterationSpec
from steerlab.imitation.state import DaggerState, Iteration, find_resumable, new_state
from steerlab.runs.checkpoints import load_steering_checkpoint
from steerlab.runs.contract import (
    BEST_CHECKPOINT,
    DAGGER_CURVE,
    DAGGER_WALL_TIME_METRIC,
    TAG_BEST_CHECKPOINT,
    TAG_DAGGER_ITERATION,
    TAG_OUTPUT_DIR,
    TAG_PARENT_RUN_ID,
    WALL_TIME_METRIC,
    config_run_name,
    dagger_metric_name,
    dagger_run_names,
    drive_metric_name,
)
from steerlab.runs.resume import read_run_state
from steerlab.runs.tracking import TrackedRun, start_run
from steerlab.sim.config import SimConfig
from steerlab.training.run import train

log = logging.getLogger("steerlab.dagger")


def run_dagger(plan: DaggerPlan, on_iteration: Callable[[int], None] | None = None) -> dict:
    """Run (or, ``resume``, continue) DAgger as ``plan`` says; the result::

    {"iterations": [{"iteration", "train_frames", "autonomy", "interventions_per_km",
                     "mlflow_run_id"}, ...],
     "final": <the closed-loop report of the last iteration's model>,
     "mlflow_parent_run_id": str, "folder": str}

    ``on_iteration(i)`` is called before iteration ``i`` starts (a test stops a run there)."""
    opts = _checked_options(plan)
    state, resumed = _open_state(plan)
    uri = str(plan.config["paths"]["mlflow_uri"])
    base = config_run_name(plan.config, "sim")
    parent = _parent_run(plan, state, uri, base, resumed)
    spec = _drive_spec(plan.config, opts)
    try:
        for i in range(opts.iterations + 1):
            if i in state.done:
                log.info("DAgger iteration %d: complete before, kept", i)
                continue
            if on_iteration is not None:
                on_iteration(i)
            _run_one(plan, spec, state, i, parent, base)
        curve = plot_learning_curve(
            [it.iteration for it in state.iterations],
            [it.autonomy for it in state.iterations],
            [it.interventions_per_km for it in state.iterations],
            state.folder / "learning_curve.png",
        )
        parent.log_artifact(curve)
        parent.log_artifact(state.folder / "dagger_state.json")
    except BaseException:
        parent.end("KILLED" if _interrupted() else "FAILED")
        raise
    state.status = "finished"
    state.save()
    parent.end("FINISHED")
    last = state.iterations[-1]
    final = json.loads((Path(last.run_dir) / "drive" / "report.json").read_text())
    return {
        "iterations": [
            it.summary() for it in sorted(state.iterations, key=lambda it: it.iteration)
        ],
        "final": final,
        "mlflow_parent_run_id": parent.run_id,
        "folder": str(state.folder),
    }


def _checked_options(plan: DaggerPlan) -> DaggerOptions:
    """The ``dagger:`` options, once the plan is checked to be a DAgger run (the simulator's
    data, MLflow, a usable ``dagger.start``)."""
    opts, config = plan.options, plan.config
    if config["dataset"]["name"] != "sim":
        raise ConfigError(
            f"dataset={config['dataset']['name']}: DAgger needs the simulator's expert "
            "(dataset=sim)"
        )
    if "mlflow" not in (config.get("logger") or {}):
        raise ConfigError("logger: DAgger logs its iterations to MLflow (logger=mlflow)")
    if opts.start is not None:
        start_folder(Path(opts.start))  # before any run is opened
    return opts


def _open_state(plan: DaggerPlan) -> tuple[DaggerState, bool]:
    """The run's state: the one ``resume`` continues (its interrupted iteration's folders
    removed), else a new one in the output folder; and whether it was resumed."""
    paths, fingerprint = plan.config["paths"], plan.fingerprint
    state = find_resumable(
        plan.config.get("resume"), Path(paths["outputs_dir"]) / "dagger", fingerprint
    )
    resumed = state is not None
    if state is None:
        state = new_state(Path(paths["output_dir"]), fingerprint)
    for gone in state.clear_partial():
        log.info("resume: removed the interrupted iteration's %s", gone)
    return state, resumed


def _drive_spec(config, opts: DaggerOptions) -> DriveSpec:
    """What each iteration drives: the data set's simulator on ``opts``' roads, with the
    closed loop's intervention rule (``config``: the resolved DAgger config)."""
    sim = SimConfig.from_dict(dict(config["dataset"]["sim"]))
    cl = config["closed_loop"]
    return DriveSpec(
        sim=sim,
        scenarios=opts.scenarios,
        roads=opts.roads,
        distance_m=opts.distance_m,
        rule=InterventionRule(float(cl["max_path_error_m"]), float(cl["takeover_s"])),
        seed=opts.seed,
        min_frames=opts.min_frames,
    )


def _run_one(
    plan: DaggerPlan, spec: DriveSpec, state: DaggerState, i: int, parent: TrackedRun, base: str
) -> None:
    """Iteration ``i`` (iteration 0 adopted from ``dagger.start`` when given), added to the
    saved state and to the parent run's learning curve."""
    uri, opts = str(plan.config["paths"]["mlflow_uri"]), plan.options
    if i == 0 and opts.start is not None:
        it = adopt_run(Path(opts.start), uri)
    else:
        it = _iteration(plan, spec, state, i, parent.run_id, base)
        TrackedRun.existing(uri, it.mlflow_run_id).log_metrics(
            {DAGGER_WALL_TIME_METRIC: sum(x.seconds for x in state.iterations) + it.seconds}
        )
    state.iterations.append(it)
    state.save()
    parent.log_metrics({dagger_metric_name(k): float(getattr(it, k)) for k in DAGGER_CURVE}, step=i)
    log.info(
        "DAgger iteration %d: %d training frames, autonomy %.1f%%, %.2f interventions/km",
        i,
        it.train_frames,
        100 * it.autonomy,
        it.interventions_per_km,
    )


def _interrupted() -> bool:
    """The exception being handled is a Ctrl-C or a kill (not a failure)."""
    return isinstance(sys.exc_info()[1], KeyboardInterrupt | SystemExit)


def _parent_run(
    plan: DaggerPlan, state: DaggerState, uri: str, base: str, resumed: bool
) -> TrackedRun:
    if state.parent_run_id is not None:
        run = TrackedRun.existing(uri, state.parent_run_id)
        run.client.update_run(run.run_id, status="RUNNING")
        run.set_tags({"resumed": "true"})
        return run
    config = plan.config
    run = start_run(
        uri,
        str(config["task_name"]),
        dagger_run_names(base),
        tags={"command": "dagger", TAG_OUTPUT_DIR: str(state.folder), **(config.get("tags") or {})},
        artifact_location=config["paths"]["mlflow_artifacts"],
    )
    run.log_params(_flat(plan.params))
    state.parent_run_id = run.run_id
    state.save()
    return run


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _iteration(
    plan: DaggerPlan, spec: DriveSpec, state: DaggerState, i: int, parent_id: str, base: str
) -> Iteration:
    t0, opts = time.perf_counter(), plan.options
    collected, beta = 0, 1.0
    previous = _best_checkpoint(state, i - 1) if i > 0 else None
    if i > 0:
        beta = beta_at(i, opts.beta_decay)
        net, contract = load_steering_checkpoint(previous)
        tmp = state.data_dir(i, tmp=True)
        log.info("DAgger iteration %d: driving with beta = %.3f", i, beta)
        stats = collect_drives(net, contract, spec, tmp, i, beta)
        os.replace(tmp, state.data_dir(i))
        collected = int(stats["frames"])
        log.info(
            "DAgger iteration %d: recorded %d frames in %d pieces of %d drives "
            "(the mixture: %.2f interventions/km)",
            i,
            collected,
            stats["sequences"],
            stats["drives"],
            stats["mixture"]["interventions_per_km"],
        )
    run_tmp, run_dir = state.run_dir(i, tmp=True), state.run_dir(i)
    spec_i = iteration_spec(plan, state, i, run_tmp, parent_id, base)
    init = previous if (opts.init == "finetune" and previous is not None) else None
    metrics = train(plan.plan_iteration(spec_i), init_weights=init)
    run_state = read_run_state(run_tmp) or {}
    run_id = str(run_state.get("mlflow_run_id"))
    os.replace(run_tmp, run_dir)
    run = TrackedRun.existing(str(plan.config["paths"]["mlflow_uri"]), run_id)
    run.set_tags(
        {TAG_OUTPUT_DIR: str(run_dir), TAG_BEST_CHECKPOINT: str(run_dir / BEST_CHECKPOINT)}
    )
    train_frames = metrics["data/train_frames"]
    run.log_metrics({"data/collected_frames": collected})
    return Iteration(
        iteration=i,
        train_frames=int(train_frames),
        collected_frames=collected,
        beta=beta,
        autonomy=float(metrics[drive_metric_name("autonomy")]),
        interventions_per_km=float(metrics[drive_metric_name("interventions_per_km")]),
        mlflow_run_id=run_id,
        run_dir=str(run_dir),
        data_dir=str(state.data_dir(i)) if i > 0 else None,
        seconds=time.perf_counter() - t0,
        metrics={k: float(v) for k, v in metrics.items()},
    )


def start_folder(path: Path) -> Path:
    """The run folder ``dagger.start`` names (a folder or a checkpoint in it), checked: a
    finished training run with a best checkpoint that was driven after training."""
    folder = Path(path).expanduser().resolve()
    if folder.suffix == ".ckpt":
        folder = folder.parent.parent
    run_state = read_run_state(folder) or {}
    if run_state.get("status") != "finished" or not (folder / BEST_CHECKPOINT).is_file():
        raise ConfigError(f"dagger.start={folder}: not a finished steerlab training run folder")
    report = folder / "drive" / "report.json"
    if not report.is_file():
        raise ConfigError(
            f"dagger.start={folder}: the run was not driven after training (no {report}; "
            "train it with closed_loop.enabled=true)"
        )
    return folder


def adopt_run(folder: Path, uri: str) -> Iteration:
    """Iteration 0 from a training run that exists already (``dagger.start``): a finished run
    folder (or a checkpoint in it) that was driven after training (``drive/report.json``); its
    metrics, its wall time and its MLflow run are read, nothing is copied or moved."""
    folder = start_folder(folder)
    run_state = read_run_state(folder) or {}
    report = folder / "drive" / "report.json"
    run_id = str(run_state.get("mlflow_run_id"))
    metrics = TrackedRun.existing(uri, run_id).client.get_run(run_id).data.metrics
    drive = json.loads(report.read_text())["overall"]
    return Iteration(
        iteration=0,
        train_frames=int(metrics.get("data/train_frames", -1)),
        collected_frames=0,
        beta=1.0,
        autonomy=float(drive["autonomy"]),
        interventions_per_km=float(drive["interventions_per_km"]),
        mlflow_run_id=run_id,
        run_dir=str(folder),
        data_dir=None,
        seconds=float(metrics.get(WALL_TIME_METRIC, float("nan"))),
        metrics={k: float(v) for k, v in metrics.items()},
    )


def iteration_spec(
    plan: DaggerPlan, state: DaggerState, i: int, run_dir: Path, parent_id: str, base: str
) -> IterationSpec:
    """What iteration ``i``'s training run differs in: the aggregated drives of iterations
    1..i, its own run folder, name and tags, and ``dagger.epochs`` after iteration 0."""
    epochs = plan.options.epochs if i > 0 else None
    return IterationSpec(
        iteration=i,
        run_dir=run_dir,
        extra_train=tuple(str(state.data_dir(k)) for k in range(1, i + 1)),
        run_name=dagger_run_names(base, i),
        tags={
            **(plan.config.get("tags") or {}),
            TAG_PARENT_RUN_ID: parent_id,
            TAG_DAGGER_ITERATION: str(i),
        },
        max_epochs=epochs,
    )


def _best_checkpoint(state: DaggerState, i: int) -> Path:
    it = next(it for it in state.iterations if it.iteration == i)
    return Path(it.run_dir) / BEST_CHECKPOINT
