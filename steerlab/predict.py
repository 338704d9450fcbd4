"""``python -m steerlab.predict ckpt=PATH source=VIDEO_OR_FOLDER calibration=FILE``: a trained
network's steering over a recording.

The streaming model (``SteeringNet.step``, the LSTM state carried from frame to frame) runs
over every frame of a video (anything OpenCV reads: MP4, AVI, ...) or of a folder of images.
Each frame is prepared as the frame cache prepares training frames (the checkpoint's crop,
resize and interpolation, ``steerlab.data.cache.crop_resize_bgr``), as decoded: no JPEG round
trip. A network fed orientation maps gets the maps of the calibrated camera
(``network_orientation_maps``: the undistorted ray of each network pixel when the calibration
has distortion coefficients). Frames must have the calibration's size; ``rescale=True``
resizes them to it first (``cv2.INTER_AREA``, same aspect ratio required), since the crop is
in the calibration's raw pixels.

Plain Python (the command only wires it)::

    predictor = Predictor.from_checkpoint("last.ckpt", calibration="camera.yaml")
    for p in predictor.run(open_source("drive.mp4")):
        print(p.index, p.timestamp_s, p.steering_deg)

    result = predict_to_folder(predictor, open_source("frames/", fps=10), "out/")

Frame sources yield ``(index, timestamp_s, rgb)`` (``rgb``: (H, W, 3) uint8):
``iter_video`` (timestamps from ``CAP_PROP_POS_MSEC``, else index / fps) and
``iter_image_folder`` (``.jpg``/``.jpeg``/``.png`` in numeric-aware name order, ``frame_9``
before ``frame_10``; timestamps index / ``fps``).

Outputs (``predict_to_folder``): ``predictions.csv`` (``frame,timestamp,steering_deg``),
``overlay.mp4`` (each frame with a steering wheel, a gauge and the value in degrees) and
``steering.png`` (steering over time).
"""

from __future__ import annotations

import csv
import logging
import re
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from steerlab.cli.conf_dir import CONF_DIR
from steerlab.errors import ConfigError, DataError

log = logging.getLogger("steerlab.predict")

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
#: Largest relative difference of width/height accepted when ``rescale`` resizes frames.
ASPECT_TOLERANCE = 0.01
CSV_FILE = "predictions.csv"
OVERLAY_FILE = "overlay.mp4"
PLOT_FILE = "steering.png"
CSV_HEADER = ("frame", "timestamp", "steering_deg")

Frame = tuple[int, float, np.ndarray]


# ---------------------------------------------------------------------- frame sources
def natural_name_key(name: str) -> tuple:
    """Sort key of file names with their digit runs compared as numbers (``img_9.png`` before
    ``img_10.png``), case-insensitive."""
    parts = re.split(r"(\d+)", name.lower())
    return tuple(int(p) if i % 2 else p for i, p in enumerate(parts))


def image_files(folder: str | Path) -> list[Path]:
    """The ``.jpg``/``.jpeg``/``.png`` files directly in ``folder`` (hidden ones skipped), in
    numeric-aware name order."""
    files = [
        p
        for p in Path(folder).iterdir()
        if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")
    ]
    return sorted(files, key=lambda p: natural_name_key(p.name))


