"""THE streaming step: one raw camera frame in, the steering-wheel angle in degrees out, the
LSTM state carried from frame to frame. Closed-loop driving (``evaluation.closed_loop
.ModelPolicy``), prediction on recordings (``inference.predictor``), the logged MLflow model
(``inference.pyfunc``) and the exported models (``inference.export`` traces ``step_module``,
the module this step runs) all use it.

**Colour convention**: the step takes frames as **RGB** ``(H, W, 3)`` uint8, the way the
simulator renders them and the frame sources (``inference.frame_sources``) hand them over; OpenCV's
BGR is converted at those edges, never inside a caller. The network input is what the frame
cache stores: ``(3, H, W)`` uint8 RGB.

**Preparation**: the checkpoint's ``FrameContract`` (``data.frame_contract``), unchanged: its
``crop`` and the resize to the network's ``width`` x ``height`` with its interpolation, exactly
as the frame cache prepares training frames (``FrameContract.prepare``); frames of another size
than its ``raw_size`` are refused (None: the crop must fit each frame). ``jpeg_quality`` > 0
puts each frame through a JPEG round trip first (for frames that were JPEG files in training
but are not now: the simulator's). A network fed orientation maps gets its camera's maps for
the crop used (``set_camera``: ``FrameContract.maps_rad``, ``normalise_maps``). Under a
``camera=canonical`` contract every network needs ``set_camera``: the frames are warped from
that camera (its intrinsics, distortion and mount; ``FrameContract.warp``) into the canonical
camera, as the frame cache warped the training frames, and the maps are the canonical camera's.

    step = StreamingStep(net, contract)
    step.set_camera(intrinsics, distortion)   # maps (a fused network); the warp (canonical)
    for rgb in frames:
        degrees = step(rgb)                     # step(rgb, speed_mps) if the network reads it
    step.reset()                               # a new recording: zero LSTM state
"""

from __future__ import annotations

import time

import cv2
import numpy as np
import torch
from torch import Tensor, nn

from steerlab.data.camera import Intrinsics
from steerlab.data.canonical import CameraWarp, Mount
from steerlab.data.frame_contract import FrameContract
from steerlab.errors import ConfigError, DataError
from steerlab.models import SteeringNet


class StepModule(nn.Module):
    """``SteeringNet.step`` with the LSTM state as separate tensors: ``(frame, h, c) ->
    (degrees, h, c)``, the exportable signature."""

    def __init__(self, net: SteeringNet):
        super().__init__()
        self.net = net

    def forward(self, frame: Tensor, h: Tensor, c: Tensor):
        pred, (h_out, c_out) = self.net.step(frame, None, (h, c))
        return pred, h_out, c_out


class FusedStepModule(StepModule):
    """The same for a network fed orientation maps: ``(frame, maps, h, c)``."""

    def forward(self, frame: Tensor, maps: Tensor, h: Tensor, c: Tensor):
        pred, (h_out, c_out) = self.net.step(frame, maps, (h, c))
        return pred, h_out, c_out


class SpeedStepModule(StepModule):
    """The same for a network that reads the speed: ``(frame, speed, h, c)``, speed (B,) m/s."""

    def forward(self, frame: Tensor, speed: Tensor, h: Tensor, c: Tensor):
        pred, (h_out, c_out) = self.net.step(frame, None, (h, c), speed)
        return pred, h_out, c_out


class FusedSpeedStepModule(StepModule):
    """Orientation maps and the speed: ``(frame, maps, speed, h, c)``."""

    def forward(self, frame: Tensor, maps: Tensor, speed: Tensor, h: Tensor, c: Tensor):
        pred, (h_out, c_out) = self.net.step(frame, maps, (h, c), speed)
        return pred, h_out, c_out


def step_inputs(net: SteeringNet) -> list[str]:
    """The names of the step module's inputs, in order: ``frame``, ``maps`` (a network fed
    orientation maps), ``speed`` (one that reads the speed), ``h``, ``c``."""
    return [
        "frame",
        *(["maps"] if net.uses_orientations else []),
        *(["speed"] if net.speed_input else []),
        "h",
        "c",
    ]


def step_module(net: SteeringNet) -> StepModule:
    """The step module of ``net`` (its inputs: ``step_inputs``)."""
    modules = {
        (False, False): StepModule,
        (True, False): FusedStepModule,
        (False, True): SpeedStepModule,
        (True, True): FusedSpeedStepModule,
    }
    return modules[(net.uses_orientations, net.speed_input)](net)


