"""A trained steering network as an MLflow pyfunc model (``mlflow.pyfunc.load_model``,
``mlflow models serve``).

**Input** (a dict of arrays, MLflow's tensor form; JSON ``{"inputs": {...}}`` when served):

* ``frames``: ``(N, H, W, 3)`` uint8 RGB, raw camera frames *as the camera records them*
  (what ``steerlab.predict`` reads from a video or an image folder), at the size of the
  checkpoint's training frames (the frame contract's ``raw_size``, e.g. 320 x 160 for the
  simulator's), the N frames of one recording in time order. The model applies the
  checkpoint's ``FrameContract`` itself (crop, resize, colour order), exactly as
  ``steerlab.predict`` does; the LSTM starts from a zero state and carries it from frame to
  frame, exactly as ``steerlab.predict`` streams a recording.
* ``camera`` (a network fed orientation maps only): ``(6,)`` float64, ``fx, fy, cx, cy,
  width, height`` of the camera in its *raw* pixels (a calibration YAML's values, no
  distortion); the orientation maps are computed for the contract's crop of that image.

**Output**: ``(N,)`` float64, the steering-wheel angle of each frame in degrees.

Frames already cropped and resized (``(N, h, w, 3)`` at the network's size) are not an input
of the served model (an MLflow tensor signature has no optional inputs); from Python,
``prepared_frames_prediction`` steps them.

The prediction is ``inference.streaming.StreamingStep``, the step the closed loop,
``steerlab.predict`` and the exports use: the same recording gives the same degrees.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from mlflow.pyfunc import PythonModel

from steerlab.data.camera import Intrinsics
from steerlab.data.frame_contract import FrameContract, size_text
from steerlab.errors import DataError
from steerlab.inference.streaming import StreamingStep
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import load_steering_checkpoint

FRAMES = "frames"
CAMERA = "camera"
CAMERA_FIELDS = ("fx", "fy", "cx", "cy", "width", "height")


def raw_frames_prediction(
    net: SteeringNet,
    contract: FrameContract,
    frames: np.ndarray,
    camera: np.ndarray | None = None,
) -> np.ndarray:
    """Degrees for each of ``frames`` ((N, H, W, 3) uint8 RGB raw camera frames of one
    recording), each prepared by ``contract``, the LSTM state carried from a zero state;
    ``camera`` as in the module docstring."""
    frames = np.asarray(frames)
    raw = contract.raw_size
    want = "(N, H, W, 3)" if raw is None else f"(N, {raw[1]}, {raw[0]}, 3)"
    shape_ok = frames.ndim == 4 and frames.shape[3] == 3
    if not shape_ok or (raw is not None and frames.shape[1:3] != (raw[1], raw[0])):
        size = f" ({size_text(raw)} frames, the training frames' size)" if raw else ""
        raise DataError(
            f"{FRAMES}: expected {want} uint8 RGB raw camera frames{size}, "
            f"got shape {tuple(frames.shape)}"
        )
    _check_pixels(frames)
    step = _step(net, contract, camera)
    return np.fromiter((step(rgb) for rgb in frames), dtype=np.float64, count=len(frames))


def prepared_frames_prediction(
    net: SteeringNet,
    contract: FrameContract,
    frames: np.ndarray,
    camera: np.ndarray | None = None,
) -> np.ndarray:
    """Degrees for each of ``frames`` ((N, h, w, 3) uint8 RGB network inputs of one recording,
    already prepared as ``contract`` says), the LSTM state carried from a zero state."""
    frames = np.asarray(frames)
    h, w = contract.height, contract.width
    if frames.ndim != 4 or frames.shape[1:] != (h, w, 3):
        raise DataError(
            f"{FRAMES}: expected (N, {h}, {w}, 3) uint8 RGB frames as the network sees them, "
            f"got shape {tuple(frames.shape)}"
        )
    _check_pixels(frames)
    step = _step(net, contract, camera)
    chw = torch.from_numpy(np.ascontiguousarray(frames.transpose(0, 3, 1, 2)))
    degrees = (step.step_input(chw[i : i + 1]) for i in range(len(chw)))
    return np.fromiter(degrees, dtype=np.float64, count=len(chw))


def _check_pixels(frames: np.ndarray) -> None:
    if frames.dtype != np.uint8:
        raise DataError(f"{FRAMES}: expected uint8 pixels, got {frames.dtype}")


def _step(net: SteeringNet, contract: FrameContract, camera: Any) -> StreamingStep:
    step = StreamingStep(net, contract)
    if net.uses_orientations:
        if camera is None:
            raise DataError(
                f"this network takes orientation maps: give '{CAMERA}' "
                f"({', '.join(CAMERA_FIELDS)} of the raw camera)"
            )
        step.set_camera(camera_intrinsics(camera))
    return step


def camera_intrinsics(camera: Any) -> Intrinsics:
    """``Intrinsics`` of a ``camera`` array ``fx, fy, cx, cy, width, height``."""
    values = np.asarray(camera, dtype=np.float64).reshape(-1)
    if values.size != len(CAMERA_FIELDS):
        raise DataError(
            f"{CAMERA}: expected {len(CAMERA_FIELDS)} values ({', '.join(CAMERA_FIELDS)}), "
            f"got {values.size}"
        )
    fx, fy, cx, cy, width, height = values
    return Intrinsics(float(fx), float(fy), float(cx), float(cy), int(width), int(height))


def camera_array(intrinsics: Intrinsics) -> np.ndarray:
    """The ``camera`` input of ``intrinsics`` (raw pixels)."""
    return np.asarray([getattr(intrinsics, k) for k in CAMERA_FIELDS], dtype=np.float64)


class SteeringPythonModel(PythonModel):
    """The pyfunc's Python model. Its one artifact, ``checkpoint``, is the run's best
    checkpoint; the frame preparation is the checkpoint's ``FrameContract``."""

    net: SteeringNet | None = None
    contract: FrameContract | None = None

    def load_context(self, context) -> None:
        self.net, self.contract = load_steering_checkpoint(Path(context.artifacts["checkpoint"]))

    # the input is a dict of arrays (the signature, given when the model is logged, says so);
    # ``np.ndarray`` is the hint MLflow takes without inferring a schema from it (no hint, or
    # a dict hint, and MLflow warns at import that it cannot validate)
    def predict(self, context, model_input: np.ndarray, params=None):
        if not isinstance(model_input, dict):
            raise DataError(
                f"expected a dict of arrays ('{FRAMES}' and, for a network fed orientation "
                f"maps, '{CAMERA}'), got {type(model_input).__name__}"
            )
        if FRAMES not in model_input:
            raise DataError(f"the input has no '{FRAMES}' (got {sorted(model_input)})")
        return raw_frames_prediction(
            self.net, self.contract, model_input[FRAMES], model_input.get(CAMERA)
        )
