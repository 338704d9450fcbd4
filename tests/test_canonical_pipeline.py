"""camera=canonical through every door: the frame cache, predict on a 1280x720 video (the warp
decides what the network sees, no crop=), the closed loop, the MLflow model on raw frames, and
the command line a user follows (train, predict, drive), with its one-line refusals."""

from __future__ import annotations

import csv
import json

import cv2
import mlflow
import numpy as np
import pytest
import torch
import yaml
from helpers import chessboard
from helpers.chessboard import ChessboardCamera, write_views
from helpers.commands import one_error_line, run_command
from helpers.folder_data import make_folder_dataset
from helpers.tiny_nets import save_tiny_checkpoint, tiny_net
from mlflow.tracking._tracking_service.utils import _use_tracking_uri

from steerlab.data.cache import build_frame_cache
from steerlab.data.calibration import write_calibration
from steerlab.data.camera import Intrinsics, orientation_maps
from steerlab.data.canonical import CameraWarp, CanonicalCamera, Mount
from steerlab.data.dataset_sources import FolderSource
from steerlab.data.frame_contract import FrameContract
from steerlab.errors import ConfigError, DataError
from steerlab.evaluation.closed_loop import ModelPolicy, drive_seed, drive_world
from steerlab.inference.frame_sources import open_source
from steerlab.inference.predictor import Predictor
from steerlab.inference.pyfunc import camera_array, raw_frames_prediction
from steerlab.runs.checkpoints import load_steering_checkpoint
from steerlab.sim import SimConfig

W, H = 1280, 720
CANONICAL = CanonicalCamera()
CONTRACT = FrameContract(raw_size=(320, 160), dataset="sim", canonical=CANONICAL)
TOL_DEG = 1e-4


@pytest.fixture(scope="module")
def dashcam(tmp_path_factory):
    """A 1280x720 simulator drive as frames, an MP4 and the camera's calibration (intrinsics
    only, as ``steerlab.calibrate`` writes it), and a tiny RGB checkpoint of camera=canonical."""
    root = tmp_path_factory.mktemp("canonical_predict")
    world = drive_world(SimConfig(width=W, height=H, pitch_deg_range=(0.0, 0.0)), 11, 200.0)
    frames = []
    for _ in range(12):
        frames.append(world.observe())
        world.step(world.expert_steering())
    writer = cv2.VideoWriter(str(root / "drive.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, (W, H))
    for rgb in frames:
        writer.write(rgb[..., ::-1].copy())
    writer.release()
    write_calibration(root / "cal.yaml", world.rig.intrinsics)
    save_tiny_checkpoint(root / "canonical.ckpt", "none", CONTRACT)
    return {"root": root, "world": world, "ckpt": root / "canonical.ckpt", "frames": frames}


def _manual(net, frames_rgb, camera, mount=Mount()):
    """What the step must give: each frame warped by hand, the LSTM state carried."""
    warp = CameraWarp.build(camera, None, mount, CANONICAL, 200, 66)
    state, out = None, []
    with torch.inference_mode():
        for rgb in frames_rgb:
            chw = torch.from_numpy(np.ascontiguousarray(warp.apply(rgb).transpose(2, 0, 1)))[None]
            pred, state = net.step(chw, None, state)
            out.append(float(pred[0]))
    return np.array(out)


def test_predict_warps_a_1280x720_video_with_its_calibration_and_no_crop(dashcam, tmp_path):
    predictor = Predictor.from_checkpoint(dashcam["ckpt"], dashcam["root"] / "cal.yaml")
    decoded = [rgb for _, _, rgb in open_source(dashcam["root"] / "drive.mp4")]
    got = [predictor(rgb) for rgb in decoded]
    net, _ = load_steering_checkpoint(dashcam["ckpt"])
    expected = _manual(net, decoded, dashcam["world"].rig.intrinsics)
    np.testing.assert_allclose(got, expected, atol=TOL_DEG, rtol=0)
    assert predictor.framing.contract.raw_size == (W, H)


def test_predict_refuses_a_canonical_checkpoint_without_calibration_or_with_crop(dashcam):
    with pytest.raises(ConfigError, match="calibration is required: this checkpoint is camera"):
        Predictor.from_checkpoint(dashcam["ckpt"])
    with pytest.raises(ConfigError, match="crop= is not used with a camera=canonical"):
        Predictor.from_checkpoint(
            dashcam["ckpt"], dashcam["root"] / "cal.yaml", crop={"top": 300, "bottom": 620}
        )
    with pytest.raises(ConfigError, match="rescale=true is not used"):
        Predictor.from_checkpoint(dashcam["ckpt"], dashcam["root"] / "cal.yaml", rescale=True)


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"fx": float("inf")}, "finite"),
        ({"fx": 0.0}, "positive"),
        ({"mount": {"pitch_deg": 40.0}}, "beyond the"),
        ({"distortion": [float("nan"), 0, 0, 0, 0]}, "finite"),
        ({"fx": 4000.0, "fy": 4000.0}, "does not cover the canonical camera"),
    ],
)
def test_each_bad_calibration_is_one_line(dashcam, tmp_path, bad, match):
    cal = yaml.safe_load((dashcam["root"] / "cal.yaml").read_text())
    cal.update(bad)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(cal))
    with pytest.raises((ConfigError, DataError), match=match) as info:
        Predictor.from_checkpoint(dashcam["ckpt"], path)
    assert "\n" not in str(info.value)