def iter_image_folder(
    folder: str | Path, fps: float = 10.0, max_frames: int | None = None
) -> Iterator[Frame]:
    """``(index, index / fps, rgb)`` for the images of ``folder`` (``image_files`` order).

    Raises ``DataError`` naming the file for an image OpenCV cannot decode or one whose size
    differs from the first image's, ``ConfigError`` for a folder without images."""
    folder = Path(folder)
    files = image_files(folder)
    if not files:
        raise ConfigError(f"source={folder}: no {'/'.join(IMAGE_SUFFIXES)} images in this folder")
    if max_frames is not None:
        files = files[: int(max_frames)]
    first: tuple[Path, tuple[int, int]] | None = None
    for i, path in enumerate(files):
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DataError(f"source={folder}: image {path.name} could not be decoded")
        size = (bgr.shape[1], bgr.shape[0])
        if first is None:
            first = (path, size)
        elif size != first[1]:
            raise DataError(
                f"source={folder}: image {path.name} is {size[0]}x{size[1]} but "
                f"{first[0].name} is {first[1][0]}x{first[1][1]}; all frames of a folder must "
                "have one size"
            )
        yield i, i / float(fps), cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def iter_video(
    path: str | Path, max_frames: int | None = None, fps: float | None = None
) -> Iterator[Frame]:
    """``(index, timestamp_s, rgb)`` of every frame OpenCV decodes from a video file.

    Timestamps are the decoder's (``CAP_PROP_POS_MSEC``) when it gives increasing ones,
    otherwise index / frame rate (the file's, else ``fps``, else 10)."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        raise ConfigError(f"source={path}: not a video OpenCV can read")
    rate = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    if not (np.isfinite(rate) and rate > 0):
        rate = float(fps or 10.0)
    use_msec = True  # until the decoder's clock fails (missing or not increasing)
    last = 0.0
    i = 0
    try:
        while max_frames is None or i < max_frames:
            ok, bgr = cap.read()
            if not ok:
                break
            t = float(cap.get(cv2.CAP_PROP_POS_MSEC)) / 1000.0
            if use_msec and not (np.isfinite(t) and (t > last if i > 0 else t >= 0)):
                use_msec = False
            if not use_msec:
                t = last + 1.0 / rate if i > 0 else 0.0
            last = t
            yield i, t, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            i += 1
    finally:
        cap.release()


@dataclass
class FrameSource:
    """A recording to predict on: a video file or a folder of images (``open_source``)."""

    path: Path
    kind: str  # "video" | "images"
    fps: float  # the video's frame rate, or the ``fps`` given for a folder
    max_frames: int | None = None

    def __iter__(self) -> Iterator[Frame]:
        if self.kind == "images":
            return iter_image_folder(self.path, self.fps, self.max_frames)
        return iter_video(self.path, self.max_frames, self.fps)


def open_source(path: str | Path, fps: float = 10.0, max_frames: int | None = None) -> FrameSource:
    """A ``FrameSource`` for ``path`` (checked: a folder with images, or a video OpenCV opens
    and decodes a frame of). ``fps`` is the frame rate of a folder (and of a video that
    declares none)."""
    path = Path(path).expanduser()
    if not float(fps) > 0:
        raise ConfigError(f"fps={fps} must be > 0 (frames per second of an image folder)")
    if max_frames is not None and int(max_frames) < 1:
        raise ConfigError(f"max_frames={max_frames} must be >= 1 or null (all frames)")
    max_frames = None if max_frames is None else int(max_frames)
    if path.is_dir():
        if not image_files(path):
            raise ConfigError(f"source={path}: no {'/'.join(IMAGE_SUFFIXES)} images in this folder")
        return FrameSource(path, "images", float(fps), max_frames)
    if not path.exists():
        raise ConfigError(f"source={path}: no such file or folder")
    cap = cv2.VideoCapture(str(path))
    try:
        readable = cap.isOpened() and cap.read()[0]
        declared = float(cap.get(cv2.CAP_PROP_FPS) or 0.0) if readable else 0.0
    finally:
        cap.release()
    if not readable:
        raise ConfigError(
            f"source={path}: neither a video OpenCV can decode nor a folder of "
            f"{'/'.join(IMAGE_SUFFIXES)} images"
        )
    rate = declared if np.isfinite(declared) and declared > 0 else float(fps)
    return FrameSource(path, "video", rate, max_frames)


# ---------------------------------------------------------------------- the predictor
@dataclass
class Prediction:
    """One frame's result: ``image`` is the frame the network's input was cut from (RGB, at the
    calibration's size when rescaled)."""

    index: int
    timestamp_s: float
    steering_deg: float
    image: np.ndarray


def check_frame_size(
    width: int,
    height: int,
    intrinsics,
    rescale: bool,
    source: str = "<frames>",
    calibration: str = "<calibration>",
) -> bool:
    """Whether frames of ``width`` x ``height`` must be resized to the calibration's size.

    Raises ``ConfigError`` for another size without ``rescale``, or for another aspect ratio
    (more than ``ASPECT_TOLERANCE`` apart) with it."""
    cw, ch = intrinsics.width, intrinsics.height
    if (width, height) == (cw, ch):
        return False
    if not rescale:
        raise ConfigError(
            f"source={source} is {width}x{height} but calibration={calibration} is for "
            f"{cw}x{ch}; pass rescale=true to resize frames to {cw}x{ch} (same aspect ratio "
            "required) or give that camera's calibration"
        )
    aspect, cal_aspect = width / height, cw / ch
    if abs(aspect / cal_aspect - 1.0) > ASPECT_TOLERANCE:
        raise ConfigError(
            f"source={source} is {width}x{height} (aspect {aspect:.3f}) but calibration="
            f"{calibration} is for {cw}x{ch} (aspect {cal_aspect:.3f}); rescale=true needs the "
            f"same aspect ratio (within {ASPECT_TOLERANCE:.0%}): give that camera's calibration"
        )
    return True


class Predictor:
    """A trained ``SteeringNet`` steering from raw RGB frames of one camera, frame by frame.

    ``preprocess`` is the checkpoint's (``crop`` in the calibration's raw pixels, ``height``,
    ``width``, ``interpolation``, ``orientation_norm``; its ``jpeg_quality`` is not applied).
    ``intrinsics``/``distortion`` describe the camera (``read_calibration``); they are
    required when the network uses orientation maps; without them frames are used at their own
    size (no size check). ``rescale``: resize frames of another size (same aspect ratio) to the
    calibration's.

    ``predictor(rgb)`` -> degrees for the next frame (the LSTM state carried; ``reset()``
    starts a new recording); ``run(frames)`` yields a ``Prediction`` per ``(index,
    timestamp_s, rgb)``. ``model_s`` / ``steps`` count the time spent in ``net.step`` alone;
    ``maps`` is the network's (1, 2, H, W) normalised orientation input (``maps_rad``: the
    radians), None for an RGB-only network.
    """

    def __init__(
        self,
        net,
        preprocess: dict,
        intrinsics=None,
        distortion: np.ndarray | None = None,
        device: str = "cpu",
        rescale: bool = False,
        calibration_name: str = "<calibration>",
    ):
        import torch

        from steerlab.data.cache import INTERPOLATIONS
        from steerlab.data.camera import Crop, network_orientation_maps, normalise_orientation_maps
        from steerlab.errors import check_choice

        self._torch = torch
        # NHWC convolutions: the batch-1 step is faster (benchmarks/README.md, figure 5)
        self.net = net.eval().to(device).to(memory_format=torch.channels_last)
        self.device = device
        self.preprocess = dict(preprocess or {})
        self.intrinsics, self.distortion = intrinsics, distortion
        self.rescale = bool(rescale)
        self.calibration_name = calibration_name
        pre = self.preprocess
        in_h, in_w = self.net.encoder.input_size
        self.height, self.width = int(pre.get("height") or in_h), int(pre.get("width") or in_w)
        interp = str(pre.get("interpolation") or "area")
        check_choice("the checkpoint's preprocess.interpolation", interp, INTERPOLATIONS)
        self.interp = INTERPOLATIONS[interp]
        self.crop = Crop(**(pre.get("crop") or {}))
        self.maps_rad = None
        self.maps = None
        if self.rescale and intrinsics is None:
            raise ConfigError("rescale=true needs calibration=FILE (the size to resize frames to)")
        if intrinsics is not None:
            try:
                self.crop.bounds(intrinsics.height, intrinsics.width)
            except DataError as exc:
                raise ConfigError(
                    f"calibration={calibration_name}: the checkpoint's crop does not fit its "
                    f"{intrinsics.width}x{intrinsics.height} image ({exc})"
                ) from None
        if self.net.uses_orientations:
            if intrinsics is None:
                raise ConfigError(
                    f"calibration is required: this checkpoint (fusion={self.net.fusion}) feeds "
                    "the camera's orientation maps to the network; give calibration=FILE (a "
                    "calibration YAML: fx, fy, cx, cy, width, height[, distortion]; "
                    "python -m steerlab.calibrate writes one)"
                )
            self.maps_rad = network_orientation_maps(
                intrinsics, self.crop, self.height, self.width, distortion
            )
            norm = str(pre.get("orientation_norm") or "scale")
            maps = normalise_orientation_maps(self.maps_rad, norm)
            self.maps = torch.from_numpy(maps)[None].to(device)
        self.source_size: tuple[int, int] | None = None  # (width, height) of the checked frames
        self._resize = False
        self.state = None
        self.model_s = 0.0
        self.steps = 0

    @classmethod
    def from_checkpoint(
        cls,
        ckpt: str | Path,
        calibration: str | Path | None = None,
        device: str = "cpu",
        rescale: bool = False,
    ) -> Predictor:
        """Load ``ckpt`` (``load_steering_checkpoint``: weights only) and the camera's
        calibration YAML (``None``: no camera, only for networks without orientation maps)."""
        from steerlab.data.calibration import read_calibration
        from steerlab.runs.checkpoints import load_steering_checkpoint

        intrinsics = distortion = None
        if calibration not in (None, ""):
            if not Path(calibration).expanduser().is_file():
                raise ConfigError(f"calibration={calibration}: no such calibration file")
            try:
                intrinsics, distortion = read_calibration(Path(calibration).expanduser())
            except DataError as exc:
                raise ConfigError(f"calibration: {exc}") from None
        net, preprocess = load_steering_checkpoint(ckpt, device=device)
        return cls(
            net,
            preprocess,
            intrinsics,
            distortion,
            device=device,
            rescale=rescale,
            calibration_name=str(calibration),
        )

    @property
    def crop_box(self) -> tuple[int, int, int, int] | None:
        """(top, bottom, left, right) of the crop in the (rescaled) frame, when known."""
        if self.intrinsics is None:
            return None
        return self.crop.bounds(self.intrinsics.height, self.intrinsics.width)

    def reset(self) -> None:
        """Start a new recording: the LSTM from a zero state."""
        self.state = None

    def check_size(self, width: int, height: int, source: str = "<frames>") -> None:
        """Accept frames of this size (``check_frame_size``) or raise ``ConfigError``."""
        if self.intrinsics is None:
            self._resize = False
        else:
            self._resize = check_frame_size(
                width, height, self.intrinsics, self.rescale, source, self.calibration_name
            )
        self.source_size = (width, height)

    def camera_frame(self, rgb: np.ndarray, source: str = "<frames>") -> np.ndarray:
        """``rgb`` at the calibration's size (resized when ``rescale`` asks; checked)."""
        size = (rgb.shape[1], rgb.shape[0])
        if size != self.source_size:
            self.check_size(*size, source=source)
        if self._resize:
            target = (self.intrinsics.width, self.intrinsics.height)
            return cv2.resize(rgb, target, interpolation=cv2.INTER_AREA)
        return rgb

    def network_input(self, rgb: np.ndarray):
        """(1, 3, H, W) uint8 network input of a camera frame (``camera_frame``'s output),
        prepared exactly like the frame cache's training frames."""
        from steerlab.data.cache import crop_resize_bgr

        # crop_resize_bgr swaps BGR -> RGB; given RGB it returns BGR, swapped back here on the
        # small output (the resize treats channels alike: the same pixels, no full-frame copy)
        bgr_chw = crop_resize_bgr(rgb, self.crop, self.height, self.width, self.interp)
        chw = np.ascontiguousarray(bgr_chw[::-1])
        return self._torch.from_numpy(chw)[None].to(self.device)

    def step(self, frame) -> float:
        """Degrees for one prepared network input, the LSTM state carried (timed)."""
        torch = self._torch
        start = time.perf_counter()
        with torch.inference_mode():
            pred, self.state = self.net.step(frame, self.maps, self.state)
            value = float(pred[0])
        self.model_s += time.perf_counter() - start
        self.steps += 1
        return value

    def __call__(self, rgb: np.ndarray) -> float:
        return self.step(self.network_input(self.camera_frame(rgb)))

    def run(self, frames: Iterable[Frame], source: str = "<frames>") -> Iterator[Prediction]:
        """A ``Prediction`` per ``(index, timestamp_s, rgb)`` of one recording (state reset
        first)."""
        self.reset()
        for index, t, rgb in frames:
            image = self.camera_frame(rgb, source)
            deg = self.step(self.network_input(image))
            yield Prediction(int(index), float(t), deg, image)


# ---------------------------------------------------------------------- a whole recording
@dataclass
class PredictResult:
    frames: int
    width: int  # the source's frame size
    height: int
    seconds: float  # decode + prepare + model + writing, all frames
    model_s: float  # net.step alone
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
    from steerlab.evaluation.plots import plot_steering_over_time
    from steerlab.evaluation.video import SteeringOverlayVideo

    out = Path(out_dir)
    files = {"csv": out / CSV_FILE}
    if overlay:
        files["overlay"] = out / OVERLAY_FILE
    if plot:
        files["plot"] = out / PLOT_FILE
    _check_outputs(source, out, files.values())
    out.mkdir(parents=True, exist_ok=True)
    stamps: list[float] = []
    values: list[float] = []
    video = None
    model_before = predictor.model_s
    start = time.perf_counter()
    try:
        with open(files["csv"], "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(CSV_HEADER)
            for p in predictor.run(source, str(source.path)):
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
    finally:
        if video is not None:
            video.close()
    seconds = time.perf_counter() - start
    if not values:
        raise DataError(f"source={source.path}: no frames")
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


# ---------------------------------------------------------------------- command line
USAGE = "python -m steerlab.predict ckpt=PATH source=VIDEO_OR_FOLDER calibration=FILE"


def _required(cfg, key: str, what: str):
    from omegaconf import OmegaConf

    value = None if OmegaConf.is_missing(cfg, key) else cfg.get(key)
    if value in (None, ""):
        raise ConfigError(f"{key} is required ({what}): {USAGE}")
    return value


def _check_device(device: str) -> str:
    import torch

    device = str(device)
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device={device}: no CUDA GPU is available here; use device=cpu")
    if not (device == "cpu" or device.startswith("cuda")):
        raise ConfigError(f"device={device!r} is not valid; choose cpu or cuda (cuda:N)")
    return device


def _option(cfg, key: str, convert, what: str):
    value = cfg.get(key)
    if value is None:
        return None
    try:
        if isinstance(value, bool):
            raise TypeError
        return convert(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}={value!r} is not valid: {what}") from None


def run_predict(cfg) -> PredictResult:
    """The command's work from its (Hydra) config."""
    from steerlab.training.compute import set_threads

    ckpt = _required(cfg, "ckpt", "a training checkpoint")
    source_path = _required(cfg, "source", "a video file or a folder of images")
    calibration = cfg.get("calibration")
    device = _check_device(cfg.get("device", "cpu"))
    threads = _option(cfg, "threads", int, "an integer >= 1 or null (one per core)")
    fps = _option(cfg, "fps", float, "frames per second of an image folder, > 0")
    max_frames = _option(cfg, "max_frames", int, "an integer >= 1 or null (all frames)")
    set_threads(threads, option="threads")
    source = open_source(source_path, 10.0 if fps is None else fps, max_frames)
    predictor = Predictor.from_checkpoint(
        ckpt, calibration, device=device, rescale=bool(cfg.get("rescale", False))
    )
    if predictor.intrinsics is None:
        log.warning(
            "predict: no calibration: frames are cropped as the checkpoint says at their own "
            "size, without a size check (fusion=%s uses no orientation maps)",
            predictor.net.fusion,
        )
    return predict_to_folder(
        predictor, source, cfg.paths.output_dir, overlay=bool(cfg.get("overlay", True))
    )


def _hydra_main():
    import hydra
    from omegaconf import DictConfig

    from steerlab.errors import exit_on_user_error

    @hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="predict")
    def run(cfg: DictConfig) -> None:
        logging.basicConfig(level=logging.INFO, format="%(message)s")
        with exit_on_user_error():
            result = run_predict(cfg)
        print(f"run folder: {Path(cfg.paths.output_dir)}")
        for name, path in result.files.items():
            print(f"{name + ':':9s}{path}")
        print(result.summary())

    run()


def main() -> None:
    _hydra_main()


if __name__ == "__main__":
    main()