class StreamingStep:
    """A ``SteeringNet`` steering from raw RGB frames of one camera, frame by frame.

    ``step(rgb)`` -> degrees for the next frame; ``network_input(rgb)`` is the (1, 3, H, W)
    uint8 input of a frame, ``maps`` the (1, 2, H, W) normalised orientation input (None for an
    RGB network or before ``set_camera``), ``maps_rad`` the same in radians; ``step_input``
    steps a prepared input. ``model_s`` / ``steps`` count the time spent in the network alone.
    """

    def __init__(
        self, net: SteeringNet, contract: FrameContract, device: str = "cpu", jpeg_quality: int = 0
    ):
        if not isinstance(contract, FrameContract):
            raise TypeError(f"contract: expected a FrameContract, got {type(contract).__name__}")
        if (contract.height, contract.width) != tuple(net.encoder.input_size):
            h, w = net.encoder.input_size
            raise DataError(
                f"the frame contract's network input is {contract.width}x{contract.height} but "
                f"the network takes {w}x{h}"
            )
        if not 0 <= int(jpeg_quality) <= 100:
            raise ConfigError(
                f"jpeg_quality={jpeg_quality} must be 0 (none) .. 100", "jpeg_quality"
            )
        # NHWC convolutions: the batch-1 step is faster (benchmarks/README.md, figure 5)
        self.net = net.eval().to(device).to(memory_format=torch.channels_last)
        self.module = step_module(self.net)
        self.contract = contract
        self.jpeg_quality = int(jpeg_quality)
        self.device = device
        self.maps_rad: np.ndarray | None = None
        self.maps: Tensor | None = None
        self.warp: CameraWarp | None = None
        self.state: tuple[Tensor, Tensor] | None = None
        self.model_s = 0.0
        self.steps = 0

    def set_camera(
        self,
        intrinsics: Intrinsics,
        distortion: np.ndarray | None = None,
        mount: Mount | None = None,
        name: str = "the camera",
    ) -> None:
        """The camera the frames come from, its intrinsics for frames of ``contract.raw_size``
        (when known): the orientation maps of the pixels the network sees (a network without
        maps needs no camera under ``camera=native``). Raises ``DataError`` for intrinsics of
        another size, and ``ConfigError`` naming ``crop`` when the crop does not fit the image.
        Under ``camera=canonical``: the camera's warp (``mount``: its pitch, yaw and roll;
        None: level), a ``DataError`` naming ``name`` when it cannot cover the canonical view."""
        if self.contract.canonical is not None:
            self.warp = self.contract.warp(intrinsics, distortion, mount, name)
        if not self.net.uses_orientations:
            self.contract.network_intrinsics(intrinsics)  # the same checks
            return
        self.maps_rad = self.contract.maps_rad(intrinsics, distortion)
        maps = self.contract.normalise_maps(self.maps_rad)
        self.maps = torch.from_numpy(maps)[None].to(self.device)

    def reset(self) -> None:
        """Start a new recording: the LSTM from a zero state."""
        self.state = None

    def network_input(self, rgb: np.ndarray) -> Tensor:
        """(1, 3, H, W) uint8 network input of one raw RGB frame, prepared exactly as the frame
        cache prepares training frames."""
        if self.jpeg_quality > 0:  # the training frames were JPEGs
            bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
            _, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            chw = self.contract.prepare_bgr(cv2.imdecode(buf, cv2.IMREAD_COLOR), self.warp)
        else:
            chw = self.contract.prepare(rgb, self.warp)
        return torch.from_numpy(chw)[None].to(self.device)

    def step_input(self, frame: Tensor, speed_mps: float | None = None) -> float:
        """Degrees for one prepared network input (``network_input``), the state carried;
        ``speed_mps``: the car's speed at the frame (a network that reads the speed)."""
        if self.net.uses_orientations and self.maps is None:
            raise RuntimeError("a network fed orientation maps needs set_camera() first")
        if self.net.speed_input and speed_mps is None:
            raise DataError("this network reads the car's speed (speed_input): give speed_mps")
        start = time.perf_counter()
        with torch.inference_mode():
            if self.state is None:
                lstm = self.net.lstm
                zeros = torch.zeros(lstm.num_layers, 1, lstm.hidden_size, device=self.device)
                self.state = (zeros, zeros)
            h, c = self.state
            extra = [self.maps] if self.net.uses_orientations else []
            if self.net.speed_input:
                extra.append(torch.tensor([float(speed_mps)], device=self.device))
            pred, h, c = self.module(frame, *extra, h, c)
            self.state = (h, c)
            value = float(pred[0])
        self.model_s += time.perf_counter() - start
        self.steps += 1
        return value

    def __call__(self, rgb: np.ndarray, speed_mps: float | None = None) -> float:
        return self.step_input(self.network_input(rgb), speed_mps)
