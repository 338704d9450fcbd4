"""A trained network's steering over a recording: the streaming step
(``inference.streaming``) over frames of a source (``inference.frame_sources``), the crop and size
rules of ``inference.framing``.

    predictor = Predictor.from_checkpoint("best.ckpt", calibration="camera.yaml")
    for p in predictor.run(open_source("drive.mp4")):
        print(p.index, p.timestamp_s, p.steering_deg)

    result = predict_to_folder(predictor, open_source("frames/", fps=10), "out/")

Frames are used as decoded (no JPEG round trip). ``predict_to_folder`` writes
``predictions.csv`` (``frame,timestamp,steering_deg``), ``overlay.mp4`` (each frame with a
steering wheel, a gauge, the value in degrees and the crop used outlined) and ``steering.png``
(steering over time).
"""

from __future__ import annotations

import csv
import itertools
import logging
import math
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from steerlab.data.calibration import read_calibration_file
from steerlab.data.camera import Crop, Intrinsics
from steerlab.data.canonical import Mount, mount_from_metadata
from steerlab.data.frame_contract import FrameContract
from steerlab.display.plots import plot_steering_over_time
from steerlab.display.video import SteeringOverlayVideo
from steerlab.errors import ConfigError, DataError
from steerlab.files import atomic_path
from steerlab.inference.frame_sources import Frame, FrameSource
from steerlab.inference.framing import plan_framing
from steerlab.inference.streaming import StreamingStep
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import load_steering_checkpoint

log = logging.getLogger("steerlab.predict")

CSV_FILE = "predictions.csv"
OVERLAY_FILE = "overlay.mp4"
PLOT_FILE = "steering.png"
CSV_HEADER = ("frame", "timestamp", "steering_deg")


@dataclass
class Prediction:
    """One frame's result: ``image`` is the frame the network's input was cut from (RGB, at the
    training size when rescaled)."""

    index: int
    timestamp_s: float
    steering_deg: float
    image: np.ndarray


