"""Typed config groups that several commands compose: ``dataset`` (every data set, the
simulator's ``dataset.sim`` included), the network input size (``data.height``/``width``) and
``closed_loop``. See ``steerlab.cli.typecheck`` for the annotations and ``steerlab.cli.schema``
for which ranges are declared here and which the library checks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal

from steerlab.cli.typecheck import Check, Range
from steerlab.data.cache import INTERPOLATIONS
from steerlab.data.problems import BAD_FRAME_POLICIES
from steerlab.data.readers.livi import IMAGE_SETS
from steerlab.data.readers.udacity import CAMERAS
from steerlab.sim.config import SimConfig
from steerlab.sim.scenario import SCENARIOS

Positive = Annotated[float, Range(gt=0)]
NonNegative = Annotated[float, Range(ge=0)]
AtLeastOne = Annotated[int, Range(ge=1)]
Count = Annotated[int, Range(ge=0)]
#: a file or folder (relative ones are relative to the current folder)
FilePath = str
#: ``output=``: what a command prints
Output = Literal["text", "json"]
Policy = Literal[BAD_FRAME_POLICIES]
Scenario = Literal[tuple(SCENARIOS)]


# --------------------------------------------------------------------------- dataset
@dataclass
class Crop:
    """``dataset.crop``: raw-image rows/cols kept (Python slice bounds, pixels)."""

    top: int | None
    bottom: int | None
    left: int | None
    right: int | None


@dataclass
class SimDataset:
    name: Literal["sim"]
    root: FilePath
    progress: bool
    on_bad_frame: Policy
    crop: Crop
    sim: SimConfig  # the simulator's own field types; its ranges are SimConfig's checks
    extra_train: list[FilePath]


@dataclass
class FolderDataset:
    name: Literal["folder"]
    root: FilePath
    crop: Crop
    split_ratios: list[float]
    split_seed: int
    on_bad_frame: Policy
    progress: bool


@dataclass
class LiviDataset:
    name: Literal["livi"]
    root: FilePath
    images: Literal[tuple(IMAGE_SETS)]
    crop: Crop
    hfov_deg: float
    calibration: FilePath | None
    frame_rate_hz: Positive
    on_bad_frame: Policy
    progress: bool


@dataclass
class PandoraDataset:
    name: Literal["pandora"]
    root: FilePath
    camera: str
    crop: Crop
    calibration: FilePath | None
    on_bad_frame: Policy
    progress: bool


@dataclass
class UdacityDataset:
    name: Literal["udacity"]
    root: FilePath
    cameras: list[Literal[CAMERAS]] | Literal[CAMERAS]
    camera_offset_deg: dict[str, float] | None
    crop: Crop
    hfov_deg: float
    calibration: FilePath | None
    split_ratios: list[float]
    split_seed: int
    on_bad_frame: Policy
    progress: bool


@dataclass
class UdacitySimDataset(UdacityDataset):
    name: Literal["udacity_sim"]
    frame_rate_hz: Positive
    max_gap_s: Positive
    chunk_frames: int | None


#: ``dataset``, told apart by ``dataset.name`` (in the order of ``registry.sources.SOURCES``)
Dataset = (
    SimDataset | FolderDataset | LiviDataset | PandoraDataset | UdacityDataset | UdacitySimDataset
)


# --------------------------------------------------------------------------- data size
@dataclass
class NetworkInput:
    """``data.height``/``data.width``: the network input, pixels."""

    height: AtLeastOne
    width: AtLeastOne


Interpolation = Literal[tuple(INTERPOLATIONS)]


# --------------------------------------------------------------------------- closed loop
@dataclass
class ClosedLoop:
    """``closed_loop``: driving after training (``train``) or of a checkpoint (``drive``).
    Its values are read when the drive starts, after training: so they are all checked here."""

    enabled: bool
    scenarios: Annotated[
        list[Scenario], Check(bool, "a non-empty list of: " + ", ".join(SCENARIOS))
    ]
    episodes: AtLeastOne
    distance_m: Positive
    seed: Count
    max_path_error_m: Positive
    takeover_s: NonNegative
    context: AtLeastOne | None
    baselines: bool
    baseline_cache: FilePath | None  # the baselines' drives kept per road set
    video: Scenario | None
    video_max_frames: Count
    device: str
    workers: AtLeastOne  # processes driving the roads (the report is the same)
    sim: SimConfig  # overrides of the simulator config driven in


Tags = dict[str, Any]
