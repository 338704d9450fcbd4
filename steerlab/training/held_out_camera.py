"""A finished training run tested and driven through a camera it never saw.

The run's own test split (the same roads, the same labels: a sequence's road and the expert's
drive do not depend on the camera) is rendered again through the held-out camera and
predicted by the run's best checkpoint, with the run's frame contract (``camera=native``:
the crop and resize and that camera's orientation maps; ``camera=canonical``: each frame
warped from that camera into the canonical one). The model then drives the run's held-out
roads (its ``closed_loop`` options, ``episodes`` of them per world) through that camera, and
the run's own cameras' drive of the same roads (its ``drive/episodes.csv``) is summed again
over those roads, so the two drives are paired road by road.

Metric names: ``runs.contract.held_out_metric_name`` (``heldout_camera/test/acc@5``,
``heldout_camera/baseline_zero/test/acc@5``, ``heldout_camera/drive/overall/autonomy``,
``heldout_camera/own_camera/drive/overall/autonomy``). They are logged into the training
run's MLflow run, so the report finds them beside the run's own numbers. Files go into
``<run folder>/heldout_camera/``, ``heldout.json`` (the options and every metric) last.

Simulator runs only: a real data set has no second camera to render its roads through.
"""

from __future__ import annotations

import copy
import csv
import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Annotated, Any

import lightning as L
import yaml

from steerlab.errors import DataError
from steerlab.evaluation.camera_leak import camera_leak, leak_metrics
from steerlab.evaluation.closed_loop import rates_of_sums
from steerlab.evaluation.drive_options import ClosedLoopOptions
from steerlab.evaluation.drive_report import drive_metrics
from steerlab.evaluation.driving import run_closed_loop
from steerlab.evaluation.predictions import write_per_sequence_csv, write_predictions_csv
from steerlab.evaluation.split_scores import score_split
from steerlab.files import write_json
from steerlab.runs.checkpoints import load_steering_checkpoint
from steerlab.runs.contract import (
    BEST_CHECKPOINT,
    DRIVE_OVERALL,
    TAG_HELD_OUT_CAMERA,
    drive_metric_name,
    held_out_metric_name,
    sequence_world,
)
from steerlab.runs.resume import read_run_state
from steerlab.runs.tracking import TrackedRun
from steerlab.schema.annotations import AtLeastOne, Check, Range
from steerlab.schema.validation import check_options
from steerlab.training.artifacts import raw_cameras
from steerlab.training.run import data_and_module

#: the folder of a run that holds its held-out camera's files, and the file written last
HELD_OUT_DIR = "heldout_camera"
RESULT_FILE = "heldout.json"

Fov = Annotated[float, Range(ge=20, le=120)]
Shift = Annotated[float, Range(ge=-0.25, le=0.25)]


def _ordered(pair) -> bool:
    return pair[0] <= pair[1]


@dataclass(frozen=True)
class HeldOutCameraOptions:
    """The held-out camera and what is measured through it (the ``heldout`` node of
    ``python -m steerlab.heldout``). The defaults are ``experiment=camera_shift``'s camera:
    outside the recipe's training cameras (50-80 degrees, principal point within 3 %)."""

    #: its horizontal field of view, drawn per sequence (degrees)
    hfov_deg_range: Annotated[tuple[Fov, Fov], Check(_ordered, "low <= high")] = (80.0, 85.0)
    #: its principal point's offset from the image centre: fractions of the width and height
    principal_shift_frac: tuple[Shift, Shift] = (0.08, 0.03)
    #: test the run's test split rendered through it
    test: bool = True
    #: drive the run's held-out roads through it
    drive: bool = True
    #: roads per world driven (the first of the run's own roads); None: all of them
    episodes: AtLeastOne | None = 16

    def __post_init__(self) -> None:
        check_options(self, "heldout")
        object.__setattr__(self, "hfov_deg_range", tuple(self.hfov_deg_range))
        object.__setattr__(self, "principal_shift_frac", tuple(self.principal_shift_frac))

    def sim_overrides(self) -> dict[str, list[float]]:
        """The simulator config's keys that put this camera on the test split and the drive."""
        return {
            "test_hfov_deg_range": list(self.hfov_deg_range),
            "test_principal_shift_frac": list(self.principal_shift_frac),
        }

    def describe(self, episodes: int | None = None) -> str:
        (lo, hi), (du, dv) = self.hfov_deg_range, self.principal_shift_frac
        roads = f", {episodes} roads per world" if episodes else ""
        return f"hfov {lo:g}-{hi:g} deg, principal point shifted ({du:g}, {dv:g}){roads}"