class Predictor:
    """A trained ``SteeringNet`` steering from raw RGB frames of one camera, frame by frame.

    ``contract`` is the checkpoint's ``FrameContract``. ``intrinsics``/``distortion`` describe
    the camera that recorded the frames (``read_calibration``); required when the network uses
    orientation maps. ``crop`` (raw pixels of this camera) gives the contract for this camera
    (``FrameContract.with_crop``); ``rescale`` resizes frames to the training frames' size
    (``inference.framing``). ``framing.contract`` is the contract the frames get.

    ``predictor(rgb)`` -> degrees for the next frame (the LSTM state carried; ``reset()``
    starts a new recording); ``run(frames)`` yields a ``Prediction`` per ``(index,
    timestamp_s, rgb)``. ``model_s`` / ``steps``: the time in the network alone; ``maps``: the
    network's (1, 2, H, W) normalised orientation input (``maps_rad``: radians), None for an
    RGB-only network.
    """

    def __init__(
        self,
        net: SteeringNet,
        contract: FrameContract,
        intrinsics: Intrinsics | None = None,
        distortion: np.ndarray | None = None,
        device: str = "cpu",
        rescale: bool = False,
        calibration_name: str = "<calibration>",
        crop: Crop | None = None,
        mount: Mount | None = None,
        speed_mps: float | None = None,
    ):
        if net.speed_input and speed_mps is None:
            raise ConfigError(
                "speed_mps is required: this checkpoint reads the car's speed (trained with "
                "model.net.speed_input=true) and a recording carries none; give speed_mps=M/S "
                "(one speed for the whole recording)"
            )
        if speed_mps is not None and not (math.isfinite(speed_mps) and speed_mps >= 0):
            raise ConfigError(f"speed_mps={speed_mps} must be a number >= 0 (m/s)", "speed_mps")
        self.speed_mps = None if speed_mps is None else float(speed_mps)
        if net.uses_orientations and intrinsics is None and contract.canonical is None:
            raise ConfigError(
                f"calibration is required: this checkpoint (fusion={net.fusion}) feeds "
                "the camera's orientation maps to the network; give calibration=FILE (a "
                "calibration YAML: fx, fy, cx, cy, width, height[, distortion]; "
                "python -m steerlab.calibrate writes one)"
            )
        self.contract = contract
        self.framing = plan_framing(contract, intrinsics, crop, bool(rescale), calibration_name)
        # frames are used as decoded: no JPEG round trip
        self.stream = StreamingStep(net, self.framing.contract, device)
        if self.framing.camera is not None:
            self.stream.set_camera(self.framing.camera, distortion, mount, calibration_name)
        self.net = self.stream.net
        self.intrinsics, self.distortion = intrinsics, distortion
        self.source_size: tuple[int, int] | None = None  # (width, height) of the checked frames
        self._resize = False

    @classmethod
    def from_checkpoint(
        cls,
        ckpt: str | Path,
        calibration: str | Path | None = None,
        device: str = "cpu",
        rescale: bool = False,
        crop: Crop | None = None,
        speed_mps: float | None = None,
    ) -> Predictor:
        """Load ``ckpt`` (``load_steering_checkpoint``: weights only) and the camera's
        calibration YAML (``None``: no camera, only for networks without orientation maps);
        ``speed_mps``: the car's speed over the recording, for a network that reads it."""
        intrinsics = distortion = mount = None
        has_angles = False
        if calibration not in (None, ""):
            if not Path(calibration).expanduser().is_file():
                raise ConfigError(f"calibration={calibration}: no such calibration file")
            try:
                intrinsics, distortion, extra = read_calibration_file(
                    Path(calibration).expanduser()
                )
                mount, has_angles = mount_from_metadata(extra, f"calibration={calibration}")
            except DataError as exc:
                raise ConfigError(f"calibration: {exc}") from None
        net, contract = load_steering_checkpoint(ckpt, device=device)
        if contract.canonical is not None and intrinsics is not None and not has_angles:
            log.warning(
                "predict: calibration=%s records no mount angles (mount: pitch_deg, yaw_deg, "
                "roll_deg): its frames are warped into the canonical camera as if the camera "
                "were level",
                calibration,
            )
        return cls(
            net,
            contract,
            intrinsics,
            distortion,
            device=device,
            rescale=rescale,
            calibration_name=str(calibration),
            crop=crop,
            mount=mount,
            speed_mps=speed_mps,
        )

    @property
    def maps(self):
        return self.stream.maps

    @property
    def maps_rad(self) -> np.ndarray | None:
        return self.stream.maps_rad

    @property
    def model_s(self) -> float:
        return self.stream.model_s

    @property
    def steps(self) -> int:
        return self.stream.steps

    @property
    def crop_box(self) -> tuple[int, int, int, int] | None:
        """(top, bottom, left, right) of the crop used in the (rescaled) frame, once the frame
        size is known."""
        size = self.framing.resize_to or self.source_size or self.framing.contract.raw_size
        return None if size is None else self.framing.crop_box(*size)

    def reset(self) -> None:
        """Start a new recording: the LSTM from a zero state."""
        self.stream.reset()

    def check_size(self, width: int, height: int, source: str = "<frames>") -> None:
        """Accept frames of this size (``Framing.check_source``) or raise ``ConfigError``."""
        self._resize = self.framing.check_source(width, height, source)
        self.source_size = (width, height)

    def camera_frame(self, rgb: np.ndarray, source: str = "<frames>") -> np.ndarray:
        """``rgb`` at the size the crop is applied to (resized when ``rescale`` asks; checked)."""
        size = (rgb.shape[1], rgb.shape[0])
        if size != self.source_size:
            self.check_size(*size, source=source)
        if self._resize:
            return cv2.resize(rgb, self.framing.resize_to, interpolation=cv2.INTER_AREA)
        return rgb

    def __call__(self, rgb: np.ndarray) -> float:
        speed = self.speed_mps if self.net.speed_input else None
        return self.stream(self.camera_frame(rgb), speed)

    def run(self, frames: Iterable[Frame], source: str = "<frames>") -> Iterator[Prediction]:
        """A ``Prediction`` per ``(index, timestamp_s, rgb)`` of one recording (state reset
        first)."""
        self.reset()
        for index, t, rgb in frames:
            image = self.camera_frame(rgb, source)
            yield Prediction(int(index), float(t), self.stream(image), image)


