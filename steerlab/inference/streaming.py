"""THE streaming step: one raw camera frame in, the steering-wheel angle in degrees out, the
LSTM state carried from frame to frame. Closed-loop driving (``evaluation.closed_loop
.ModelPolicy``), prediction on recordings (``inference.predictor``) and the exported models
(``inference.export`` traces ``step_module``, the module this step runs) all use it.

**Colour convention**: the step takes frames as **RGB** ``(H, W, 3)`` uint8, the way the
simulator renders them and the frame sources (``inference.frame_sources``) hand them over; OpenCV's
BGR is converted at those edges, never inside a caller. The network input is what the frame
cache stores: ``(3, H, W)`` uint8 RGB.

**Preparation** (``FramePrep``, from a checkpoint's ``preprocess``): an optional JPEG round trip
(``jpeg_quality`` > 0, for frames that were JPEG files in training but are not now: the
simulator's), then ``crop`` and the resize to the network's ``width`` x ``height`` with the
cache's interpolation, exactly as the frame cache prepares training frames
(``data.cache.crop_resize_bgr``, ``INTERPOLATIONS``). ``raw_size`` is the raw frame size the
crop was given for; frames of another size are refused (None: unchecked). A network fed
orientation maps gets its camera's maps for the crop used (``set_camera``:
``network_orientation_maps``, ``normalise_orientation_maps``).

    step = StreamingStep(net, FramePrep.from_preprocess(preprocess, net))
    step.set_camera(intrinsics, distortion)   # maps; needed by a fused network only
    for rgb in frames:
        degrees = step(rgb)
    step.reset()                               # a new recording: zero LSTM state
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import cv2
import numpy as np
import torch
from torch import Tensor, nn

from steerlab.data.cache import INTERPOLATIONS, crop_resize_bgr
from steerlab.data.camera import (
    Crop,
    Intrinsics,
    network_orientation_maps,
    normalise_orientation_maps,
)
from steerlab.errors import DataError, check_choice
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import raw_size_of


def size_text(size: tuple[int, int]) -> str:
    return f"{size[0]}x{size[1]}"


@dataclass(frozen=True)
class FramePrep:
    """How a raw frame becomes the network's input (module docstring)."""

    crop: Crop
    height: int
    width: int
    interpolation: str = "area"
    orientation_norm: str = "scale"
    raw_size: tuple[int, int] | None = None  # (width, height) the crop was given for
    jpeg_quality: int = 0  # > 0: JPEG round trip at this quality first

    def __post_init__(self) -> None:
        check_choice(
            "the checkpoint's preprocess.interpolation", self.interpolation, INTERPOLATIONS
        )

    @classmethod
    def from_preprocess(cls, preprocess: dict | None, net: SteeringNet, **changes) -> FramePrep:
        """The preparation a checkpoint's ``preprocess`` describes (its ``height``/``width``
        default to the network's input size; ``raw_size`` as ``runs.checkpoints.raw_size_of``;
        ``jpeg_quality`` 0), with ``changes`` (fields) on top."""
        pre = dict(preprocess or {})
        in_h, in_w = net.encoder.input_size
        prep = cls(
            crop=Crop(**(pre.get("crop") or {})),
            height=int(pre.get("height") or in_h),
            width=int(pre.get("width") or in_w),
            interpolation=str(pre.get("interpolation") or "area"),
            orientation_norm=str(pre.get("orientation_norm") or "scale"),
            raw_size=raw_size_of(pre),
        )
        return replace(prep, **changes)

    def crop_text(self, size: tuple[int, int] | None = None) -> str:
        """The crop as ``rows a:b, cols c:d``, in absolute pixels of ``size`` (default
        ``raw_size``) when known."""
        size = size or self.raw_size
        if size is None:
            c = self.crop
            return (
                f"rows {_bound(c.top)}:{_bound(c.bottom)}, cols {_bound(c.left)}:{_bound(c.right)}"
            )
        r0, r1, c0, c1 = self.crop.bounds(size[1], size[0])
        return f"rows {r0}:{r1}, cols {c0}:{c1}"


def _bound(value: int | None) -> str:
    return "" if value is None else str(value)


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


def step_module(net: SteeringNet) -> StepModule:
    """The step module of ``net`` (fused when it takes orientation maps)."""
    return FusedStepModule(net) if net.uses_orientations else StepModule(net)