def test_the_closed_loop_warps_the_simulators_pitched_camera(tmp_path):
    net = tiny_net("none")
    policy = ModelPolicy(net, CONTRACT, jpeg_quality=0)
    world = drive_world(SimConfig(), drive_seed(0, "rural", 0), 100.0)
    policy.reset(world)
    rgb = world.observe()
    warp = CameraWarp.build(
        world.rig.intrinsics, None, Mount(pitch_deg=world.rig.pitch_deg), CANONICAL, 200, 66
    )
    got = policy.stream.network_input(rgb)[0].numpy()
    np.testing.assert_array_equal(got, warp.apply(rgb).transpose(2, 0, 1))
    assert np.isfinite(policy.act(world, rgb))


def test_the_served_model_takes_the_camera_and_its_mount(dashcam):
    net, contract = load_steering_checkpoint(dashcam["ckpt"])
    frames = np.stack(
        [cv2.resize(f, (320, 160), interpolation=cv2.INTER_AREA) for f in dashcam["frames"]]
    )
    camera = dashcam["world"].rig.intrinsics.resize(320, 160)
    mount = Mount(pitch_deg=2.0)
    got = raw_frames_prediction(net, contract, frames, camera_array(camera, mount))
    np.testing.assert_allclose(got, _manual(net, frames, camera, mount), atol=TOL_DEG, rtol=0)
    with pytest.raises(DataError, match="is camera=canonical: give 'camera'"):
        raw_frames_prediction(net, contract, frames)
    with pytest.raises(DataError, match="expected 9 values"):
        raw_frames_prediction(net, contract, frames, camera_array(camera))


def test_the_cache_warps_each_sequence_with_its_own_camera_and_pitch(tmp_path):
    data = make_folder_dataset(tmp_path / "rec", {"train": [20, 20], "val": [20], "test": [20]})
    seqs = sorted(p.parent for p in data.rglob("frames.csv"))
    cams = [Intrinsics.from_hfov(h, 80, 40) for h in (70.0, 80.0, 90.0, 75.0)]
    for seq, cam, pitch in zip(seqs, cams, (1.0, 3.0, 5.0, 2.0), strict=True):
        write_calibration(seq / "calibration.yaml", cam, mount={"pitch_deg": pitch})
    small = CanonicalCamera(fx=50.0, fy=50.0, cx=19.5, cy=8.0)
    scan = FolderSource(data).scan()
    cache = build_frame_cache(
        scan,
        {"t": 1},
        tmp_path / "cache",
        20,
        40,
        canonical=small,
        progress=False,
        required_splits=(),
    )
    for entry, seq in zip(cache.sequences, scan.sequences, strict=True):
        assert entry.intrinsics == small.intrinsics(40, 20).as_dict()
        assert entry.mount["pitch_deg"] == seq.metadata["mount"]["pitch_deg"]
        warp = CameraWarp.build(
            seq.intrinsics, None, Mount(entry.mount["pitch_deg"]), small, 40, 20
        )
        first = cv2.imread(str(seq.image_paths[0]))
        np.testing.assert_array_equal(cache.frames[entry.start], warp.network_input(first))
    np.testing.assert_array_equal(cache.maps_rad[0], orientation_maps(small.intrinsics(40, 20)))
    np.testing.assert_array_equal(cache.maps_rad[0], cache.maps_rad[-1])


def test_a_camera_that_cannot_cover_the_view_stops_before_anything_is_cached(tmp_path):
    data = make_folder_dataset(tmp_path / "rec", {"train": [20], "val": [20], "test": [20]})
    (seq,) = [p.parent for p in data.rglob("frames.csv") if p.parent.parent.name == "val"]
    write_calibration(seq / "calibration.yaml", Intrinsics.from_hfov(30.0, 80, 40))
    with pytest.raises(DataError, match=r"^sequence val/seq_00: its camera .* does not cover"):
        build_frame_cache(
            FolderSource(data).scan(),
            {"t": 2},
            tmp_path / "cache",
            20,
            40,
            canonical=CanonicalCamera(fx=40.0, fy=40.0, cx=19.5, cy=8.0),
            progress=False,
            required_splits=(),
        )
    assert not any((tmp_path / "cache").glob("*/index.json"))


