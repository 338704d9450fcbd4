"""Closed-loop driving: the metrics against hand-computed values, interventions, the baselines,
the model policy's input and state, safe checkpoint loading and the MP4 writer."""

from __future__ import annotations

import os
import pickle

import cv2
import numpy as np
import pytest
import torch

from steerlab.data.cache import crop_resize_bgr, network_frame
from steerlab.data.camera import Crop
from steerlab.data.frame_contract import FrameContract
from steerlab.data.sequence import Sequence
from steerlab.display.video import DriveVideo, mp4_frame_count
from steerlab.errors import ConfigError
from steerlab.evaluation.closed_loop import (
    EpisodeResult,
    ExpertPolicy,
    InterventionRule,
    ModelPolicy,
    ZeroPolicy,
    drive_episode,
    drive_seed,
    drive_world,
    summarise,
)
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import load_steering_checkpoint
from steerlab.sim import Road, SimConfig, SimWorld, sequence_seed
from steerlab.sim.road import CrossSection
from steerlab.sim.scenario import SCENARIOS
from steerlab.sim.scene import Obstacle, Scene


def _episode(n=600, events=(), in_control=None, commands=None, dt=0.1):
    s = np.arange(n, dtype=float)  # 1 m per frame: 10 m/s
    return EpisodeResult(
        policy="p",
        scenario="rural",
        seed=0,
        dt_s=dt,
        time_s=np.arange(n) * dt,
        s_m=s,
        x_m=s,
        y_m=np.zeros(n),
        path_error_m=np.where(np.arange(n) % 2 == 0, 0.2, -0.4),
        command_deg=np.zeros(n) if commands is None else np.asarray(commands, float),
        expert_deg=np.zeros(n),
        applied_deg=np.zeros(n),
        in_control=np.ones(n, bool) if in_control is None else np.asarray(in_control),
        events=list(events),
    )


def test_metrics_by_hand():
    # 600 frames at 10 Hz = 60 s, 599 m; two interventions (one a collision)
    ep = _episode(events=[(100, "lane"), (300, "collision")])
    m = summarise([ep])
    assert m["km"] == pytest.approx(0.599)
    assert m["interventions"] == 2 and m["collisions"] == 1 and m["lane_departures"] == 1
    assert m["interventions_per_km"] == pytest.approx(2 / 0.599)
    assert m["autonomy"] == pytest.approx(1 - 2 * 6 / 60)  # PilotNet: 1 - N * 6 s / elapsed
    assert m["mean_abs_lateral_m"] == pytest.approx(0.3)
    assert m["max_abs_lateral_m"] == pytest.approx(0.4)
    assert m["elapsed_s"] == pytest.approx(60.0)


def test_autonomy_is_floored_at_zero():
    ep = _episode(n=100, events=[(i, "lane") for i in range(0, 100, 10)])  # 10 in 10 s
    assert summarise([ep])["autonomy"] == 0.0


def test_whiteness_by_hand_over_controlled_frames_only():
    # commands 0, 1, 3, 6 deg at 10 Hz: rates 10, 20, 30 deg/s; the last step is a takeover
    ep = _episode(n=4, commands=[0, 1, 3, 6], in_control=[True, True, True, False])
    # only the rate pairs with both frames under control: 10 and 20 deg/s
    assert summarise([ep])["whiteness_deg_s"] == pytest.approx(np.sqrt((100 + 400) / 2))
    # lateral error only over the frames the policy steered: |0.2|, |-0.4|, |0.2|
    assert summarise([ep])["mean_abs_lateral_m"] == pytest.approx(0.8 / 3)


def test_on_policy_accuracy_by_hand_over_controlled_frames_only():
    # the policy asks 0, 4.9, 5, 9 deg where the expert asks 0, 0, 0, 20: errors 0, 4.9, 5, 11;
    # within 5 deg strictly (as acc@5): 0 and 4.9. The last frame is a takeover: not counted.
    ep = _episode(n=5, commands=[0, 4.9, 5, 9, 0], in_control=[True, True, True, True, False])
    ep.expert_deg[:] = [0, 0, 0, 20, 30]
    assert summarise([ep])["on_policy_acc_5deg"] == pytest.approx(2 / 4)
    # over two episodes: frame-weighted (2 of 4 and 3 of 3 frames)
    assert summarise([ep, _episode(n=3)])["on_policy_acc_5deg"] == pytest.approx(5 / 7)


