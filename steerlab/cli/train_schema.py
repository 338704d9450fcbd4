"""The typed training config (``conf/train.yaml`` and its groups): ``TrainConfig``; DAgger's
(``DaggerConfig``) and the held-out camera's evaluation of a trained run (``HeldOutConfig``).

Ranges are declared for values the library reads late or not at all (the optimiser and the
schedule at the first training step, Lightning's trainer options after the data is prepared)
and for the numbers a search may sweep (the data module's, the network's, the losses'): a
search space is checked against them before its study opens (``steerlab.cli.search_check``).
The classes check those again when they are built (for callers without the schema: a
notebook). The simulator config's ranges stay ``SimConfig``'s (its message names the key
through ``steerlab.errors.config_scope``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from lightning.pytorch.accelerators import AcceleratorRegistry
from lightning.pytorch.strategies import StrategyRegistry

from steerlab.cli.group_schemas import (
    ClosedLoop,
    Dataset,
    Interpolation,
    NetworkInput,
    Tags,
)
from steerlab.compat.internals import lightning_precisions
from steerlab.data.camera import ORIENTATION_NORMS
from steerlab.data.canonical import CAMERA_MODES
from steerlab.imitation.options import DaggerOptions
from steerlab.models.pilotnet import ACTIVATIONS, FUSIONS, INITS
from steerlab.models.steering_net import FEATURE_NORMS
from steerlab.schema.annotations import (
    AtLeastOne,
    Check,
    Count,
    FilePath,
    NonNegative,
    OpenNode,
    Positive,
    Range,
    TargetNode,
)
from steerlab.training.held_out_camera import HeldOutCameraOptions
from steerlab.training.units import UNITS

#: Lightning's precisions (``32-true``, ``bf16-mixed``, ``16``, ...) and ``auto``
#: (``steerlab.training.compute``), as text (``trainer.precision=16`` arrives as a number)
PRECISIONS = ("auto", *lightning_precisions())
Precision = Annotated[
    int | str, Check(lambda v: str(v) in PRECISIONS, "one of: " + ", ".join(PRECISIONS))
]
Accelerator = Literal[("auto", "gpu", *sorted(AcceleratorRegistry.available_accelerators()))]
Strategy = Literal[("auto", *StrategyRegistry.available_strategies())]


def _devices(value: Any) -> bool:
    """Lightning's ``devices``: a count (-1: all), ``auto``, or device indices (a list, or a
    string like ``"0,1"``)."""
    if isinstance(value, int):
        return value >= -1 and value != 0
    if isinstance(value, str):
        return (
            value == "auto" or re.fullmatch(r"-1|\d+|(\s*\d+\s*,)+\s*(\d+\s*)?", value) is not None
        )
    return isinstance(value, list) and all(isinstance(v, int) and v >= 0 for v in value)


Devices = Annotated[
    int | str | list[int],
    Check(_devices, "a number of devices (-1: all), auto, or device indices like [0, 1]"),
]
Unit = Literal[UNITS]
#: a registered model's name (``register_as``): MLflow's registry takes any text, and a name
#: with '/' or ':' could not be written in a ``models:/NAME/VERSION`` URI
RegisteredModelName = Annotated[
    str,
    Check(
        lambda v: re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.\- ]*", v) is not None,
        "a registered model name (letters, digits, '_', '-', '.', spaces; not '/' or ':')",
    ),
]


# --------------------------------------------------------------------------- data
@dataclass
class Augment:
    flip_prob: Annotated[float, Range(ge=0, le=1)]  # as ClipAugment's check
    brightness: Annotated[float, Range(ge=0, lt=1)]


@dataclass
class Sampling:
    balanced: bool
    bin_deg: Positive  # as ClipSampling's checks
    power: NonNegative


@dataclass
class Data(NetworkInput):
    seq_len: AtLeastOne  # as SteeringDataModule's checks
    clip_stride: AtLeastOne | None
    clip_jitter: bool
    batch_size: AtLeastOne
    num_workers: Count
    interpolation: Interpolation
    eval_context: AtLeastOne | None
    eval_chunk: AtLeastOne
    augment: Augment
    sampling: Sampling


@dataclass
class Compute:
    channels_last: bool
    threads: AtLeastOne | None  # as training.compute.set_threads' check
    keep_freed_memory: bool


@dataclass
class Fusion:
    at: Literal[FUSIONS]
    norm: Literal[ORIENTATION_NORMS]


FinitePositive = Annotated[float, Check(lambda v: math.isfinite(v) and v > 0, "a number > 0")]
Finite = Annotated[float, Check(math.isfinite, "a finite number")]


@dataclass
class Camera:
    """``camera`` (``conf/camera/``): the camera's own frames, or every frame warped into one
    pinhole (network pixels; ``steerlab.data.canonical.CanonicalCamera``)."""

    mode: Literal[CAMERA_MODES]
    fx: FinitePositive | None
    fy: FinitePositive | None
    cx: Finite | None
    cy: Finite | None


# --------------------------------------------------------------------------- model and loss
@dataclass
class Net:
    """``model.net``: ``SteeringNet``'s options (the ranges as its checks)."""

    batch_norm: bool
    activation: Literal[tuple(ACTIVATIONS)]
    fc_dim: Count | None
    dropout: Annotated[float, Range(ge=0, lt=1)]
    init: Literal[INITS]
    lstm_hidden: AtLeastOne
    lstm_layers: AtLeastOne
    output_scale_deg: Positive
    feature_norm: Literal[FEATURE_NORMS]
    speed_input: bool


