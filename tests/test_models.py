"""PilotNet encoder shapes, fusion points and the temporal contract of SteeringNet."""

import pytest
import torch

from steerlab.errors import ConfigError
from steerlab.models import (
    FUSIONS,
    EncoderConfig,
    PilotNetEncoder,
    SteeringNet,
    conv_output_sizes,
)


def frames(*shape):
    return torch.randint(
        0, 256, shape, dtype=torch.uint8, generator=torch.Generator().manual_seed(0)
    )


def test_conv_sizes_match_the_reference_table():
    assert conv_output_sizes(66, 200) == [(31, 98), (14, 47), (5, 22), (3, 20), (1, 18)]


@pytest.mark.parametrize("fusion", FUSIONS)
def test_fusion_adds_two_channels_where_configured(fusion):
    enc = PilotNetEncoder(fusion=fusion)
    in_channels = [seq[0].in_channels for seq in enc.convs]
    expected = [3, 24, 36, 48, 64]
    k = FUSIONS.index(fusion) - 1  # maps join the input of conv k+1
    if 0 <= k < 5:
        expected[k] += 2
    assert in_channels == expected
    fc_in = enc.head[1].in_features
    assert fc_in == (66 if fusion == "conv5" else 64) * 18
    x = frames(6, 3, 66, 200)
    maps = torch.randn(2, 2, 66, 200)
    assert enc(x, maps).shape == (6, 1024)


def test_orientation_maps_change_the_output_only_when_fused():
    x = frames(2, 3, 66, 200)
    m1, m2 = torch.zeros(1, 2, 66, 200), torch.ones(1, 2, 66, 200)
    torch.manual_seed(0)
    fused = PilotNetEncoder(fusion="conv3").eval()
    assert not torch.allclose(fused(x, m1), fused(x, m2))
    plain = PilotNetEncoder(fusion="none").eval()
    assert torch.equal(plain(x, m1), plain(x, m2))
    with pytest.raises(ValueError, match="needs orientation maps"):
        fused(x)


@pytest.mark.parametrize("fusion", ["input", "conv1", "conv3", "conv4"])
def test_one_map_per_frame_equals_a_map_shared_by_frames(fusion):
    """Batch 1 (the deployment step) concatenates; several frames per map share the map's
    share of the convolution. Both compute conv(cat(x, maps))."""
    torch.manual_seed(0)
    enc = PilotNetEncoder(fusion=fusion).eval()
    x = frames(3, 3, 66, 200)
    maps = torch.randn(1, 2, 66, 200)
    with torch.no_grad():
        shared = enc(x, maps)  # 3 frames, one map
        single = torch.cat([enc(x[i : i + 1], maps) for i in range(3)])
    assert torch.allclose(shared, single, atol=1e-4)


def test_released_variant_has_batch_norm_and_no_fc():
    enc = PilotNetEncoder(batch_norm=True, fc_dim=None)
    assert isinstance(enc.convs[0][1], torch.nn.BatchNorm2d)
    assert enc.feature_dim == 64 * 18
    assert not any(isinstance(m, torch.nn.Linear) for m in enc.head)


def test_bad_options_name_the_choices():
    with pytest.raises(ConfigError, match="fusion='conv6'.*none, input, conv1"):
        PilotNetEncoder(fusion="conv6")
    with pytest.raises(ConfigError, match="^activation='gelu'.*relu, elu"):
        PilotNetEncoder(activation="gelu")


def test_encoder_options_as_a_config_or_as_keywords_build_the_same_weights():
    options = {"fusion": "conv2", "batch_norm": True, "fc_dim": 64, "dropout": 0.1}
    config = EncoderConfig(**options)
    nets = []
    for args, kwargs in (((config,), {}), ((), options), ((EncoderConfig(fc_dim=8),), options)):
        torch.manual_seed(3)
        nets.append(SteeringNet(*args, lstm_hidden=8, **kwargs))
    assert all(n.encoder.config == config for n in nets)  # keywords replace the config's values
    weights = [n.state_dict() for n in nets]
    assert weights[0].keys() == weights[1].keys() == weights[2].keys()
    assert all(torch.equal(weights[0][k], w[k]) for w in weights[1:] for k in weights[0])
    with pytest.raises(TypeError):
        SteeringNet(lstm_hiden=8)  # a misspelt option is no encoder option either


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return SteeringNet(fusion="input", lstm_hidden=32).eval()