def test_on_policy_accuracy_per_expert_command_bucket_by_hand():
    # expert 0, 0, 0, 20 under control (30 is a takeover): bucket 0-5 holds errors 0, 4.9, 5
    # (2 of 3 within), 5-20 none (NaN, never 0 %), 20-inf the error 11 (0 of 1)
    ep = _episode(n=5, commands=[0, 4.9, 5, 9, 0], in_control=[True, True, True, True, False])
    ep.expert_deg[:] = [0, 0, 0, 20, 30]
    m = summarise([ep])
    assert m["on_policy_acc_5deg_y0-5"] == pytest.approx(2 / 3)
    assert np.isnan(m["on_policy_acc_5deg_y5-20"])
    assert m["on_policy_acc_5deg_y20-inf"] == 0.0
    # a negative command counts by its size: -25 deg is in the 20-inf bucket
    ep.expert_deg[:] = [0, 0, 0, -25, 30]
    ep.command_deg[:] = [0, 4.9, 5, -22, 0]
    assert summarise([ep])["on_policy_acc_5deg_y20-inf"] == 1.0


def test_summary_of_several_episodes_sums_and_weights():
    a = _episode(n=600, events=[(5, "lane")])
    b = _episode(n=300)
    m = summarise([a, b])
    assert m["km"] == pytest.approx(0.599 + 0.299)
    assert m["autonomy"] == pytest.approx(1 - 6 / 90)
    assert m["interventions_per_km"] == pytest.approx(1 / 0.898)


def test_intervention_rule_is_validated():
    with pytest.raises(ConfigError, match="max_path_error_m"):
        InterventionRule(max_path_error_m=0)
    with pytest.raises(ConfigError, match="takeover_s"):
        InterventionRule(takeover_s=-1)


def test_drive_seeds_are_held_out_and_distinct():
    seeds = {drive_seed(0, sc, ep) for sc in SCENARIOS for ep in range(3)}
    assert len(seeds) == len(SCENARIOS) * 3
    data = {sequence_seed(0, split, i) for split in ("train", "val", "test") for i in range(200)}
    assert not seeds & data
    assert drive_seed(0, "urban", 1) == drive_seed(0, "urban", 1)


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_expert_drives_every_scenario_without_interventions(scenario):
    cfg = SimConfig(scenario=scenario)
    for ep in range(2):
        world = drive_world(cfg, drive_seed(0, scenario, ep), 800.0)
        res = drive_episode(world, ExpertPolicy(), 800.0)
        assert res.interventions == 0, res.events
        m = res.metrics()
        assert m["km"] == pytest.approx(0.8, abs=0.02)
        assert m["max_abs_lateral_m"] < 0.9
        assert m["autonomy"] == 1.0


@pytest.mark.parametrize("scenario", ["rural", "urban", "obstacles"])
def test_zero_steering_needs_interventions_on_curved_scenarios(scenario):
    cfg = SimConfig(scenario=scenario)
    total = 0
    for ep in range(2):
        world = drive_world(cfg, drive_seed(0, scenario, ep), 800.0)
        res = drive_episode(world, ZeroPolicy(), 800.0)
        total += res.interventions
        assert np.all(res.command_deg == 0)
    assert total > 0


def test_zero_steering_on_a_curve_departs_then_the_virtual_driver_takes_over():
    road = Road.arc(120.0, length_m=900.0, straight_m=60.0)
    world = SimWorld(SimConfig(), seed=0, road_length_m=900.0)
    world.reset(road=road, lateral_offset_m=0.0, heading_error_deg=0.0)
    rule = InterventionRule(max_path_error_m=1.0, takeover_s=3.0)
    res = drive_episode(world, ZeroPolicy(), 400.0, rule)
    assert res.interventions >= 2
    first = res.events[0][0]
    # after the event the expert steers for 3 s (30 frames): applied = expert there
    take = slice(first, first + 30)
    assert not res.in_control[take].any()
    assert np.allclose(res.applied_deg[take], res.expert_deg[take])
    assert res.in_control[first + 30]
    # the car was put back on the path: the error right after the event is small
    assert abs(res.path_error_m[first]) < 0.2
    assert all(kind == "lane" for _, kind in res.events)