@dataclass
class Optimizer:
    lr: Positive
    weight_decay: NonNegative


@dataclass
class Scheduler:
    warmup_steps: Count
    gamma: Positive
    every_frames: AtLeastOne | None
    min_lr: NonNegative


@dataclass
class Model:
    net: Net
    optimizer: Optimizer
    scheduler: Scheduler


@dataclass
class MAELoss:
    name: Literal["mae"]
    unit: Unit


@dataclass
class MSELoss:
    name: Literal["mse"]
    unit: Unit


@dataclass
class SteeringLoss:
    """Its weights' ranges are ``training.losses``' checks, as for ``SteeringLoss2``."""

    name: Literal["steeringloss"]
    alpha: NonNegative
    gamma: NonNegative
    delta: NonNegative
    unit: Unit


@dataclass
class SteeringLoss2:
    name: Literal["steeringloss2"]
    alpha: NonNegative
    gamma: NonNegative
    beta: Positive  # the smooth L1 quadratic zone
    unit: Unit


#: ``loss``, told apart by ``loss.name`` (in the order of ``training.losses.LOSSES``)
Loss = MAELoss | MSELoss | SteeringLoss | SteeringLoss2


# --------------------------------------------------------------------------- Lightning
@dataclass
class Trainer(TargetNode):
    """``trainer``: the Lightning ``Trainer`` options of ``conf/trainer/``."""

    default_root_dir: FilePath | None
    min_epochs: Count | None
    max_epochs: Annotated[int, Range(ge=-1)] | None  # -1: until stopped
    accelerator: Accelerator
    devices: Devices
    num_nodes: AtLeastOne
    strategy: Strategy
    sync_batchnorm: bool
    use_distributed_sampler: bool
    precision: Precision
    gradient_clip_val: NonNegative | None
    check_val_every_n_epoch: AtLeastOne | None
    log_every_n_steps: Count
    deterministic: bool | Literal["warn"] | None
    enable_model_summary: bool
    profiler: Literal["simple", "advanced", "pytorch", "xla"] | None
    num_sanity_val_steps: Annotated[int, Range(ge=-1)]


@dataclass
class MLflowLogger(TargetNode):
    experiment_name: str
    tracking_uri: str | None
    artifact_location: FilePath | None
    run_name: str | None
    tags: Tags
    log_model: bool | Literal["all"]


@dataclass
class CSVLogger(TargetNode):
    save_dir: FilePath
    name: str | None


@dataclass
class Loggers(OpenNode):
    mlflow: MLflowLogger
    csv: CSVLogger


@dataclass
class BestCheckpoint(TargetNode):
    dirpath: FilePath
    monitor: str
    mode: Literal["min", "max"]


@dataclass
class LastCheckpoint(TargetNode):
    dirpath: FilePath


@dataclass
class LearningRateMonitor(TargetNode):
    logging_interval: Literal["step", "epoch"] | None


@dataclass
class ProgressBar(TargetNode):
    refresh_rate: Count


@dataclass
class WeightAveraging(TargetNode):
    decay: Annotated[float, Range(gt=0, lt=1)] | None


@dataclass
class Callbacks(OpenNode):
    """``callbacks`` (``conf/callbacks/default.yaml``: ``training.callbacks``, Lightning's); more
    may be added (``+callbacks.NAME={_target_: ...}``): every entry is instantiated."""

    model_checkpoint: BestCheckpoint
    last_checkpoint: LastCheckpoint
    weight_averaging: WeightAveraging
    lr_monitor: LearningRateMonitor
    progress_bar: ProgressBar


@dataclass
class Variant:
    """``variant`` (``conf/variant/``): which step of the drive ablation the run is."""

    name: str


# --------------------------------------------------------------------------- the whole
@dataclass
class TrainConfig:
    task_name: str
    seed: Annotated[int, Range(ge=0, le=2**32 - 1)]  # Lightning's seed range
    run_name: str | None
    tags: Tags
    dataset: Dataset
    data: Data
    compute: Compute
    fusion: Fusion
    camera: Camera
    loss: Loss
    model: Model
    trainer: Trainer
    logger: Loggers
    callbacks: Callbacks
    closed_loop: ClosedLoop
    variant: Variant
    resume: bool | FilePath
    reuse: bool
    test: bool
    optimized_metric: str
    log_model: bool
    register_as: RegisteredModelName | None


@dataclass
class DaggerConfig(TrainConfig):
    """``conf/dagger.yaml``: the training config, ``output`` and the ``dagger:`` node (whose
    schema is the library's own ``DaggerOptions``)."""

    output: Literal["text", "json"]
    dagger: DaggerOptions


@dataclass
class HeldOutConfig:
    """``conf/heldout.yaml``: a finished run through a held-out camera (the ``heldout:`` node's
    schema is the library's own ``HeldOutCameraOptions``)."""

    task_name: str
    run: FilePath  # a run folder or a glob: the command checks what it finds
    heldout: HeldOutCameraOptions
    redo: bool
    mlflow: bool
