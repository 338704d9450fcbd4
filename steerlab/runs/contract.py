"""The run contract: every name that one steerlab module writes and another reads (a light
module: no Lightning, no torch, no OmegaConf: configs come as mappings).

* run names: ``<dataset>-<loss>-<fusion>-s<seed>`` (``run_name``), what MLflow shows for a
  training run and what ``steerlab.report`` expects of a grid's runs;
* tags: the grid tags that place a run in an experiment's grid (``GRID_TAGS``, ``run_tags``)
  and the other tags shared between commands (``TAG_*``);
* the run's config: the keys its MLflow params leave out (``NOT_LOGGED``, ``logged_params``);
* metric names: how a steerlab metric is stored in MLflow (``mlflow_metric_name``: MLflow
  metric names may not contain '@', so ``val/acc@5`` is stored as ``val/acc_at_5``), the
  open-loop names of a split, per world and of its reference rows (``split_metric_name``:
  ``test/highway/acc@5``, ``baseline_zero/test/acc@5``, ``baseline_ceiling/test/mae``; the
  share of the gap, ``gap_metric_name``), and the closed-loop metric names
  (``drive_metric_name`` / ``parse_drive_metric_name``, the intervals'
  ``drive_interval_names``), and a run's metrics through a held-out camera
  (``held_out_metric_name``: ``heldout_camera/test/acc@5``);
* the experiment kind tag (``TAG_EXPERIMENT_KIND``) and the logged model's name;
* checkpoint files of a training run (``CHECKPOINT_DIR``, ``LAST_CHECKPOINT``,
  ``BEST_CHECKPOINT``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple


def mlflow_metric_name(name: str) -> str:
    """The name under which steerlab stores a metric in MLflow (``acc@5`` -> ``acc_at_5``)."""
    return re.sub(r"[^A-Za-z0-9_/. :-]", "_", name.replace("@", "_at_"))


# --------------------------------------------------------------------------- run names
def run_name(dataset: str, loss: str, fusion: str, seed: Any) -> str:
    """The name of a training run: ``<dataset>-<loss>-<fusion>-s<seed>``
    (``run_name("sim", "steeringloss2", "none", 0)`` -> ``sim-steeringloss2-none-s0``)."""
    return f"{dataset}-{loss}-{fusion}-s{seed}"


def config_run_name(config: Mapping[str, Any], dataset: str) -> str:
    """A training config's run name: its ``run_name`` if set, else ``run_name(...)`` of its
    ``loss.name``, ``fusion.at`` and ``seed``."""
    return config.get("run_name") or run_name(
        dataset, config["loss"]["name"], config["fusion"]["at"], config["seed"]
    )


def drive_run_name(train_folder: str | Path) -> str:
    """``drive-<name of the training run folder>``: the MLflow run of ``steerlab.drive``."""
    return f"drive-{Path(train_folder).name}"


# --------------------------------------------------------------------------- tags
#: the tags that place a training run in an experiment's grid (``steerlab.report``)
GRID_TAGS = ("dataset", "loss", "fusion", "camera", "seed", "variant", "budget", "experiment")
TAG_RUN_NAME = "run_name"  # a failed sweep job's run name (``steerlab.runs.sweeps``)
TAG_DATASET_ROOT = "dataset_root"
TAG_PRECISION = "precision"  # the numeric precision the run trained in (``trainer.precision``)
TAG_OUTPUT_DIR = "output_dir"  # the run folder: how ``steerlab.drive`` finds a checkpoint's run
TAG_BEST_CHECKPOINT = "best_checkpoint"  # path of the best checkpoint (``-`` if none)
TAG_BEST_EPOCH = "best_epoch"  # its epoch index (0-based, as in the checkpoint)
TAG_BEST_SCORE = "best_score"  # its value of the monitored metric
TAG_BEST_MONITOR = "best_monitor"  # the monitored metric (``val/acc@5``)
TAG_ERROR = "error"  # why a run failed (``steerlab.runs.sweeps``)
TAG_COMMAND = "command"  # the command of a run logged outside Lightning (``drive``)
TAG_CHECKPOINT = "checkpoint"  # the checkpoint a ``drive`` run drove
TAG_TRAIN_RUN_ID = "train_run_id"  # the training run that wrote that checkpoint
#: the hash of the config keys that decide a run's results (``steerlab.runs.fingerprints``)
TAG_CONFIG_FINGERPRINT = "config_fingerprint"
#: the tags a ``drive`` run copies from the training run of its checkpoint
INHERITED_TAGS = ("loss", "fusion", "camera", "seed", "experiment", "budget", "variant")
#: a value for a tag that has none (a run outside a Hydra group, no best checkpoint)
NO_VALUE = "-"
#: MLflow 3's experiment tag that decides the UI's view of an experiment; every experiment
#: steerlab creates is marked as model training, so the UI opens on its runs (not on the GenAI
#: tracing overview)
TAG_EXPERIMENT_KIND = "mlflow.experimentKind"
EXPERIMENT_KIND = "custom_model_development"
#: the logged MLflow model of a training run (``steerlab.training.logged_model``): its name,
#: and the run tag holding its model id
LOGGED_MODEL_NAME = "steering_model"
TAG_LOGGED_MODEL_ID = "logged_model_id"


#: the Hydra config groups whose chosen option is a grid tag of the same name
CHOICE_TAGS = ("budget", "experiment")


def select(config: Mapping[str, Any], key: str, default: Any = None) -> Any:
    """The value at the dotted ``key`` of a config (a mapping of mappings), or ``default`` when
    a part of the key is missing (a value that is null stays None)."""
    node: Any = config
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return default
        node = node[part]
    return node


def run_tags(
    config: Mapping[str, Any], dataset: str, dataset_root: Any, choices: Mapping[str, str]
) -> dict[str, object]:
    """The MLflow tags of a training run of ``cfg``: the grid tags (``GRID_TAGS``; ``variant``
    is ``variant.name``, ``-`` for a config without one; ``camera`` is ``camera.mode``;
    ``budget`` and ``experiment`` from ``choices``, the options chosen in the Hydra run), where
    its data came from, its precision and its run folder."""
    return {
        "dataset": dataset,
        TAG_DATASET_ROOT: str(dataset_root),
        "loss": config["loss"]["name"],
        "fusion": config["fusion"]["at"],
        "camera": select(config, "camera.mode", default="native"),
        "seed": config["seed"],
        "variant": select(config, "variant.name", default=NO_VALUE),
        **{group: choices.get(group, NO_VALUE) for group in CHOICE_TAGS},
        TAG_PRECISION: config["trainer"]["precision"],
        TAG_OUTPUT_DIR: str(config["paths"]["output_dir"]),
    }


# --------------------------------------------------------------------------- params
#: config keys a training run does not log as params (a resumed run logs the same params
#: into the same run, and MLflow refuses a changed value)
NOT_LOGGED = ("resume",)


def logged_params(config: Mapping[str, Any]) -> dict[str, Any]:
    """A run's MLflow params: its resolved ``config`` less ``NOT_LOGGED``."""
    return {k: v for k, v in config.items() if k not in NOT_LOGGED}


