"""Typed config groups that several commands compose: ``dataset`` (every data set, the
simulator's ``dataset.sim`` included), the network input size (``data.height``/``width``) and
``closed_loop``. See ``steerlab.schema.annotations`` for the annotations and ``steerlab.cli.schema``
for which ranges are declared here and which the library checks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from steerlab.data.cache import INTERPOLATIONS
from steerlab.data.problems import BAD_FRAME_POLICIES
from steerlab.data.readers.livi import IMAGE_SETS
from steerlab.data.readers.udacity import CAMERAS
from steerlab.evaluation.drive_options import ClosedLoopOptions
from steerlab.schema.annotations import AtLeastOne, FilePath, Positive
from steerlab.sim.config import SimConfig
from steerlab.sim.scenario import SCENARIOS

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


#: ``dataset``, told apart by ``dataset.name`` (in the order of ``catalog.datasets.SOURCES``)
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
#: ``closed_loop``: its schema is the library's own options class
ClosedLoop = ClosedLoopOptions


Tags = dict[str, Any]
