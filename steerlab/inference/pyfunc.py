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
  A ``camera=canonical`` model takes it for every network, as ``(9,)``: those six and the
  mount's ``pitch_deg, yaw_deg, roll_deg`` (degrees, ``data.canonical.Mount``): the model warps
  each frame from that camera into the canonical camera, as training did.
* ``speed_mps`` (a network that reads the speed only, ``model.net.speed_input``): ``(N,)``
  float64, the car's speed at each frame in m/s.

**Output**: ``(N,)`` float64, the steering-wheel angle of each frame in degrees.

**Errors**: a bad input (the wrong shape, a camera with a NaN or a negative focal length)
is answered 400 and a request of more than ``MAX_REQUEST_FRAMES`` (64) frames 413, each with
MLflow's JSON error body (``"error_code": "INVALID_PARAMETER_VALUE"``, ``"message"``): one
message naming the input, never a traceback.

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
from steerlab.data.canonical import MOUNT_KEYS, Mount
from steerlab.data.frame_contract import FrameContract, size_text
from steerlab.errors import DataError, SteerlabError
from steerlab.inference.streaming import StreamingStep
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import load_steering_checkpoint

FRAMES = "frames"
CAMERA = "camera"
SPEED = "speed_mps"
CAMERA_FIELDS = ("fx", "fy", "cx", "cy", "width", "height")
#: a ``camera=canonical`` model's ``camera``: the intrinsics and the mount's angles
CANONICAL_CAMERA_FIELDS = (*CAMERA_FIELDS, *MOUNT_KEYS)


def needs_camera(net: SteeringNet, contract: FrameContract) -> bool:
    """Whether the model takes ``camera``: a fused network, or any under camera=canonical."""
    return net.uses_orientations or contract.canonical is not None


def camera_fields(contract: FrameContract) -> tuple[str, ...]:
    """The values of ``camera`` for a model of ``contract``."""
    return CAMERA_FIELDS if contract.canonical is None else CANONICAL_CAMERA_FIELDS


def raw_frames_prediction(
    net: SteeringNet,
    contract: FrameContract,
    frames: np.ndarray,
    camera: np.ndarray | None = None,
    speed_mps: np.ndarray | None = None,
) -> np.ndarray:
    """Degrees for each of ``frames`` ((N, H, W, 3) uint8 RGB raw camera frames of one
    recording), each prepared by ``contract``, the LSTM state carried from a zero state;
    ``camera`` and ``speed_mps`` as in the module docstring."""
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
    speeds = frame_speeds(net, speed_mps, len(frames))
    degrees = (step(rgb, speed) for rgb, speed in zip(frames, speeds, strict=True))
    return np.fromiter(degrees, dtype=np.float64, count=len(frames))


def frame_speeds(net: SteeringNet, speed_mps: Any, n: int) -> list[float | None]:
    """The speed of each of ``n`` frames for ``net`` (None each for a network that does not
    read it); a ``DataError`` naming ``speed_mps`` when a network that reads it lacks it."""
    if not net.speed_input:
        return [None] * n
    if speed_mps is None:
        raise DataError(
            f"this network reads the car's speed: give '{SPEED}' ((N,) m/s, one per frame)"
        )
    values = np.asarray(speed_mps, dtype=np.float64).reshape(-1)
    if values.shape != (n,) or not (np.isfinite(values).all() and (values >= 0).all()):
        raise DataError(
            f"{SPEED}: expected ({n},) finite speeds >= 0 in m/s, one per frame, got "
            f"shape {values.shape}"
        )
    return [float(v) for v in values]