def test_clip_forward_predicts_every_step_causally(net):
    clip = frames(2, 10, 3, 66, 200)
    maps = torch.randn(2, 2, 66, 200)
    out = net(clip, maps)
    assert out.shape == (2, 10)
    changed = clip.clone()
    changed[:, 7:] = 0  # the future must not change the past
    out2 = net(changed, maps)
    assert torch.allclose(out[:, :7], out2[:, :7], atol=1e-6)
    assert not torch.allclose(out[:, 7:], out2[:, 7:])


def test_predict_sequence_windowed_matches_clip_forward_and_encodes_once(net):
    seq = frames(40, 3, 66, 200)
    maps = torch.randn(2, 66, 200)
    calls = []
    hook = net.encoder.register_forward_hook(lambda m, i, o: calls.append(o.shape[0]))
    pred = net.predict_sequence(seq, maps, context=16, chunk=7)
    hook.remove()
    assert pred.shape == (40,)
    assert sum(calls) == 40  # every frame encoded exactly once
    for t in (0, 5, 15, 16, 39):
        lo = max(0, t - 15)
        ref = net(seq[lo : t + 1][None], maps[None])[0, -1]
        assert pred[t].item() == pytest.approx(ref.item(), abs=1e-5)


def test_stateful_prediction_equals_streaming_steps(net):
    seq = frames(12, 3, 66, 200)
    maps = torch.randn(2, 66, 200)
    whole = net.predict_sequence(seq, maps, context=None)
    state, stream = None, []
    with torch.no_grad():
        for f in seq:
            p, state = net.step(f[None], maps[None], state)
            stream.append(p.item())
    assert whole.tolist() == pytest.approx(stream, abs=1e-5)
    assert whole.tolist() == pytest.approx(net(seq[None], maps[None])[0].tolist(), abs=1e-5)


def test_output_is_scaled_to_degrees():
    torch.manual_seed(0)
    a = SteeringNet(output_scale_deg=1.0, lstm_hidden=8).eval()
    torch.manual_seed(0)
    b = SteeringNet(output_scale_deg=10.0, lstm_hidden=8).eval()
    x = frames(1, 3, 3, 66, 200)
    assert torch.allclose(a(x) * 10, b(x), atol=1e-5)


def test_kaiming_init_keeps_frames_apart():
    """PyTorch's default init makes features of different frames nearly identical."""
    x = frames(16, 3, 66, 200)
    spread = {}
    for init in ("kaiming", "torch"):
        torch.manual_seed(0)
        enc = PilotNetEncoder(init=init).eval()
        with torch.no_grad():
            spread[init] = enc(x).std(0).mean().item()
    assert spread["kaiming"] > 20 * spread["torch"]


def test_feature_norm_option():
    net = SteeringNet(feature_norm="layer", lstm_hidden=8).eval()
    feats = net.encode(frames(4, 3, 66, 200))
    assert feats.mean(-1).abs().max() < 1e-4  # LayerNorm: each frame's features centred
    with pytest.raises(ConfigError, match="^feature_norm='batch'.*none, layer"):
        SteeringNet(feature_norm="batch")


@pytest.mark.parametrize("fusion", ["input", "conv2", "conv4", "conv5"])
@pytest.mark.parametrize("batch_norm", [False, True])
def test_fused_conv_equals_explicit_concatenation(fusion, batch_norm):
    """The per-camera map term must give exactly what concatenating per frame gives."""
    torch.manual_seed(0)
    enc = PilotNetEncoder(fusion=fusion, batch_norm=batch_norm).eval()
    x = frames(6, 3, 66, 200)
    maps = torch.randn(2, 2, 66, 200)  # 2 cameras, 3 frames each
    per_frame = maps.repeat_interleave(3, dim=0)
    h = x.float() / 127.5 - 1.0
    k = FUSIONS.index(fusion) - 1
    for i, block in enumerate(enc.convs):
        if i == k:
            m = torch.nn.functional.interpolate(per_frame, size=h.shape[-2:], mode="bilinear")
            h = torch.cat([h, m], dim=1)
        h = block(h)
    if k == 5:
        m = torch.nn.functional.interpolate(per_frame, size=h.shape[-2:], mode="bilinear")
        h = torch.cat([h, m], dim=1)
    want = enc.head(h)
    got = enc(x, maps)
    assert torch.allclose(got, want, atol=1e-4, rtol=1e-4)
