"""A trained network as ONNX and TorchScript files (the core of ``python -m steerlab.export``).

Two models per format, both taking the network input as the streaming step prepares it
(``inference.streaming``: ``StreamingStep.network_input``, RGB, CHW, uint8, cropped and
resized as the frame cache's training frames, and ``StreamingStep.maps`` for a fused model; the
checkpoint's frame contract, ``FrameContract.to_dict``, goes into ``export.json`` as
``preprocess``: what a deployment must do to a raw camera frame first) and giving the
steering-wheel angle in degrees:

* ``steering_step``: one frame per stream and call, the LSTM state an input and an output
  (deployment): the streaming step's own module (``step_module``). Inputs ``frame``
  (B, 3, H, W) uint8, ``maps`` (B, 2, H, W) float32 (only for a fused model: the camera's
  normalised orientation maps), ``speed`` (B,) float32 m/s (only for a network that reads the
  speed), ``h`` and ``c`` (layers, B, hidden) float32 (zeros to start);
  outputs ``steering_deg`` (B,), ``h_out``, ``c_out``.
* ``steering_clip``: ``clips`` (B, T, 3, H, W) uint8 [, ``maps`` (B, 2, H, W)]
  [, ``speed`` (B, T)] ->
  ``steering_deg`` (B, T), the LSTM from a zero state over each clip (as in training);
  B and T are dynamic in the ONNX file.

Every exported file is checked against PyTorch (``max_errors``) before ``export_checkpoint``
reports success (ONNX with onnxruntime, TorchScript with ``torch.jit.load``): random clips, and
50 frames with the state carried from call to call; the largest difference in degrees goes
into ``export.json``.
"""

from __future__ import annotations

import importlib.util
import io
import logging
import os
import shutil
import warnings
from pathlib import Path

import torch
from torch import Tensor, nn

from steerlab.errors import ConfigError, write_error
from steerlab.files import remove_stale_temporaries, temporary_name, write_bytes, write_json
from steerlab.files.atomic import find_write_error
from steerlab.inference.streaming import step_inputs, step_module
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import load_steering_checkpoint

log = logging.getLogger("steerlab.export")
FORMATS = ("onnx", "torchscript")
EXPORT_REPORT = "export.json"
#: the packages each format needs beyond torch (the ``[export]`` extra)
FORMAT_PACKAGES = {"onnx": ("onnx", "onnxscript", "onnxruntime"), "torchscript": ()}
CHECK_FRAMES = 50


class ClipModel(nn.Module):
    """``SteeringNet.forward``: (B, T) degrees for (B, T, 3, H, W) clips."""

    def __init__(self, net: SteeringNet):
        super().__init__()
        self.net = net

    def forward(self, clips: Tensor) -> Tensor:
        return self.net(clips)


class FusedClipModel(ClipModel):
    def forward(self, clips: Tensor, maps: Tensor) -> Tensor:
        return self.net(clips, maps)


class SpeedClipModel(ClipModel):
    def forward(self, clips: Tensor, speed: Tensor) -> Tensor:
        return self.net(clips, None, None, speed)


class FusedSpeedClipModel(ClipModel):
    def forward(self, clips: Tensor, maps: Tensor, speed: Tensor) -> Tensor:
        return self.net(clips, maps, None, speed)


_CLIP_MODELS = {
    (False, False): ClipModel,
    (True, False): FusedClipModel,
    (False, True): SpeedClipModel,
    (True, True): FusedSpeedClipModel,
}


def _modules(net: SteeringNet) -> tuple[nn.Module, nn.Module]:
    """The step (the streaming step's own module) and the clip model of ``net``."""
    return step_module(net), _CLIP_MODELS[(net.uses_orientations, net.speed_input)](net)


def _step_args(net: SteeringNet, ex: dict) -> tuple:
    return tuple(ex[n] for n in _names(net)[0])