def prepared_frames_prediction(
    net: SteeringNet,
    contract: FrameContract,
    frames: np.ndarray,
    camera: np.ndarray | None = None,
    speed_mps: np.ndarray | None = None,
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
    speeds = frame_speeds(net, speed_mps, len(frames))
    chw = torch.from_numpy(np.ascontiguousarray(frames.transpose(0, 3, 1, 2)))
    degrees = (step.step_input(chw[i : i + 1], speeds[i]) for i in range(len(chw)))
    return np.fromiter(degrees, dtype=np.float64, count=len(chw))


def _check_pixels(frames: np.ndarray) -> None:
    if frames.dtype != np.uint8:
        raise DataError(f"{FRAMES}: expected uint8 pixels, got {frames.dtype}")


def _step(net: SteeringNet, contract: FrameContract, camera: Any) -> StreamingStep:
    step = StreamingStep(net, contract)
    if needs_camera(net, contract):
        fields = camera_fields(contract)
        if camera is None:
            why = "takes orientation maps" if contract.canonical is None else "is camera=canonical"
            raise DataError(
                f"this network {why}: give '{CAMERA}' ({', '.join(fields)} of the raw camera)"
            )
        values = _camera_values(camera, fields)
        mount = None if contract.canonical is None else Mount(*values[len(CAMERA_FIELDS) :])
        step.set_camera(camera_intrinsics(values[: len(CAMERA_FIELDS)]), mount=mount)
    return step


def _camera_values(camera: Any, fields: tuple[str, ...]) -> np.ndarray:
    values = np.asarray(camera, dtype=np.float64).reshape(-1)
    if values.size != len(fields):
        raise DataError(
            f"{CAMERA}: expected {len(fields)} values ({', '.join(fields)}), got {values.size}"
        )
    if not np.all(np.isfinite(values)):
        raise DataError(f"{CAMERA}: every value must be a finite number, got {values.tolist()}")
    return values


def camera_intrinsics(camera: Any) -> Intrinsics:
    """``Intrinsics`` of a ``camera`` array ``fx, fy, cx, cy, width, height``."""
    fx, fy, cx, cy, width, height = _camera_values(camera, CAMERA_FIELDS)
    return Intrinsics(float(fx), float(fy), float(cx), float(cy), int(width), int(height))


def camera_array(intrinsics: Intrinsics, mount: Mount | None = None) -> np.ndarray:
    """The ``camera`` input of ``intrinsics`` (raw pixels), with ``mount``'s angles for a
    ``camera=canonical`` model."""
    values = [getattr(intrinsics, k) for k in CAMERA_FIELDS]
    if mount is not None:
        values += [getattr(mount, k) for k in MOUNT_KEYS]
    return np.asarray(values, dtype=np.float64)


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
        try:
            return self._predict(model_input)
        except SteerlabError as exc:  # the server's answer: one JSON message, no traceback
            raise request_error(str(exc)) from None

    def _predict(self, model_input):
        if not isinstance(model_input, dict):
            raise DataError(
                f"expected a dict of arrays ('{FRAMES}' and, for a network fed orientation "
                f"maps, '{CAMERA}'), got {type(model_input).__name__}"
            )
        if FRAMES not in model_input:
            raise DataError(f"the input has no '{FRAMES}' (got {sorted(model_input)})")
        frames = model_input[FRAMES]
        n = len(frames) if hasattr(frames, "__len__") else 0
        if n > MAX_REQUEST_FRAMES:
            raise request_error(
                f"{FRAMES}: {n} frames in one request; the limit is {MAX_REQUEST_FRAMES} "
                "(steerlab.inference.pyfunc.MAX_REQUEST_FRAMES): send a longer recording in "
                "requests of at most that many frames, or run python -m steerlab.predict on it",
                status=413,
            )
        return raw_frames_prediction(
            self.net, self.contract, frames, model_input.get(CAMERA), model_input.get(SPEED)
        )


#: the most frames one request to the served model may carry: a request must be answered
#: inside the scoring server's 60 s timeout on a CPU, JSON parsing included (a 300-frame
#: request of 1280x720 frames is about 170 MB of JSON)
MAX_REQUEST_FRAMES = 64


def request_error(message: str, status: int = 400):
    """An ``MlflowException`` that the scoring server answers with ``status`` and a JSON body
    whose ``message`` is ``message`` (no stack trace)."""
    from mlflow.exceptions import MlflowException
    from mlflow.protos.databricks_pb2 import INVALID_PARAMETER_VALUE

    class RequestError(MlflowException):
        def get_http_status_code(self) -> int:
            return status

    return RequestError(message, error_code=INVALID_PARAMETER_VALUE)