def test_collision_counts_as_an_intervention_and_the_car_is_put_past_the_obstacle():
    road = Road.straight(900.0)
    box = Obstacle("stalled_car", 120.0, 1.75, 4.5, 1.8, 1.5, (0.5, 0.1, 0.1))
    scene = Scene(road, CrossSection(3.5), [box], design_speed_mps=20.0)
    world = SimWorld(SimConfig(), seed=0, road_length_m=900.0)
    world.reset(lateral_offset_m=0.0, heading_error_deg=0.0, scene=scene)
    # a lenient lane rule so that the obstacle, not the path, triggers the intervention; 250 m:
    # the takeover hands back mid-way through the return to the lane, and zero steering then
    # drifts off along that heading (10 m off the path 150 m later)
    res = drive_episode(world, ZeroPolicy(), 250.0, InterventionRule(max_path_error_m=10.0))
    assert [k for _, k in res.events] == ["collision"]
    m = res.metrics()
    assert m["collisions"] == 1 and m["lane_departures"] == 0


def _tiny_net(fusion="input"):
    torch.manual_seed(0)
    return SteeringNet(fusion=fusion, lstm_hidden=8, fc_dim=16).eval()


def test_model_policy_input_is_the_training_frame():
    world = drive_world(SimConfig(), drive_seed(0, "rural", 0), 100.0)
    crop = {"top": 56, "bottom": 128, "left": 0, "right": 320}
    contract = FrameContract(Crop(**crop), 66, 200, raw_size=(320, 160))
    policy = ModelPolicy(_tiny_net(), contract, jpeg_quality=0)
    policy.reset(world)
    img = world.observe()
    seq = Sequence(
        name="x",
        split="test",
        image_paths=[],
        timestamps_s=np.zeros(0),
        steering_deg=np.zeros(0),
        intrinsics=world.rig.intrinsics,
        crop=Crop(**crop),
    )
    expected = network_frame(np.ascontiguousarray(img[..., ::-1]), seq, 66, 200, 3)  # INTER_AREA
    got = policy.stream.network_input(img)[0].numpy()
    assert got.dtype == np.uint8 and np.array_equal(got, expected)