def _clip_args(net: SteeringNet, ex: dict) -> tuple:
    values = {**ex, "speed": ex["clip_speed"]}
    return tuple(values[n] for n in _names(net)[1])


def example_inputs(net: SteeringNet, batch: int = 1, time: int = 4, seed: int = 0) -> dict:
    """Random network inputs of the right shapes and dtypes (``speed``: (B,) m/s of a step,
    ``clip_speed``: (B, T) of a clip, for a network that reads the speed)."""
    g = torch.Generator().manual_seed(seed)
    h, w = net.encoder.input_size
    out = {
        "frame": torch.randint(0, 256, (batch, 3, h, w), dtype=torch.uint8, generator=g),
        "clips": torch.randint(0, 256, (batch, time, 3, h, w), dtype=torch.uint8, generator=g),
        "maps": torch.rand(batch, 2, h, w, generator=g) * 2 - 1 if net.uses_orientations else None,
    }
    speeds = torch.rand(batch, time, generator=g) * 30 if net.speed_input else None
    out["speed"] = None if speeds is None else speeds[:, 0].contiguous()
    out["clip_speed"] = speeds
    layers, hidden = net.lstm.num_layers, net.lstm.hidden_size
    out["h"] = torch.zeros(layers, batch, hidden)
    out["c"] = torch.zeros(layers, batch, hidden)
    return out


def _names(net: SteeringNet) -> tuple[list[str], list[str]]:
    """The input names of the step (``step_inputs``) and of the clip model."""
    extra = ["maps"] * net.uses_orientations + ["speed"] * net.speed_input
    return step_inputs(net), ["clips", *extra]


def export_onnx(net: SteeringNet, folder: Path) -> dict[str, Path]:
    """Write ``steering_step.onnx`` and ``steering_clip.onnx``; returns their paths."""
    net = net.eval().to(memory_format=torch.contiguous_format)
    ex = example_inputs(net, batch=2, time=3)
    step_names, clip_names = _names(net)
    step_model, clip_model = _modules(net)
    batch, time = torch.export.Dim("batch"), torch.export.Dim("time", min=2)
    paths = {"step": folder / "steering_step.onnx", "clip": folder / "steering_clip.onnx"}
    step_dyn = {
        "frame": {0: batch},
        "maps": {0: batch},
        "speed": {0: batch},
        "h": {1: batch},
        "c": {1: batch},
    }
    torch.onnx.export(
        step_model,
        _step_args(net, ex),
        str(paths["step"]),
        input_names=step_names,
        output_names=["steering_deg", "h_out", "c_out"],
        dynamic_shapes={k: step_dyn[k] for k in step_names},
        dynamo=True,
        verbose=False,
    )
    clip_dyn = {"clips": {0: batch, 1: time}, "maps": {0: batch}, "speed": {0: batch, 1: time}}
    torch.onnx.export(
        clip_model,
        _clip_args(net, ex),
        str(paths["clip"]),
        input_names=clip_names,
        output_names=["steering_deg"],
        dynamic_shapes={k: clip_dyn[k] for k in clip_names},
        dynamo=True,
        verbose=False,
    )
    # the exporter can record the example's sizes in shapes; keep only the named dims
    _name_output_dims(paths["step"], {"steering_deg": ["batch"]})
    _name_output_dims(paths["clip"], {"steering_deg": ["batch", "time"]})
    return paths


def _name_output_dims(path: Path, dims: dict[str, list[str]]) -> None:
    import onnx  # an optional extra (.[export]), and 0.7 s of import time: only when exporting

    model = onnx.load(str(path))
    del model.graph.value_info[:]  # intermediate shapes, some with the example's sizes
    for out in model.graph.output:
        for dim, name in zip(out.type.tensor_type.shape.dim, dims.get(out.name, []), strict=False):
            dim.dim_param = name
    onnx.save(model, str(path))


