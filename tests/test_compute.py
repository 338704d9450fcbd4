"""trainer.precision: auto, thread settings, and the numerics of the speed options (channels_last,
bfloat16 autocast, the one-step LSTM, fused Adam)."""

import platform
import sys

import pytest
import torch

from steerlab.errors import ConfigError
from steerlab.models import SteeringNet
from steerlab.training import compute
from steerlab.training.compute import keep_freed_memory, resolve_precision, set_threads
from steerlab.training.module import SteeringModule


def frames(*shape, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, shape, dtype=torch.uint8, generator=g)


@pytest.mark.parametrize(("native", "expected"), [(True, "bf16-mixed"), (False, "32-true")])
def test_auto_precision_on_cpu_follows_native_bf16(monkeypatch, native, expected):
    monkeypatch.setattr(compute, "cpu_has_native_bf16", lambda: native)
    assert resolve_precision("auto", "cpu") == expected


def test_explicit_precision_is_kept_and_gpu_without_cuda_falls_back(monkeypatch):
    assert resolve_precision("32-true", "cpu") == "32-true"
    assert resolve_precision(16, "gpu") == "16"
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_precision("auto", "gpu") == "32-true"
    monkeypatch.setattr(compute, "cpu_has_native_bf16", lambda: False)
    assert resolve_precision("auto", "auto") == "32-true"  # auto accelerator without a GPU: CPU


def test_native_bf16_check_answers_a_bool():
    assert isinstance(compute.cpu_has_native_bf16(), bool)


def test_threads_are_set_and_bad_values_named():
    before = torch.get_num_threads()
    try:
        assert set_threads(1) == 1
        assert set_threads(None) == 1  # None keeps what is set
    finally:
        torch.set_num_threads(before)
    with pytest.raises(ConfigError, match="^threads=0") as err:  # the command: compute.threads
        set_threads(0)
    assert err.value.keys == ("threads",)


@pytest.mark.parametrize("fusion", ["none", "input", "conv3", "conv5"])
def test_channels_last_gives_the_same_predictions(fusion):
    torch.manual_seed(0)
    a = SteeringNet(fusion=fusion, lstm_hidden=16).eval()
    b = SteeringNet(fusion=fusion, lstm_hidden=16).eval()
    b.load_state_dict(a.state_dict())
    b.to(memory_format=torch.channels_last)
    assert b.encoder.convs[1][0].weight.is_contiguous(memory_format=torch.channels_last)
    clip = frames(2, 5, 3, 66, 200)
    maps = torch.randn(2, 2, 66, 200)
    with torch.no_grad():
        assert torch.allclose(a(clip, maps), b(clip, maps), atol=1e-4)
        pa = a.predict_sequence(clip[0], maps[0], context=3)
        pb = b.predict_sequence(clip[0], maps[0], context=3)
    assert torch.allclose(pa, pb, atol=1e-4)


def test_lstm_step_equals_nn_lstm_for_two_layers():
    torch.manual_seed(0)
    net = SteeringNet(lstm_hidden=8, lstm_layers=2).eval()
    feats = torch.randn(3, 6, net.encoder.feature_dim)
    with torch.no_grad():
        ref, (h_ref, c_ref) = net.lstm(feats)
        state, outs = None, []
        for t in range(6):
            out, state = net.lstm_step(feats[:, t], state)
            outs.append(out)
    assert torch.allclose(torch.stack(outs, 1), ref, atol=1e-6)
    assert state[0].shape == (2, 3, 8)
    assert torch.allclose(state[0], h_ref, atol=1e-6)
    assert torch.allclose(state[1], c_ref, atol=1e-6)


def test_bf16_autocast_keeps_the_lstm_and_predictions_in_float32():
    torch.manual_seed(0)
    net = SteeringNet(lstm_hidden=32).eval()
    clip = frames(2, 8, 3, 66, 200)
    with torch.no_grad():
        exact = net(clip)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            mixed = net(clip)
            step, state = net.step(clip[:, 0])
    assert mixed.dtype == torch.float32
    assert step.dtype == torch.float32 and state[0].dtype == torch.float32
    # bfloat16 keeps 8 significant bits in the convolutions: this net's predictions (spread
    # 1 deg) move by at most 0.05 deg, far below the 5-degree tolerance of the accuracy metric
    tol = 0.05 * float(exact.std()) + 0.05
    assert float((mixed - exact).abs().max()) < tol
    assert step.tolist() == pytest.approx(mixed[:, 0].tolist(), abs=tol)


def test_bf16_training_step_gives_float32_gradients():
    torch.manual_seed(0)
    net = SteeringNet(lstm_hidden=16)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        pred = net(frames(2, 4, 3, 66, 200))
    loss = (pred - 1.0).pow(2).mean()
    loss.backward()
    for name, p in net.named_parameters():
        assert p.grad is not None and p.grad.dtype == torch.float32, name
        assert torch.isfinite(p.grad).all(), name


def test_module_uses_channels_last_and_fused_adam_on_cpu():
    # no schedule: the frames per step need a trainer
    module = SteeringModule(
        net={"lstm_hidden": 8},
        scheduler={"every_frames": None, "warmup_steps": 0},
        channels_last=True,
    )
    assert module.net.encoder.convs[0][0].weight.is_contiguous(memory_format=torch.channels_last)
    opt = module.configure_optimizers()
    opt = opt["optimizer"] if isinstance(opt, dict) else opt
    assert opt.defaults["fused"] is True


@pytest.mark.skipif(
    not (sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"),
    reason="mallopt is glibc's",
)
def test_keep_freed_memory_sets_glibcs_thresholds_and_can_be_turned_off():
    assert keep_freed_memory(True) is True  # both mallopt calls took
    assert keep_freed_memory(False) is False  # off: nothing is set