@dataclass(frozen=True)
class TrainedRun:
    """A finished training run, as its folder holds it: the resolved config (its
    ``config.yaml``), the best checkpoint, and the MLflow run it logged to (None when it
    logged to none)."""

    folder: Path
    config: dict[str, Any]
    checkpoint: Path
    mlflow_run_id: str | None
    tracking_uri: str | None

    @property
    def name(self) -> str:
        return f"{self.folder.parent.name}/{self.folder.name}"

    @classmethod
    def from_folder(cls, folder: str | Path, option: str = "run") -> TrainedRun:
        """The run in ``folder``; a ``DataError`` naming ``option`` when it is not a finished
        simulator training run with its best checkpoint."""
        folder = Path(folder).expanduser().resolve()
        state = read_run_state(folder)
        if state is None:
            raise DataError(
                f"{option}={folder}: not a steerlab training run folder (no run_state.json)"
            )
        if state.get("status") != "finished":
            raise DataError(
                f"{option}={folder}: the run is {state.get('status', 'unknown')}, not finished; "
                "evaluate it when it has finished"
            )
        ckpt = folder / BEST_CHECKPOINT
        config = folder / "config.yaml"
        for path, what in ((ckpt, "best checkpoint"), (config, "resolved config")):
            if not path.is_file():
                raise DataError(f"{option}={folder}: the run has no {what} ({path} is missing)")
        cfg = yaml.safe_load(config.read_text())
        dataset = (cfg.get("dataset") if isinstance(cfg, dict) else None) or {}
        if dataset.get("name") != "sim":
            raise DataError(
                f"{option}={folder}: trained on dataset={dataset.get('name')}; a held-out "
                "camera needs the simulator (dataset=sim), which can render the same roads again"
            )
        return cls(folder, cfg, ckpt, state.get("mlflow_run_id"), state.get("tracking_uri"))

    def result(self) -> dict | None:
        """The ``heldout.json`` an earlier evaluation left, or None."""
        path = self.folder / HELD_OUT_DIR / RESULT_FILE
        if not path.is_file():
            return None
        return json.loads(path.read_text())


def held_out_config(run: TrainedRun, opts: HeldOutCameraOptions) -> dict[str, Any]:
    """The run's config with only its test split (and one training and one validation
    sequence, which a data set needs), rendered through the held-out camera: the same test
    roads, another data set folder and cache."""
    cfg = copy.deepcopy(run.config)
    cfg["dataset"]["sim"].update(opts.sim_overrides(), n_train=1, n_val=1, viewpoint_copies=0)
    return cfg


def test_through(run: TrainedRun, opts: HeldOutCameraOptions, out_dir: Path) -> dict[str, float]:
    """The run's best weights on its test split rendered through the held-out camera: the
    model's test metrics, the reference rows', the gap closed (per world too) and the camera
    leak, under the run's own names (``test/acc@5``); the predictions as CSVs in ``out_dir``."""
    cfg = held_out_config(run, opts)
    _, dm, module = data_and_module(cfg, init_weights=run.checkpoint)
    trainer = L.Trainer(
        accelerator="cpu",
        devices=1,
        precision=str(cfg["trainer"]["precision"]),
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    trainer.test(module, datamodule=dm, verbose=False)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items() if k.startswith("test/")}
    items = module.predictions["test"]
    cache = dm.cache
    scores = score_split("test", items, cache)
    if scores is not None:
        metrics |= scores.metrics()
    rows = [(cache.sequences[s].name, f, t, p) for s, f, t, p in items]
    raw = raw_cameras(cache)
    cx = {k: math.nan if v is None else float(v) for k, v in raw["raw_cx"].items()}
    metrics |= leak_metrics(camera_leak(rows, cx, raw["pitch_deg"]))
    write_predictions_csv(rows, out_dir / "predictions_test.csv")
    worlds = {s.name: sequence_world(s.metadata) for s in cache.sequences}
    cameras = {s.name: s.intrinsics for s in cache.sequences}
    write_per_sequence_csv(
        rows, cameras, out_dir / "per_sequence_test.csv", scenarios=worlds, raw=raw
    )
    return metrics