def test_model_policy_jpeg_round_trip_is_the_training_frames():
    """``jpeg_quality`` > 0: the frame goes through a JPEG file as the simulator's training frames
    did (BGR, OpenCV's encoder), then the cache's crop and resize."""
    world = drive_world(SimConfig(), drive_seed(0, "rural", 0), 100.0)
    crop = {"top": 56, "bottom": 128}
    policy = ModelPolicy(_tiny_net(), FrameContract(Crop(**crop), 66, 200), jpeg_quality=80)
    policy.reset(world)
    img = world.observe()
    _, buf = cv2.imencode(
        ".jpg", np.ascontiguousarray(img[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 80]
    )
    expected = crop_resize_bgr(cv2.imdecode(buf, cv2.IMREAD_COLOR), Crop(**crop), 66, 200, 3)
    got = policy.stream.network_input(img)[0].numpy()
    assert np.array_equal(got, expected)
    plain = crop_resize_bgr(np.ascontiguousarray(img[..., ::-1]), Crop(**crop), 66, 200, 3)
    assert not np.array_equal(got, plain)  # the round trip changes pixels: the check is not vacuous


@pytest.mark.parametrize("context", [None, 4])
def test_model_policy_matches_causal_sequence_prediction(context):
    world = drive_world(SimConfig(), drive_seed(0, "rural", 1), 100.0)
    contract = FrameContract(Crop(top=56, bottom=128), 66, 200, raw_size=(320, 160))
    net = _tiny_net("conv3")
    policy = ModelPolicy(net, contract, context=context, jpeg_quality=0)
    policy.reset(world)
    images = []
    preds = []
    for _ in range(10):
        img = world.observe()
        images.append(policy.stream.network_input(img)[0])
        preds.append(policy.act(world, img))
        world.step(world.expert_steering())
    frames = torch.stack(images)
    ref = net.predict_sequence(frames, policy.stream.maps[0], context=context)
    assert np.allclose(preds, ref.numpy(), atol=1e-4)


def _save_checkpoint(path, net, preprocess):
    ckpt = {
        "state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
        "hyper_parameters": {
            "net": {"fusion": "input", "lstm_hidden": 8, "fc_dim": 16},
            "preprocess": preprocess,
        },
    }
    torch.save(ckpt, path)


def test_checkpoint_round_trip(tmp_path):
    net = _tiny_net()
    sim = {"width": 320, "height": 160, "scenario": "rural"}
    contract = FrameContract(Crop(top=56), 66, 200, (320, 160), dataset="sim", sim=sim)
    _save_checkpoint(tmp_path / "a.ckpt", net, contract.to_dict())
    loaded, got = load_steering_checkpoint(tmp_path / "a.ckpt")
    assert isinstance(got, FrameContract) and got == contract
    assert got.crop == Crop(top=56, bottom=160, left=0, right=320)  # absolute pixels of 320x160
    for k, v in net.state_dict().items():
        assert torch.equal(v, loaded.state_dict()[k])


def test_an_older_checkpoints_preprocess_gets_the_defaults(tmp_path):
    """A checkpoint written before ``raw_size`` and ``color`` were stored: the simulator
    config's size when it has one, else unknown (the crop kept as given)."""
    pre = {"dataset": "sim", "crop": {"top": 56}, "height": 66, "width": 200}
    _save_checkpoint(tmp_path / "a.ckpt", _tiny_net(), pre)
    _, got = load_steering_checkpoint(tmp_path / "a.ckpt")
    assert got == FrameContract(Crop(top=56), 66, 200, None, dataset="sim")
    _save_checkpoint(
        tmp_path / "b.ckpt", _tiny_net(), {**pre, "sim": {"width": 320, "height": 160}}
    )
    assert load_steering_checkpoint(tmp_path / "b.ckpt")[1].raw_size == (320, 160)


@pytest.mark.parametrize(
    "pre, message",
    [
        (None, "records no frame contract"),
        ({"crop": {"top": 56}, "jpeg": 3}, r"preprocess has unknown keys \['jpeg'\]"),
        (
            {"crop": {"top": 200}, "raw_size": [320, 160]},
            "preprocess.crop=.* does not fit a 320x160",
        ),
        ({"height": 60, "width": 200}, "network input is 200x60 but the network takes 200x66"),
    ],
)
def test_a_checkpoint_without_a_valid_contract_is_named(tmp_path, pre, message):
    _save_checkpoint(tmp_path / "a.ckpt", _tiny_net(), pre)
    with pytest.raises(ConfigError, match=f"^ckpt=.*a.ckpt: .*{message}"):
        load_steering_checkpoint(tmp_path / "a.ckpt")


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_malicious_checkpoint_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.ckpt"
    with path.open("wb") as f:
        pickle.dump(
            {"state_dict": {}, "hyper_parameters": {"net": _Payload(marker)}}, f, protocol=2
        )
    with pytest.raises(ConfigError, match="refused") as err:
        load_steering_checkpoint(path)
    assert not marker.exists()
    msg = str(err.value)
    assert "system" in msg and "weights_only=True only" in msg
    assert "weights_only` set to `False`" not in msg  # never torch's advice to run the file


@pytest.mark.parametrize("content", [b"hello", b"", b"PK\x03\x04broken"])
def test_a_file_that_is_no_checkpoint_is_named(tmp_path, content):
    path = tmp_path / "notes.ckpt"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=f"ckpt={path}: not a PyTorch checkpoint file"):
        load_steering_checkpoint(path)


def test_missing_checkpoint_names_the_option(tmp_path):
    with pytest.raises(ConfigError, match="ckpt="):
        load_steering_checkpoint(tmp_path / "nope.ckpt")


def test_video_is_a_valid_mp4_with_every_frame(tmp_path):
    world = drive_world(SimConfig(scenario="obstacles"), drive_seed(0, "obstacles", 0), 60.0)
    w, h = world.renderer.size
    video = DriveVideo(tmp_path / "d.mp4", world.config.fps, w, h)

    def on_frame(i, image, info):
        video.add(image, info)

    res = drive_episode(world, ExpertPolicy(), 60.0, on_frame=on_frame)
    path = video.close()
    data = path.read_bytes()
    assert data[4:8] == b"ftyp"  # an ISO base media (MP4) file
    assert video.frames == res.time_s.size > 20
    assert mp4_frame_count(path) == res.time_s.size
