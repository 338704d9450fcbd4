"""``python -m steerlab.predict ckpt=PATH source=VIDEO_OR_FOLDER calibration=FILE``: a trained
network's steering over a recording.

The streaming model (``SteeringNet.step``, the LSTM state carried from frame to frame; the one
streaming step, ``steerlab.inference.streaming``) runs over every frame of a video (anything
OpenCV reads: MP4, AVI, ...) or of a folder of ``.jpg``/``.jpeg``/``.png`` images
(``steerlab.inference.frame_sources``). Each frame is prepared as the frame cache prepares training
frames (the checkpoint's crop, resize and interpolation), as decoded: no JPEG round trip. A
network fed orientation maps gets the calibrated camera's maps for the crop used (undistorted
rays when the calibration has distortion coefficients).

Sizes (``steerlab.inference.framing``): the checkpoint's crop is in raw pixels of its training
frames (its frame contract's ``raw_size``); the calibration describes the camera that recorded
the source, whose frames must have its size. A source of another size than the training frames
is refused, both sizes named, unless ``crop={top,bottom,left,right}`` gives the crop for this
camera in its raw pixels (counted from 0 at the top-left, inside the frame, keeping pixels), or
``rescale=true`` resizes the frames (and the calibration) to the training size (same aspect
ratio within 1%). ``crop`` and ``rescale`` exclude each other. An older checkpoint without
``raw_size`` (and not trained on the simulator) is used with its size unchecked, with a
warning; ``rescale=true`` then resizes to the calibration's size.

Writes ``predictions.csv`` (``frame,timestamp,steering_deg``), ``overlay.mp4`` and
``steering.png`` into the run folder (``steerlab.inference.predictor``) and prints the
throughput. From Python: ``Predictor``, ``open_source``, ``predict_to_folder``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from steerlab.cli.scaffold import command
from steerlab.data.frame_contract import parse_crop
from steerlab.errors import ConfigError
from steerlab.inference.frame_sources import open_source
from steerlab.inference.predictor import Predictor, PredictResult, predict_to_folder
from steerlab.training.compute import set_threads

USAGE = "python -m steerlab.predict ckpt=PATH source=VIDEO_OR_FOLDER calibration=FILE"


def _required(cfg: DictConfig, key: str, what: str):
    value = None if OmegaConf.is_missing(cfg, key) else cfg.get(key)
    if value in (None, ""):
        raise ConfigError(f"{key} is required ({what}): {USAGE}")
    return value


def _check_device(device: str) -> str:
    device = str(device)
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device={device}: no CUDA GPU is available here; use device=cpu")
    if not (device == "cpu" or device.startswith("cuda")):
        raise ConfigError(f"device={device!r} is not valid; choose cpu or cuda (cuda:N)")
    return device


def _option(cfg: DictConfig, key: str, convert, what: str):
    value = cfg.get(key)
    if value is None:
        return None
    try:
        if isinstance(value, bool):
            raise TypeError
        return convert(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}={value!r} is not valid: {what}") from None


def run_predict(cfg: DictConfig) -> PredictResult:
    """The command's work from its composed config."""
    ckpt = _required(cfg, "ckpt", "a training checkpoint")
    source_path = _required(cfg, "source", "a video file or a folder of images")
    device = _check_device(cfg.device)
    threads = _option(cfg, "threads", int, "an integer >= 1 or null (one per core)")
    fps = _option(cfg, "fps", float, "frames per second of an image folder, > 0")
    max_frames = _option(cfg, "max_frames", int, "an integer >= 1 or null (all frames)")
    crop = parse_crop(cfg.get("crop"), "crop", from_end=False)
    set_threads(threads, option="threads")
    source = open_source(source_path, 10.0 if fps is None else fps, max_frames)
    predictor = Predictor.from_checkpoint(
        ckpt,
        cfg.get("calibration"),
        device=device,
        rescale=bool(cfg.rescale),
        crop=crop,
        speed_mps=cfg.get("speed_mps"),
    )
    return predict_to_folder(predictor, source, cfg.paths.output_dir, overlay=bool(cfg.overlay))


@command("predict")
def main(cfg: DictConfig) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    result = run_predict(cfg)
    print(f"run folder: {Path(cfg.paths.output_dir)}")
    for name, path in result.files.items():
        print(f"{name + ':':9s}{path}")
    print(result.summary())


if __name__ == "__main__":
    main()
