"""ONNX and TorchScript export: the exported models match PyTorch within 1e-4 degrees on random
and simulator frames, with the LSTM state carried over 50 frames; dynamic batch and clip length;
the command line."""

import json

import numpy as np
import pytest
import torch
from helpers.commands import run_command

from steerlab.data.camera import Crop
from steerlab.data.frame_contract import FrameContract
from steerlab.errors import ConfigError
from steerlab.evaluation.closed_loop import drive_seed, drive_world
from steerlab.inference.export import export_checkpoint, max_errors, runners
from steerlab.inference.streaming import StreamingStep
from steerlab.sim import SimConfig

pytest.importorskip("onnxruntime")
PRE = FrameContract(Crop(top=56, bottom=128), 66, 200, raw_size=(320, 160))
TOL_DEG = 1e-4


@pytest.fixture(scope="module", params=["none", "conv3"])
def exported(request, tmp_path_factory, tiny_checkpoints):
    ckpt, net = tiny_checkpoints.get(request.param, PRE)
    out = tmp_path_factory.mktemp(f"export_{request.param}") / "out"
    return net, out, export_checkpoint(ckpt, out)


@pytest.fixture(scope="module")
def drive():
    """50 consecutive camera frames of an expert drive and the camera (rendered once)."""
    world = drive_world(SimConfig(), drive_seed(0, "rural", 3), 200.0)
    images = []
    for _ in range(50):
        images.append(world.observe())
        world.step(world.expert_steering())
    return images, world.rig.intrinsics


def simulator_frames(net, drive):
    """The ``drive``'s frames and the camera's maps, prepared by the streaming step (the
    exported models' inputs)."""
    images, intrinsics = drive
    stream = StreamingStep(net, PRE)
    stream.set_camera(intrinsics)
    frames = [stream.network_input(img)[0] for img in images]
    maps = stream.maps
    return torch.stack(frames).contiguous(), (maps.contiguous() if maps is not None else None)


def test_export_writes_both_models_in_both_formats_and_reports_errors(exported):
    net, out, report = exported
    for name in ("steering_step.onnx", "steering_clip.onnx", "steering_step.pt", "export.json"):
        assert (out / name).is_file(), name
    on_disk = json.loads((out / "export.json").read_text())
    assert on_disk["fusion"] == net.fusion
    assert on_disk["preprocess"] == PRE.to_dict()  # the contract, unchanged
    assert on_disk["preprocess"]["crop"] == {"top": 56, "bottom": 128, "left": 0, "right": 320}
    assert ("maps" in on_disk["step_inputs"]) == net.uses_orientations
    for fmt in ("onnx", "torchscript"):
        errors = on_disk["files"][fmt]["max_error_deg"]
        assert set(errors) == {"stream_50_frames_deg", "clip_random_deg", "clip_50_frames_deg"}
        assert max(errors.values()) < TOL_DEG


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
def test_exported_models_match_pytorch_on_simulator_frames(exported, drive, fmt):
    net, out, _ = exported
    frames, maps = simulator_frames(net.to(memory_format=torch.contiguous_format), drive)
    paths = {"step": out / f"steering_step.{'onnx' if fmt == 'onnx' else 'pt'}"}
    paths["clip"] = out / f"steering_clip.{'onnx' if fmt == 'onnx' else 'pt'}"
    errors = max_errors(net, fmt, paths, frames=frames, maps=maps)
    assert max(errors.values()) < TOL_DEG, errors
    # the check is not vacuous: the predictions move over the drive
    with torch.no_grad():
        pred = net(frames[None], maps)[0]
    assert float(pred.std()) > 0


def test_onnx_batch_and_clip_length_are_dynamic(exported):
    net, out, _ = exported
    step, clip = runners(
        "onnx", {"step": out / "steering_step.onnx", "clip": out / "steering_clip.onnx"}, net
    )
    g = torch.Generator().manual_seed(5)
    clips = torch.randint(0, 256, (3, 5, 3, 66, 200), dtype=torch.uint8, generator=g)
    maps = torch.rand(3, 2, 66, 200, generator=g) if net.uses_orientations else None
    got = clip(clips, maps)
    assert tuple(got.shape) == (3, 5)
    with torch.no_grad():
        assert np.allclose(got.numpy(), net(clips, maps).numpy(), atol=TOL_DEG)
    h = torch.zeros(1, 3, 16)
    pred, h2, c2 = step(clips[:, 0].contiguous(), maps, h, h.clone())
    assert tuple(pred.shape) == (3,) and tuple(h2.shape) == (1, 3, 16)


def test_bad_format_and_missing_checkpoint_are_named(tmp_path, tiny_checkpoints):
    ckpt, _ = tiny_checkpoints.get("none", PRE)
    with pytest.raises(ConfigError, match="formats: 'tflite' is not valid; choose from: onnx"):
        export_checkpoint(ckpt, tmp_path / "o", formats=["tflite"])
    with pytest.raises(ConfigError, match="no such checkpoint"):
        export_checkpoint(tmp_path / "nope.ckpt", tmp_path / "o")


@pytest.mark.slow
def test_export_command_line(tmp_path, tiny_checkpoints):
    ckpt, _ = tiny_checkpoints.get("input", PRE)
    run = run_command("export", tmp_path, f"ckpt={ckpt}", "formats=[onnx]", timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "max |error|" in run.stdout
    (report,) = (tmp_path / "outputs" / "export").glob("*/export.json")
    assert set(json.loads(report.read_text())["files"]) == {"onnx"}
    bad = run_command("export", tmp_path, f"ckpt={tmp_path / 'x.ckpt'}")
    assert bad.returncode != 0
    assert "no such checkpoint" in bad.stderr + bad.stdout
    assert "Traceback" not in bad.stderr