def export_torchscript(net: SteeringNet, folder: Path) -> dict[str, Path]:
    """Write ``steering_step.pt`` and ``steering_clip.pt`` (``torch.jit.trace``)."""
    net = net.eval()
    ex = example_inputs(net, batch=1, time=4)
    step_model, clip_model = _modules(net)
    paths = {"step": folder / "steering_step.pt", "clip": folder / "steering_clip.pt"}
    # the encoder's shape checks and its batch-1 branch become constants in the trace; both
    # branches compute the same result, so the warnings about them are expected
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        step = torch.jit.trace(step_model, _step_args(net, ex), check_trace=False)
        clip = torch.jit.trace(clip_model, _clip_args(net, ex), check_trace=False)
    for key, module in (("step", step), ("clip", clip)):
        buffer = io.BytesIO()  # torch.jit.save to a file aborts the process on a full disk
        torch.jit.save(module, buffer)
        write_bytes(paths[key], buffer.getbuffer(), "the TorchScript export")
    return paths


# ---------------------------------------------------------------------- checks
def runners(fmt: str, paths: dict[str, Path], net: SteeringNet):
    """``step(frame, maps, h, c, speed=None) -> (pred, h, c)`` and ``clip(clips, maps,
    speed=None) -> pred`` running the exported files (``maps`` None for an RGB network,
    ``speed`` for a network that reads it: (B,) and (B, T) m/s)."""
    step_names, clip_names = _names(net)
    if fmt == "onnx":
        import onnxruntime as ort  # an optional extra (.[export]): only to check ONNX files

        opts = {"providers": ["CPUExecutionProvider"]}
        step_s = ort.InferenceSession(str(paths["step"]), **opts)
        clip_s = ort.InferenceSession(str(paths["clip"]), **opts)

        def run_step(*args):
            out = step_s.run(None, {n: a.numpy() for n, a in zip(step_names, args, strict=True)})
            return tuple(torch.from_numpy(o) for o in out)

        def run_clip(*args):
            feed = {n: a.numpy() for n, a in zip(clip_names, args, strict=True)}
            return torch.from_numpy(clip_s.run(None, feed)[0])

    else:
        run_step = torch.jit.load(str(paths["step"]))
        run_clip = torch.jit.load(str(paths["clip"]))

    def step(frame, maps, h, c, speed=None):
        given = {"frame": frame, "maps": maps, "speed": speed, "h": h, "c": c}
        return run_step(*(given[n] for n in step_names))

    def clip(clips, maps, speed=None):
        given = {"clips": clips, "maps": maps, "speed": speed}
        return run_clip(*(given[n] for n in clip_names))

    return step, clip


def abs_error(pred: Tensor, ref: Tensor) -> float:
    """The largest |pred - ref|, infinity where either holds a NaN or an infinity (Python's
    ``max`` skips a NaN, so a broken export would otherwise read as exact)."""
    diff = (pred.float() - ref.float()).abs()
    return float("inf") if not bool(torch.isfinite(diff).all()) else float(diff.max())


def max_errors(
    net: SteeringNet,
    fmt: str,
    paths: dict[str, Path],
    frames: Tensor | None = None,
    maps: Tensor | None = None,
) -> dict[str, float]:
    """Largest |exported - PyTorch| in degrees: a carried state over ``frames`` (T, 3, H, W)
    uint8 (default: 50 random frames) and random clips (batch 2, 8 frames)."""
    net = net.eval()
    ex = example_inputs(net, batch=1, time=CHECK_FRAMES, seed=1)
    frames = ex["clips"][0] if frames is None else frames
    maps = ex["maps"] if maps is None and net.uses_orientations else maps
    speeds = None
    if net.speed_input:  # one speed per frame (m/s)
        speeds = torch.linspace(0.0, 30.0, len(frames))
    step, clip = runners(fmt, paths, net)
    h, c = ex["h"], ex["c"]
    ref_state = (h, c)
    stream_err = 0.0
    with torch.no_grad():
        for i, f in enumerate(frames):
            speed = None if speeds is None else speeds[i : i + 1]
            ref, ref_state = net.step(f[None], maps, ref_state, speed)
            pred, h, c = step(f[None].contiguous(), maps, h, c, speed)
            stream_err = max(stream_err, abs_error(pred, ref))
        clips = example_inputs(net, batch=2, time=8, seed=2)
        ref = net(clips["clips"], clips["maps"], None, clips["clip_speed"])
        clip_err = abs_error(clip(clips["clips"], clips["maps"], clips["clip_speed"]), ref)
        whole_speed = None if speeds is None else speeds[None]
        whole = net(frames[None], maps, None, whole_speed)
        whole_err = abs_error(clip(frames[None].contiguous(), maps, whole_speed), whole)
    return {
        f"stream_{len(frames)}_frames_deg": stream_err,
        "clip_random_deg": clip_err,
        f"clip_{len(frames)}_frames_deg": whole_err,
    }


