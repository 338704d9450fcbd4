"""A trained steering network as an MLflow pyfunc model (``mlflow.pyfunc.load_model``,
``mlflow models serve``).

**Input** (a dict of arrays, MLflow's tensor form; JSON ``{"inputs": {...}}`` when served):

* ``frames``: ``(N, H, W, 3)`` uint8 RGB, frames *as the network sees them* (already cropped
  and resized as the model's ``preprocess`` metadata says: 66 x 200 for the paper's network),
  the N frames of one recording in time order. The LSTM starts from a zero state and carries it
  from frame to frame, exactly as ``steerlab.predict`` streams a recording.
* ``camera`` (a network fed orientation maps only): ``(6,)`` float64, ``fx, fy, cx, cy,
  width, height`` of the camera in its *raw* pixels (a calibration YAML's values, no
  distortion); the orientation maps are computed for the model's crop of that image.

**Output**: ``(N,)`` float64, the steering-wheel angle of each frame in degrees.

The prediction is ``inference.streaming.StreamingStep`` over the prepared frames, the step the
closed loop, ``steerlab.predict`` and the exports use: the same frames give the same degrees.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from mlflow.pyfunc import PythonModel

from steerlab.data.camera import Intrinsics
from steerlab.errors import DataError
from steerlab.inference.streaming import FramePrep, StreamingStep
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import load_steering_checkpoint

FRAMES = "frames"
CAMERA = "camera"
CAMERA_FIELDS = ("fx", "fy", "cx", "cy", "width", "height")


def prepared_frames_prediction(
    net: SteeringNet,
    prep: FramePrep,
    frames: np.ndarray,
    camera: np.ndarray | None = None,
) -> np.ndarray:
    """Degrees for each of ``frames`` ((N, H, W, 3) uint8 RGB network inputs of one recording),
    the LSTM state carried from a zero state; ``camera`` as in the module docstring."""
    frames = np.asarray(frames)
    h, w = prep.height, prep.width
    if frames.ndim != 4 or frames.shape[1:] != (h, w, 3):
        raise DataError(
            f"{FRAMES}: expected (N, {h}, {w}, 3) uint8 RGB frames as the network sees them, "
            f"got shape {tuple(frames.shape)}"
        )
    if frames.dtype != np.uint8:
        raise DataError(f"{FRAMES}: expected uint8 pixels, got {frames.dtype}")
    step = StreamingStep(net, prep)
    if net.uses_orientations:
        if camera is None:
            raise DataError(
                f"this network takes orientation maps: give '{CAMERA}' "
                f"({', '.join(CAMERA_FIELDS)} of the raw camera)"
            )
        step.set_camera(camera_intrinsics(camera))
    out = np.empty(len(frames), dtype=np.float64)
    chw = np.ascontiguousarray(frames.transpose(0, 3, 1, 2))
    for i in range(len(chw)):
        out[i] = step.step_input(torch.from_numpy(chw[i : i + 1]))
    return out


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


class SteeringPythonModel(PythonModel):
    """The pyfunc's Python model. Its one artifact, ``checkpoint``, is the run's best
    checkpoint; the frame preparation is the checkpoint's ``preprocess``."""

    net: SteeringNet | None = None
    prep: FramePrep | None = None

    def load_context(self, context) -> None:
        net, preprocess = load_steering_checkpoint(Path(context.artifacts["checkpoint"]))
        self.net, self.prep = net, FramePrep.from_preprocess(preprocess, net)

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
        return prepared_frames_prediction(
            self.net, self.prep, model_input[FRAMES], model_input.get(CAMERA)
        )