@pytest.mark.slow
def test_a_user_trains_predicts_drives_and_serves_with_the_canonical_camera(
    tmp_path, dashcam, monkeypatch
):
    run = run_command(
        "train", tmp_path, "debug=smoke", "camera=canonical", "register_as=canon", timeout=600
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert "camera leak over" in run.stdout
    (ckpt,) = (tmp_path / "outputs" / "runs").glob("*/checkpoints/best.ckpt")
    _, contract = load_steering_checkpoint(ckpt)
    assert contract.canonical == CANONICAL  # the checkpoint's contract names the camera
    with open(ckpt.parent.parent / "per_sequence_test.csv") as f:
        row = next(csv.DictReader(f))
    assert float(row["cx"]) == CANONICAL.cx and row["raw_cx"] and row["pitch_deg"]
    # the dashcam's calibration from chessboard photos taken by the same 1280x720 camera
    k = dashcam["world"].rig.intrinsics
    board = ChessboardCamera(
        K=np.array([[k.fx, 0, k.cx], [0, k.fy, k.cy], [0, 0, 1.0]]),
        dist=np.zeros(5),
        width=W,
        height=H,
        supersample=1,
    )
    # the test views, twice as far: this camera's field of view is narrower than theirs
    far = [(u, v, 2 * d, *angles) for u, v, d, *angles in chessboard.VIEWS]
    monkeypatch.setattr(chessboard, "VIEWS", far)
    write_views(tmp_path / "boards", board, chessboard.standard_views(board))
    calibrated = run_command(
        "calibrate",
        tmp_path / "c",
        f"images={tmp_path / 'boards'}",
        "pattern=[9,6]",
        f"out={tmp_path / 'dashcam.yaml'}",
        timeout=300,
    )
    assert calibrated.returncode == 0, calibrated.stderr[-2000:]
    # predict on the 1280x720 video with that calibration: the warp decides, no crop=
    predicted = run_command(
        "predict",
        tmp_path / "p",
        f"ckpt={ckpt}",
        f"source={dashcam['root'] / 'drive.mp4'}",
        f"calibration={tmp_path / 'dashcam.yaml'}",
        "overlay=false",
        timeout=300,
    )
    assert predicted.returncode == 0, predicted.stderr[-2000:]
    assert "as if the camera were level" in predicted.stderr
    no_cal = run_command(
        "predict",
        tmp_path / "q",
        f"ckpt={ckpt}",
        f"source={dashcam['root'] / 'drive.mp4'}",
        timeout=120,
    )
    assert no_cal.returncode == 2
    assert "calibration is required: this checkpoint is camera=canonical" in one_error_line(no_cal)
    drove = run_command(
        "drive",
        tmp_path / "d",
        f"ckpt={ckpt}",
        "output=json",
        "closed_loop.episodes=1",
        "closed_loop.distance_m=60",
        timeout=300,
    )
    assert drove.returncode == 0, drove.stderr[-2000:]
    report = json.loads(drove.stdout[drove.stdout.index("{") :])
    assert report
    # the served model on raw frames of a test sequence: what predict gives for them
    (seq,) = (tmp_path / "outputs" / "data" / "sim").glob("*/test/seq_0000")
    again = run_command(
        "predict",
        tmp_path / "s",
        f"ckpt={ckpt}",
        f"source={seq / 'images'}",
        f"calibration={seq / 'calibration.yaml'}",
        "overlay=false",
        timeout=300,
    )
    assert again.returncode == 0, again.stderr[-2000:]
    (folder,) = (tmp_path / "s" / "outputs" / "predict").glob("*/")
    with open(folder / "predictions.csv") as f:
        expected = np.array([float(r["steering_deg"]) for r in csv.DictReader(f)])
    cal = yaml.safe_load((seq / "calibration.yaml").read_text())
    camera = [cal[k] for k in ("fx", "fy", "cx", "cy", "width", "height")]
    camera += [cal["mount"]["pitch_deg"], 0.0, 0.0]
    frames = np.stack([rgb for _, _, rgb in open_source(seq / "images")])
    with _use_tracking_uri(f"sqlite:///{tmp_path}/outputs/mlflow.db"):
        model = mlflow.pyfunc.load_model("models:/canon/1")
    got = np.asarray(model.predict({"frames": frames, "camera": np.asarray(camera, float)}))
    np.testing.assert_allclose(got, expected, atol=TOL_DEG, rtol=0)


def test_a_data_set_without_intrinsics_is_refused_in_one_line(tmp_path):
    from steerlab.data.datamodule import SteeringDataModule  # the library door, as a notebook
    from steerlab.data.dataset_sources import LiviSource, UdacitySource

    for source in (LiviSource(tmp_path), UdacitySource(tmp_path)):
        with pytest.raises(ConfigError, match="ships no calibration") as info:
            SteeringDataModule(source, tmp_path / "cache", canonical=CANONICAL)
        assert "dataset.calibration=FILE" in str(info.value) and "\n" not in str(info.value)
    cal = tmp_path / "cal.yaml"
    write_calibration(cal, Intrinsics.from_hfov(60.0, 320, 160))
    SteeringDataModule(
        LiviSource(tmp_path, calibration=str(cal)), tmp_path / "c", canonical=CANONICAL
    )
    SteeringDataModule(LiviSource(tmp_path), tmp_path / "cache")  # camera=native: as before