class StreamingStep:
    """A ``SteeringNet`` steering from raw RGB frames of one camera, frame by frame.

    ``step(rgb)`` -> degrees for the next frame; ``network_input(rgb)`` is the (1, 3, H, W)
    uint8 input of a frame, ``maps`` the (1, 2, H, W) normalised orientation input (None for an
    RGB network or before ``set_camera``), ``maps_rad`` the same in radians; ``step_input``
    steps a prepared input. ``model_s`` / ``steps`` count the time spent in the network alone.
    """

    def __init__(self, net: SteeringNet, prep: FramePrep, device: str = "cpu"):
        # NHWC convolutions: the batch-1 step is faster (benchmarks/README.md, figure 5)
        self.net = net.eval().to(device).to(memory_format=torch.channels_last)
        self.module = step_module(self.net)
        self.prep = prep
        self.device = device
        self.interp = INTERPOLATIONS[prep.interpolation]
        self.maps_rad: np.ndarray | None = None
        self.maps: Tensor | None = None
        self.state: tuple[Tensor, Tensor] | None = None
        self.model_s = 0.0
        self.steps = 0

    def set_camera(self, intrinsics: Intrinsics, distortion: np.ndarray | None = None) -> None:
        """The camera the frames come from, its intrinsics for frames of ``prep.raw_size``
        (when known): the orientation maps of the pixels the network sees (a network without
        maps needs no camera). Raises ``DataError`` when the crop does not fit the image."""
        size = (intrinsics.width, intrinsics.height)
        raw = self.prep.raw_size
        if raw is not None and size != tuple(raw):
            raise DataError(
                f"the camera's intrinsics are for {size_text(size)} frames but the crop "
                f"({self.prep.crop_text()}) is for {size_text(raw)} frames"
            )
        self.prep.crop.bounds(intrinsics.height, intrinsics.width)
        if not self.net.uses_orientations:
            return
        p = self.prep
        self.maps_rad = network_orientation_maps(intrinsics, p.crop, p.height, p.width, distortion)
        maps = normalise_orientation_maps(self.maps_rad, p.orientation_norm)
        self.maps = torch.from_numpy(maps)[None].to(self.device)

    def reset(self) -> None:
        """Start a new recording: the LSTM from a zero state."""
        self.state = None

    def network_input(self, rgb: np.ndarray) -> Tensor:
        """(1, 3, H, W) uint8 network input of one raw RGB frame, prepared exactly as the frame
        cache prepares training frames."""
        p = self.prep
        if p.raw_size is not None and (rgb.shape[1], rgb.shape[0]) != tuple(p.raw_size):
            raise DataError(
                f"a {rgb.shape[1]}x{rgb.shape[0]} frame, but the crop ({p.crop_text()}) is for "
                f"{size_text(p.raw_size)} frames"
            )
        if p.jpeg_quality > 0:  # the training frames were JPEGs
            bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
            _, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(p.jpeg_quality)])
            chw = crop_resize_bgr(
                cv2.imdecode(buf, cv2.IMREAD_COLOR), p.crop, p.height, p.width, self.interp
            )
        else:
            # crop_resize_bgr swaps BGR -> RGB; given RGB it returns BGR, swapped back here on
            # the small output (the resize treats channels alike: the same pixels, no
            # full-frame copy)
            bgr_chw = crop_resize_bgr(rgb, p.crop, p.height, p.width, self.interp)
            chw = np.ascontiguousarray(bgr_chw[::-1])
        return torch.from_numpy(chw)[None].to(self.device)

    def step_input(self, frame: Tensor) -> float:
        """Degrees for one prepared network input (``network_input``), the state carried."""
        if self.net.uses_orientations and self.maps is None:
            raise RuntimeError("a network fed orientation maps needs set_camera() first")
        start = time.perf_counter()
        with torch.inference_mode():
            if self.state is None:
                lstm = self.net.lstm
                zeros = torch.zeros(lstm.num_layers, 1, lstm.hidden_size, device=self.device)
                self.state = (zeros, zeros)
            h, c = self.state
            if self.net.uses_orientations:
                pred, h, c = self.module(frame, self.maps, h, c)
            else:
                pred, h, c = self.module(frame, h, c)
            self.state = (h, c)
            value = float(pred[0])
        self.model_s += time.perf_counter() - start
        self.steps += 1
        return value

    def __call__(self, rgb: np.ndarray) -> float:
        return self.step_input(self.network_input(rgb))