# --------------------------------------------------------------------------- checkpoints
CHECKPOINT_DIR = "checkpoints"  # in the run folder
#: the last finished epoch (what ``resume`` continues from), rewritten at every epoch's end
LAST_CHECKPOINT = Path(CHECKPOINT_DIR) / "last.ckpt"
#: the best epoch by the monitored metric (``val/acc@5``), replaced at each improvement; the
#: weights the run is validated, tested and driven with
BEST_CHECKPOINT = Path(CHECKPOINT_DIR) / "best.ckpt"


# --------------------------------------------------------------------------- split metrics
#: the open-loop reference rows, scored on the same labelled frames as the model (its metric
#: names under ``baseline_<reference>/``): ``zero`` always steers 0 deg (the all-zeros
#: baseline); ``ceiling`` is the expert's noise-free command (``expert_deg``) against the label
#: (that command plus the driver's slow noise): what a model that reads the state exactly
#: scores. It is a reference, not a strict bound: the noise steers the car, so a model could
#: read some of it from the frames before and score above it (a gap closed above 1)
ZERO_REFERENCE = "zero"
CEILING_REFERENCE = "ceiling"
OPEN_LOOP_REFERENCES = (ZERO_REFERENCE, CEILING_REFERENCE)
REFERENCE_PREFIX = "baseline"
#: the name of each reference row, in the training output's results table and the report
REFERENCE_LABELS = {ZERO_REFERENCE: "all-zeros baseline", CEILING_REFERENCE: "expert ceiling"}
#: the share of the zero-to-ceiling gap a model closes (``gap_metric_name``), of these metrics
GAP_PREFIX = "gap_closed"
GAP_METRICS = ("acc@5", "mae")
#: where a sequence's metadata (the folder format: its calibration file's other keys) names
#: the world it was recorded in: the simulator's ``sim: {scenario: ...}``
#: (``steerlab.sim.generate`` writes it)
WORLD_METADATA = ("sim", "scenario")


