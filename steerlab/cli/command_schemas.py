"""The typed configs of the commands other than ``train``: ``drive``, ``predict``, ``export``,
``inspect``, ``calibrate`` and ``report`` (``conf/<command>.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal

from steerlab.cli.group_schemas import (
    ClosedLoop,
    Crop,
    Dataset,
    NetworkInput,
    Output,
    Tags,
)
from steerlab.schema.annotations import FilePath, NonNegative, Range

#: a node ``debug=smoke`` (``conf/debug/smoke.yaml``, the training command's too) sets where the
#: command reads none of it
Unused = dict[str, Any]


@dataclass
class DriveConfig:
    task_name: str
    ckpt: FilePath
    output: Output
    mlflow: bool
    tags: Tags
    closed_loop: ClosedLoop
    dataset: Unused  # debug=smoke's; the drive reads closed_loop alone
    data: Unused
    trainer: Unused
    callbacks: Unused


@dataclass
class PredictConfig:
    task_name: str
    ckpt: FilePath
    source: FilePath
    calibration: FilePath | None
    crop: Crop | None  # the raw-image crop for this source's size (or the checkpoint's)
    rescale: bool
    fps: float  # > 0, max_frames >= 1, threads >= 1: checked where they are used, first
    max_frames: int | None
    speed_mps: NonNegative | None  # m/s, for a checkpoint that reads the speed
    overlay: bool
    device: str  # cpu | cuda | cuda:N: the command checks it against the machine
    threads: int | None


@dataclass
class ExportConfig:
    task_name: str
    ckpt: FilePath
    formats: list[str]  # the export checks each against its formats
    tolerance_deg: NonNegative


@dataclass
class InspectConfig:
    dataset: Dataset
    data: NetworkInput
    output: Output
    check_images: bool
    histogram: FilePath | None


@dataclass
class CalibrateConfig:
    """``pattern`` and ``square_size`` are typed here; their ranges are
    ``calibrate_from_images``' checks."""

    images: FilePath
    pattern: list[int]
    square_size: float
    out: FilePath
    output: Output


@dataclass
class ReportConfig:
    """``conf/commands/report/report.yaml`` (the report's own config folder)."""

    experiment: str  # the report checks it against conf/experiment/
    budget: str | None
    dataset: str | list[str] | None
    tracking_uri: str
    out: FilePath
    partial: bool
    summary_run: bool
    reference: str | None  # the report checks it against the experiment's rows
    seeds: list[Annotated[int, Range(ge=0)]] | None
    output: Literal["text", "json"]