@dataclass
class PredictResult:
    frames: int
    width: int  # the source's frame size
    height: int
    seconds: float  # decode + prepare + model + writing, all frames
    model_s: float  # the network alone
    files: dict[str, Path]
    timestamps_s: np.ndarray
    steering_deg: np.ndarray

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("nan")

    @property
    def model_fps(self) -> float:
        return self.frames / self.model_s if self.model_s > 0 else float("nan")

    def summary(self) -> str:
        return (
            f"predict: {self.frames} frame{'s' if self.frames != 1 else ''} of "
            f"{self.width}x{self.height} in "
            f"{self.seconds:.1f} s: {self.fps:.0f} frames/s end to end "
            f"(decode+prepare+model+writing), model {self.model_fps:.0f} frames/s"
        )


def _check_outputs(source: FrameSource, out: Path, paths: Iterable[Path]) -> None:
    """Outputs never replace the source nor land among a folder source's images."""
    src = source.path.resolve()
    if source.kind == "images" and out.resolve() == src:
        raise ConfigError(
            f"source={source.path}: the output folder is the source folder; outputs go into the "
            "run folder only (choose another hydra.run.dir)"
        )
    for p in paths:
        if p.resolve() == src:
            raise ConfigError(f"source={source.path}: an output ({p.name}) would replace it")


def predict_to_folder(
    predictor: Predictor,
    source: FrameSource,
    out_dir: str | Path,
    overlay: bool = True,
    plot: bool = True,
) -> PredictResult:
    """Run ``predictor`` over ``source`` and write ``predictions.csv``, ``overlay.mp4`` (when
    ``overlay``) and ``steering.png`` (when ``plot``) into ``out_dir``."""
    out = Path(out_dir)
    files = {"csv": out / CSV_FILE}
    if overlay:
        files["overlay"] = out / OVERLAY_FILE
    if plot:
        files["plot"] = out / PLOT_FILE
    _check_outputs(source, out, files.values())
    start = time.perf_counter()  # decoding the first frame included
    frames = iter(source)
    first = next(frames, None)
    if first is None:
        raise DataError(f"source={source.path}: no frames")
    # a source the predictor refuses leaves no files
    predictor.check_size(first[2].shape[1], first[2].shape[0], str(source.path))
    out.mkdir(parents=True, exist_ok=True)
    stamps: list[float] = []
    values: list[float] = []
    video = None
    model_before = predictor.model_s
    try:
        with atomic_path(files["csv"], "the predictions") as tmp, open(tmp, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(CSV_HEADER)
            for p in predictor.run(itertools.chain([first], frames), str(source.path)):
                if not math.isfinite(p.steering_deg):  # never written as a number
                    raise DataError(
                        f"source={source.path}: frame {p.index}: the network predicted "
                        f"{p.steering_deg} (not a finite angle); nothing was written"
                    )
                writer.writerow([p.index, f"{p.timestamp_s:.6f}", f"{p.steering_deg:.6f}"])
                if overlay:
                    if video is None:
                        h, w = p.image.shape[:2]
                        video = SteeringOverlayVideo(
                            files["overlay"], source.fps, w, h, box=predictor.crop_box
                        )
                    video.add(p.image, p.steering_deg, p.timestamp_s, p.index)
                stamps.append(p.timestamp_s)
                values.append(p.steering_deg)
            if video is not None:  # the video whole before the CSV is renamed into place
                video.close()
                video = None
    finally:
        if video is not None:
            video.abort()
    seconds = time.perf_counter() - start
    t, v = np.asarray(stamps), np.asarray(values)
    if plot:
        plot_steering_over_time(
            t, v, files["plot"], title=f"predicted steering: {source.path.name}"
        )
    return PredictResult(
        frames=len(values),
        width=predictor.source_size[0],
        height=predictor.source_size[1],
        seconds=seconds,
        model_s=predictor.model_s - model_before,
        files=files,
        timestamps_s=t,
        steering_deg=v,
    )