def split_metric_name(
    metric: str, split: str = "test", world: str | None = None, reference: str | None = None
) -> str:
    """The name of an open-loop metric of a split (as logged; ``mlflow_metric_name`` gives its
    MLflow form), in the style of ``drive_metric_name``:

    * the model: ``<split>/<metric>`` (``test/acc@5``), in one world
      ``<split>/<world>/<metric>`` (``test/highway/acc@5``);
    * a reference row (``OPEN_LOOP_REFERENCES``) on the same frames:
      ``baseline_<reference>/<split>[/<world>]/<metric>`` (``baseline_zero/test/acc@5``,
      ``baseline_ceiling/test/rural/mae``).
    """
    name = f"{split}/{metric}" if world is None else f"{split}/{world}/{metric}"
    return name if reference is None else f"{REFERENCE_PREFIX}_{reference}/{name}"


def gap_metric_name(metric: str, split: str = "test", world: str | None = None) -> str:
    """The share of the zero-to-ceiling gap the model closes on ``metric``:
    ``gap_closed/<split>[/<world>]/<metric>`` (``gap_closed/test/acc@5``)."""
    return f"{GAP_PREFIX}/{split_metric_name(metric, split, world)}"


#: how much the camera leaks into the steering (``evaluation.camera_leak``), split metrics of
#: the model (``split_metric_name``: ``test/bias_corr_cx``): the Pearson correlation over a
#: split's sequences of each sequence's bias (mean of prediction - label, degrees) with its raw
#: camera's ``cx`` and its mount's pitch, and the mean |bias| (degrees)
CAMERA_LEAK_METRICS = ("bias_corr_cx", "bias_corr_pitch", "bias_abs_mean_deg")


def sequence_world(metadata: Mapping | None) -> str | None:
    """The world a sequence's ``metadata`` names (``WORLD_METADATA``), or None."""
    value: Any = metadata
    for key in WORLD_METADATA:
        value = value.get(key) if isinstance(value, Mapping) else None
    return None if value in (None, "") else str(value)


# --------------------------------------------------------------------------- drive metrics
DRIVE_PREFIX = "drive"
#: the "scenario" of the metrics over all driven episodes
DRIVE_OVERALL = "overall"
#: the policy name of the model itself (its metrics carry no policy part)
MODEL_POLICY = "model"
#: the reference policies driven on the same roads (``steerlab.evaluation.closed_loop``)
BASELINE_POLICIES = ("expert", "zero")


class DriveMetric(NamedTuple):
    """A closed-loop metric name taken apart: who drove, where, which metric."""

    policy: str  # ``model`` or a baseline (``expert``, ``zero``)
    scenario: str  # a scenario name or ``overall``
    metric: str  # a key of ``closed_loop.METRIC_KEYS`` (``autonomy``, ``km``, ...)


def drive_metric_name(
    metric: str, scenario: str = DRIVE_OVERALL, policy: str = MODEL_POLICY
) -> str:
    """The name of a closed-loop metric (as logged, and as stored in MLflow):

    * the model: ``drive/<scenario>/<metric>``, e.g. ``drive/highway/autonomy``, and over all
      scenarios ``drive/overall/<metric>``;
    * a baseline policy: ``drive/<policy>/<scenario>/<metric>``, e.g.
      ``drive/expert/overall/autonomy``, ``drive/zero/rural/km``.
    """
    if policy == MODEL_POLICY:
        return f"{DRIVE_PREFIX}/{scenario}/{metric}"
    return f"{DRIVE_PREFIX}/{policy}/{scenario}/{metric}"


def parse_drive_metric_name(name: str) -> DriveMetric | None:
    """``drive_metric_name`` taken apart (``drive/expert/overall/km`` ->
    ``DriveMetric("expert", "overall", "km")``, ``drive/highway/autonomy`` ->
    ``DriveMetric("model", "highway", "autonomy")``); None for a name that is not a closed-loop
    metric. The MLflow form of a drive metric is the same name."""
    parts = str(name).split("/")
    if parts[0] != DRIVE_PREFIX or not all(parts[1:]):
        return None
    if len(parts) == 3:
        return DriveMetric(MODEL_POLICY, parts[1], parts[2])
    if len(parts) == 4 and parts[1] != MODEL_POLICY:
        return DriveMetric(parts[1], parts[2], parts[3])
    return None