def export_checkpoint(
    ckpt: str | Path, out_dir: str | Path, formats=FORMATS, tolerance_deg: float = 1e-4
) -> dict:
    """Export a training checkpoint in ``formats`` into ``out_dir``, check every file, write
    ``export.json``; returns its content. Raises ``ConfigError`` past ``tolerance_deg``."""
    formats = list(formats)
    for fmt in formats:
        if fmt not in FORMATS:
            raise ConfigError(f"formats: {fmt!r} is not valid; choose from: {', '.join(FORMATS)}")
        missing = [m for m in FORMAT_PACKAGES[fmt] if importlib.util.find_spec(m) is None]
        if missing:
            raise ConfigError(
                f"formats=[{fmt}] needs the export extra, which is not installed (missing: "
                f"{', '.join(missing)}): pip install 'steerlab[export]', or export "
                "formats=[torchscript]"
            )
    net, contract = load_steering_checkpoint(ckpt)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out)  # what a killed export left
    step_names, clip_names = _names(net)
    report: dict = {
        "checkpoint": str(Path(ckpt).resolve()),
        "fusion": net.fusion,
        "input": {"height": net.encoder.input_size[0], "width": net.encoder.input_size[1]},
        "lstm": {"layers": net.lstm.num_layers, "hidden": net.lstm.hidden_size},
        "step_inputs": step_names,
        "clip_inputs": clip_names,
        "preprocess": contract.to_dict(),
        "files": {},
    }
    # every file is written and checked in a temporary folder beside them, then moved into
    # place, export.json last: a failed or killed export leaves no file under a final name
    # that is not whole, and export.json only beside files it checked
    tmp = temporary_name(out / "export")
    tmp.mkdir()
    try:
        moved = [_export_format(fmt, net, tmp, tolerance_deg, report) for fmt in formats]
        write_json(tmp / EXPORT_REPORT, report, "the export report")
        for paths in moved:
            for path in paths.values():
                os.replace(path, out / path.name)
        os.replace(tmp / EXPORT_REPORT, out / EXPORT_REPORT)
    except Exception as exc:
        cause = find_write_error(exc)
        if cause is None:
            raise
        raise write_error(cause, out, "the export in", " (nothing was exported)") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return report


def _export_format(fmt: str, net: SteeringNet, folder: Path, tolerance_deg: float, report: dict):
    writers = {"onnx": export_onnx, "torchscript": export_torchscript}
    paths = writers[fmt](net, folder)
    errors = max_errors(net, fmt, paths)
    worst = max(errors.values())
    report["files"][fmt] = {
        "step": paths["step"].name,
        "clip": paths["clip"].name,
        "max_error_deg": errors,
    }
    log.info("%s: %s, %s; max |error| %.2e deg", fmt, *(p.name for p in paths.values()), worst)
    if not worst <= tolerance_deg:
        raise ConfigError(
            f"{fmt} export differs from PyTorch by {worst:.3g} deg (> {tolerance_deg} deg)"
        )
    return paths
