"""The car's speed as a network input (``model.net.speed_input``): the network, the frame cache
and datamodule that carry each frame's speed, the streaming step, the exports and the MLflow
model that take it, the refusals when it is missing, and the fingerprints of the runs from
before it. The command line trains, tests and drives with it in
``test_held_out_camera.test_a_smoke_run_through_the_held_out_camera`` (slow)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from helpers.commands import one_error_line
from helpers.folder_data import make_folder_dataset
from helpers.tiny_nets import NET, sim_trained_preprocess

from steerlab.data.datamodule import SteeringDataModule
from steerlab.data.dataset_sources import FolderSource
from steerlab.errors import ConfigError, DataError
from steerlab.inference.export import export_onnx, export_torchscript, max_errors
from steerlab.inference.predictor import Predictor
from steerlab.inference.pyfunc import raw_frames_prediction
from steerlab.inference.streaming import StreamingStep, step_inputs
from steerlab.models import SteeringNet
from steerlab.models.steering_net import SPEED_SCALE_MPS


def _net(**options) -> SteeringNet:
    torch.manual_seed(0)
    return SteeringNet(speed_input=True, **{**NET, **options}).eval()


def test_the_speed_joins_the_features_before_the_lstm():
    net = _net()
    assert net.lstm.input_size == net.encoder.feature_dim + 1
    clips = torch.randint(0, 256, (2, 5, 3, 66, 200), dtype=torch.uint8)
    slow, fast = torch.full((2, 5), 5.0), torch.full((2, 5), 25.0)
    with torch.no_grad():
        assert not torch.allclose(net(clips, speed=slow), net(clips, speed=fast))
        feats = torch.zeros(3, net.encoder.feature_dim)
        joined = net.with_speed(feats, torch.tensor([0.0, 10.0, 20.0]))
    assert joined[:, -1].tolist() == [0.0, 10.0 / SPEED_SCALE_MPS, 20.0 / SPEED_SCALE_MPS]
    with pytest.raises(ValueError, match="reads the car's speed"):
        net(clips)
    # a network without it is the paper's: features unchanged, the speed ignored
    plain = SteeringNet(**NET)
    assert plain.lstm.input_size == plain.encoder.feature_dim
    assert plain.with_speed(feats, None) is feats


def test_the_stream_of_steps_is_the_clip_with_its_speeds():
    """One frame at a time with the LSTM state carried equals the whole clip at once."""
    net = _net()
    frames = torch.randint(0, 256, (6, 3, 66, 200), dtype=torch.uint8)
    speeds = torch.linspace(3.0, 28.0, 6)
    with torch.no_grad():
        whole = net(frames[None], speed=speeds[None])[0]
        state, steps = None, []
        for f, v in zip(frames, speeds, strict=True):
            pred, state = net.step(f[None], None, state, v[None])
            steps.append(float(pred[0]))
        seq = net.predict_sequence(frames, context=None, speed=speeds)
    assert np.allclose(steps, whole.numpy(), atol=1e-4)
    assert np.allclose(seq.numpy(), whole.numpy(), atol=1e-4)


def test_the_cache_keeps_each_frames_speed_and_the_batches_carry_it(tmp_path):
    root = make_folder_dataset(tmp_path / "rec", {"train": [12], "val": [8], "test": [8]})
    dm = SteeringDataModule(
        FolderSource(root), tmp_path / "cache", seq_len=4, height=20, width=40, speed=True
    )
    dm.prepare_data()
    dm.setup("fit")
    assert np.all(dm.cache.speed_mps == 10.0)  # the helper's frames.csv: 10 m/s throughout
    batch = next(iter(dm.train_dataloader()))
    assert batch["speed"].shape == batch["target"].shape
    assert "speed" in next(iter(dm.test_dataloader()))


def test_a_network_that_reads_the_speed_refuses_frames_without_one(tmp_path):
    root = make_folder_dataset(tmp_path / "rec", {"train": [12], "val": [8], "test": [8]})
    for csv in root.glob("*/*/frames.csv"):  # drop the speed column
        lines = csv.read_text().splitlines()
        col = lines[0].split(",").index("speed_mps")
        rows = [",".join(v for i, v in enumerate(ln.split(",")) if i != col) for ln in lines]
        csv.write_text("\n".join(rows) + "\n")
    dm = SteeringDataModule(FolderSource(root), tmp_path / "cache", height=20, width=40, speed=True)
    dm.prepare_data()
    with pytest.raises(DataError, match="model.net.speed_input=true needs the speed"):
        dm.setup("fit")


def test_the_streaming_step_and_the_mlflow_model_take_the_speed():
    net, contract = _net(), sim_trained_preprocess()
    frames = np.random.default_rng(0).integers(0, 256, (3, 160, 320, 3), dtype=np.uint8)
    speeds = np.array([4.0, 12.0, 30.0])
    step = StreamingStep(net, contract)
    by_hand = [step(rgb, float(v)) for rgb, v in zip(frames, speeds, strict=True)]
    served = raw_frames_prediction(net, contract, frames, speed_mps=speeds)
    assert np.allclose(served, by_hand)
    with pytest.raises(DataError, match="give 'speed_mps'"):
        raw_frames_prediction(net, contract, frames)
    with pytest.raises(DataError, match=r"expected \(3,\) finite speeds"):
        raw_frames_prediction(net, contract, frames, speed_mps=speeds[:2])
    step.reset()
    with pytest.raises(DataError, match="give speed_mps"):
        step(frames[0])
    assert step_inputs(net) == ["frame", "speed", "h", "c"]
    assert step_inputs(_net(fusion="input")) == ["frame", "maps", "speed", "h", "c"]


def test_a_recording_needs_its_speed_given(tmp_path):
    net, contract = _net(), sim_trained_preprocess()
    with pytest.raises(ConfigError, match="speed_mps is required"):
        Predictor(net, contract)
    with pytest.raises(ConfigError, match="speed_mps=-1.0 must be a number >= 0"):
        Predictor(net, contract, speed_mps=-1.0)
    predictor = Predictor(net, contract, speed_mps=12.0)
    rgb = np.zeros((160, 320, 3), np.uint8)
    predictor.check_size(320, 160)
    assert np.isfinite(predictor(rgb))


@pytest.mark.parametrize("fusion", ["none", "input"])
def test_the_exports_take_the_speed_and_match_pytorch(tmp_path, fusion):
    pytest.importorskip("onnxruntime")
    net = _net(fusion=fusion)
    for fmt, export in (("onnx", export_onnx), ("torchscript", export_torchscript)):
        folder = tmp_path / fmt
        folder.mkdir()
        errors = max_errors(net, fmt, export(net, folder))
        assert max(errors.values()) < 1e-3, (fmt, errors)


def test_the_predict_command_refuses_a_speed_network_without_speed_mps(cli, tmp_path):
    from steerlab.runs.checkpoints import save_steering_checkpoint

    ckpt = tmp_path / "speed.ckpt"
    save_steering_checkpoint(_net(), {**NET, "speed_input": True}, sim_trained_preprocess(), ckpt)
    video = tmp_path / "frames"
    video.mkdir()
    import cv2

    cv2.imwrite(str(video / "0.png"), np.zeros((160, 320, 3), np.uint8))
    line = one_error_line(cli("predict", f"ckpt={ckpt}", f"source={video}"), "speed_mps")
    assert "model.net.speed_input=true" in line


def test_the_option_at_its_neutral_value_keeps_the_fingerprints_of_older_runs(train_cfg):
    """A config from before the option (no ``model.net.speed_input``) and one with it false
    have the same results and resume fingerprints; true is another config."""
    from omegaconf import open_dict

    from steerlab.cli.training_plan import results_fingerprint, run_fingerprint
    from steerlab.runs.fingerprints import fingerprint_hash

    def fingerprints(cfg):
        return results_fingerprint(cfg), fingerprint_hash(run_fingerprint(cfg))

    assert train_cfg.model.net.speed_input is False
    now = fingerprints(train_cfg)
    older = train_cfg.copy()
    with open_dict(older):
        del older.model.net["speed_input"]
    assert fingerprints(older) == now
    train_cfg.model.net.speed_input = True
    assert all(a != b for a, b in zip(fingerprints(train_cfg), now, strict=True))