#: the closed-loop metrics the drive report gives a 95 % interval, bootstrapped over roads
#: (``steerlab.evaluation.drive_intervals``)
DRIVE_INTERVAL_METRICS = ("autonomy", "interventions_per_km")
#: the bounds of an interval, as the suffixes of its MLflow names
DRIVE_INTERVAL_BOUNDS = ("lo", "hi")


def drive_interval_key(metric: str) -> str:
    """The drive report's key of ``metric``'s 95 % interval ``[lo, hi]`` (in the metric's own
    units): ``autonomy`` -> ``autonomy_ci95``."""
    return f"{metric}_ci95"


def drive_interval_names(
    metric: str, scenario: str = DRIVE_OVERALL, policy: str = MODEL_POLICY
) -> tuple[str, str]:
    """The metric names of the interval's bounds (``drive_metric_name`` of
    ``<metric>_ci95_lo`` and ``_hi``): ``drive/rural/autonomy_ci95_lo``,
    ``drive/rural/autonomy_ci95_hi``; ``drive/zero/overall/interventions_per_km_ci95_lo``."""
    key = drive_interval_key(metric)
    lo, hi = (drive_metric_name(f"{key}_{b}", scenario, policy) for b in DRIVE_INTERVAL_BOUNDS)
    return lo, hi


# --------------------------------------------------------------------------- cost
#: a training run's wall time (seconds): data, fit, test, artifacts and the closed-loop drive
WALL_TIME_METRIC = "time/wall_s"
#: the part of it that made the data ready (generating the simulator's data set, if this run
#: was the first to need it; building the frame cache)
DATA_TIME_METRIC = "time/data_s"
#: a DAgger iteration's wall time since its DAgger run began (seconds; iteration 0 included)
DAGGER_WALL_TIME_METRIC = "time/dagger_wall_s"


# --------------------------------------------------------------------------- DAgger
#: MLflow's own tag of a child run: the UI shows the run under that parent run
TAG_PARENT_RUN_ID = "mlflow.parentRunId"
TAG_DAGGER_ITERATION = "dagger_iteration"  # a DAgger iteration's training run: its index
DAGGER_PREFIX = "dagger"
#: the learning curve the parent run of ``steerlab.dagger`` holds (one step per iteration)
DAGGER_CURVE = ("train_frames", "autonomy", "interventions_per_km", "collected_frames")


def dagger_metric_name(metric: str) -> str:
    """A DAgger parent run's learning-curve metric: ``dagger/<metric>`` (step = iteration)."""
    return f"{DAGGER_PREFIX}/{metric}"


def dagger_run_names(base: str, iteration: int | None = None) -> str:
    """``dagger-<base>``: the parent run; ``<base>-dagger<i>``: iteration ``i``'s training run
    (``base`` is the training run name, ``run_name``)."""
    return f"{DAGGER_PREFIX}-{base}" if iteration is None else f"{base}-{DAGGER_PREFIX}{iteration}"


# --------------------------------------------------------------------------- held-out camera
#: the prefix of a training run's metrics through a camera it never saw (``steerlab.heldout``):
#: its test split rendered through that camera and its drive through it
HELD_OUT_PREFIX = "heldout_camera"
#: the part of a held-out name for the run's own cameras driven on the same roads (the paired
#: reference of the held-out drive)
OWN_CAMERA = "own_camera"
#: the tag of a training run evaluated through a held-out camera: which camera, how many roads
TAG_HELD_OUT_CAMERA = "heldout_camera"


def held_out_metric_name(name: str, own_camera: bool = False) -> str:
    """A run's metric ``name`` (``test/acc@5``, ``drive/overall/autonomy``) measured through the
    held-out camera: ``heldout_camera/test/acc@5``; ``own_camera``: the same metric through the
    run's own cameras on the held-out drive's roads,
    ``heldout_camera/own_camera/drive/overall/autonomy``."""
    return f"{HELD_OUT_PREFIX}/{OWN_CAMERA}/{name}" if own_camera else f"{HELD_OUT_PREFIX}/{name}"