def drive_through(
    run: TrainedRun, opts: HeldOutCameraOptions, out_dir: Path
) -> tuple[dict[str, float], dict[str, float], int]:
    """The run's best weights driving its roads through the held-out camera (the run's
    ``closed_loop`` options, ``opts.episodes`` roads per world): its drive metrics, the run's
    own cameras' metrics on the same roads (from its ``drive/episodes.csv``; empty when the
    run did not drive), and the roads per world."""
    net, contract = load_steering_checkpoint(run.checkpoint)
    cl = ClosedLoopOptions.from_node(dict(run.config["closed_loop"]))
    episodes = min(opts.episodes or cl.episodes, cl.episodes)
    cl = replace(cl, enabled=True, episodes=episodes, sim={**cl.sim, **opts.sim_overrides()})
    report = run_closed_loop(net, contract, cl, out_dir / "drive", run.folder.name)
    own = own_camera_drive(run.folder / "drive" / "episodes.csv", episodes, cl.scenarios)
    return drive_metrics(report), own, episodes


def own_camera_drive(episodes_csv: Path, episodes: int, scenarios) -> dict[str, float]:
    """The model's autonomy and interventions/km (``closed_loop.rates_of_sums``, as the drive
    report sums them) over the first ``episodes`` roads of each scenario of a run's own drive
    (its ``episodes.csv``), per scenario and overall; empty when the file is missing."""
    if not episodes_csv.is_file():
        return {}
    with episodes_csv.open(newline="") as f:
        rows = list(csv.DictReader(f))
    reference = {"expert", "zero"}
    mine = [r for r in rows if r["policy"] not in reference and int(r["episode"]) < episodes]
    out: dict[str, float] = {}
    for scenario in [*scenarios, DRIVE_OVERALL]:
        here = [r for r in mine if scenario in (DRIVE_OVERALL, r["scenario"])]
        if not here:
            continue
        sums = [sum(float(r[k]) for r in here) for k in ("interventions", "elapsed_s", "km")]
        per_km, autonomy = rates_of_sums(*sums)
        out[drive_metric_name("autonomy", scenario)] = float(autonomy)
        out[drive_metric_name("interventions_per_km", scenario)] = float(per_km)
    return out


def evaluate_held_out_camera(
    run: TrainedRun, opts: HeldOutCameraOptions, log_mlflow: bool = True
) -> dict[str, float]:
    """Test (``opts.test``) and drive (``opts.drive``) ``run`` through the held-out camera;
    every metric under its held-out name, logged into the run's MLflow run (``log_mlflow``,
    when it has one) and written to ``<run folder>/heldout_camera/heldout.json``."""
    out_dir = run.folder / HELD_OUT_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics: dict[str, float] = {}
    episodes = None
    if opts.test:
        test = test_through(run, opts, out_dir)
        metrics |= {held_out_metric_name(k): v for k, v in test.items()}
    if opts.drive:
        drive, own, episodes = drive_through(run, opts, out_dir)
        metrics |= {held_out_metric_name(k): v for k, v in drive.items()}
        metrics |= {held_out_metric_name(k, own_camera=True): v for k, v in own.items()}
    metrics = {k: v for k, v in metrics.items() if math.isfinite(v)}
    if log_mlflow and run.mlflow_run_id:
        tracked = TrackedRun.existing(run.tracking_uri, run.mlflow_run_id)
        tracked.log_metrics(metrics)
        tracked.set_tags({TAG_HELD_OUT_CAMERA: opts.describe(episodes)})
        for path in sorted(out_dir.glob("*.csv")) + sorted((out_dir / "drive").glob("*")):
            if path.is_file():
                tracked.log_artifact(path, HELD_OUT_DIR)
    write_json(
        out_dir / RESULT_FILE,
        {"options": asdict(opts), "episodes": episodes, "metrics": metrics},
        "the held-out camera's results",
    )
    return metrics
