"""``steerlab.predict``: the streaming model over a 1280x720 video or an image folder gives what
``net.step`` gives on the same decoded frames with the state carried (1e-4 deg); frame order and
timestamps; the calibration's size (refused, or rescaled when asked), distortion in the maps;
a checkpoint of 320x160 training frames on a 1280x720 video (refused, ``crop=`` for the new
camera, ``rescale=true``); the CSV, overlay MP4 and plot; the errors a user can make; the
command line."""

import csv
import logging

import cv2
import numpy as np
import pytest
import torch
from helpers.commands import run_command
from helpers.tiny_nets import sim_trained_preprocess, tiny_net

from steerlab.data.cache import crop_resize_bgr
from steerlab.data.calibration import read_calibration, write_calibration
from steerlab.data.camera import (
    Crop,
    network_orientation_maps,
    normalise_orientation_maps,
    orientation_maps,
)
from steerlab.data.frame_contract import parse_crop
from steerlab.display.video import mp4_frame_count
from steerlab.errors import ConfigError, DataError
from steerlab.evaluation.closed_loop import drive_seed, drive_world
from steerlab.inference.frame_sources import image_files, iter_video, open_source
from steerlab.inference.predictor import CSV_HEADER, Predictor, predict_to_folder
from steerlab.sim import SimConfig, recommended_crop

W, H = 1280, 720
N_FRAMES = 24
CROP = recommended_crop(SimConfig(width=W, height=H))
PRE = {"crop": CROP, "height": 66, "width": 200, "interpolation": "area", "raw_size": [W, H]}
#: a checkpoint written before preprocess recorded raw_size, of a real data set
OLD_PRE = {key: value for key, value in PRE.items() if key != "raw_size"}
#: the main job's checkpoint: simulator frames of 320x160, crop rows 56:128, cols 0:320
SIM320 = sim_trained_preprocess(320, 160)
TOL_DEG = 1e-4
PNG_FAST = [cv2.IMWRITE_PNG_COMPRESSION, 1]


@pytest.fixture(scope="module")
def recording(tmp_path_factory, tiny_checkpoints):
    """A 1280x720 simulator drive as an MP4, the same frames as PNGs (unpadded numbers), the
    camera's calibration file; checkpoints (the session's ``tiny_checkpoints``) of an RGB and a
    fused network for this camera (``none``, ``conv3``), for 320x160 simulator frames
    (``sim320_*``) and of an older one without ``raw_size`` (``old_none``)."""
    root = tmp_path_factory.mktemp("predict")
    world = drive_world(SimConfig(width=W, height=H), drive_seed(0, "rural", 3), 200.0)
    frames = []
    for _ in range(N_FRAMES):
        frames.append(world.observe())
        world.step(world.expert_steering())
    writer = cv2.VideoWriter(str(root / "drive.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, (W, H))
    (root / "frames").mkdir()
    for i, rgb in enumerate(frames):
        writer.write(rgb[..., ::-1].copy())
        # lossless at any level: the fastest compression keeps the fixture quick
        cv2.imwrite(str(root / "frames" / f"frame_{i}.png"), rgb[..., ::-1], PNG_FAST)
    writer.release()
    write_calibration(root / "cal.yaml", world.rig.intrinsics)
    ckpt, nets = {}, {}
    for f in ("none", "conv3"):
        ckpt[f], nets[f] = tiny_checkpoints.get(f, PRE)
        ckpt[f"sim320_{f}"], _ = tiny_checkpoints.get(f, SIM320)
    ckpt["old_none"], _ = tiny_checkpoints.get("none", OLD_PRE)
    return {
        "root": root,
        "frames": frames,
        "ckpt": ckpt,
        "nets": nets,
        "intrinsics": world.rig.intrinsics,
    }


def decoded_video(path):
    """BGR frames exactly as OpenCV decodes the file (independent of steerlab.predict)."""
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        out.append(bgr)
    cap.release()
    return out


def manual_steps(net, bgr_frames, intrinsics, distortion=None, crop=CROP):
    """``net.step`` over frames cropped/resized like the frame cache, the state carried."""
    crop = crop if isinstance(crop, Crop) else Crop(**crop)
    maps = None
    if net.uses_orientations:
        rad = network_orientation_maps(intrinsics, crop, 66, 200, distortion)
        maps = torch.from_numpy(normalise_orientation_maps(rad))[None]
    state, out = None, []
    with torch.no_grad():
        for bgr in bgr_frames:
            x = torch.from_numpy(crop_resize_bgr(bgr, crop, 66, 200, cv2.INTER_AREA))[None]
            pred, state = net.step(x, maps, state)
            out.append(float(pred[0]))
    return np.array(out)


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


@pytest.mark.parametrize("fusion", ["none", "conv3"])
def test_video_predictions_equal_manual_steps_with_state_carried(recording, fusion, tmp_path):
    root, net = recording["root"], recording["nets"][fusion]
    predictor = Predictor.from_checkpoint(recording["ckpt"][fusion], root / "cal.yaml")
    result = predict_to_folder(predictor, open_source(root / "drive.mp4"), tmp_path / "out")
    header, rows = read_csv(result.files["csv"])
    assert tuple(header) == CSV_HEADER
    assert len(rows) == result.frames == N_FRAMES
    assert (result.width, result.height) == (W, H)
    assert np.array_equal(rows[:, 0], np.arange(N_FRAMES))
    assert np.all(np.diff(rows[:, 1]) > 0) and rows[0, 1] == 0
    np.testing.assert_allclose(rows[:, 1], np.arange(N_FRAMES) / 10, atol=1e-3)  # 10 fps
    ref = manual_steps(net, decoded_video(root / "drive.mp4"), recording["intrinsics"])
    assert np.abs(rows[:, 2] - ref).max() < TOL_DEG
    assert np.abs(result.steering_deg - ref).max() < TOL_DEG
    assert ref.std() > 0.01  # the predictions move over the drive: the check is not vacuous
    # carrying the state matters: a fresh state per frame gives other numbers
    fresh = [
        manual_steps(net, [bgr], recording["intrinsics"])[0]
        for bgr in decoded_video(root / "drive.mp4")[:5]
    ]
    assert np.abs(np.array(fresh) - ref[:5]).max() > 100 * TOL_DEG
    assert mp4_frame_count(result.files["overlay"]) == N_FRAMES
    assert result.files["plot"].stat().st_size > 0
    assert result.files["plot"].read_bytes()[:4] == b"\x89PNG"
    assert result.model_s > 0 and result.seconds >= result.model_s


def test_image_folder_in_numeric_order_equals_manual_steps_on_the_pngs(recording, tmp_path):
    root = recording["root"]
    files = image_files(root / "frames")
    assert [p.name for p in files] == [f"frame_{i}.png" for i in range(N_FRAMES)]
    source = open_source(root / "frames", fps=5)
    assert source.kind == "images" and source.fps == 5
    predictor = Predictor.from_checkpoint(recording["ckpt"]["conv3"], root / "cal.yaml")
    result = predict_to_folder(predictor, source, tmp_path / "out", overlay=False)
    _, rows = read_csv(result.files["csv"])
    np.testing.assert_allclose(rows[:, 1], np.arange(N_FRAMES) / 5, atol=1e-9)
    pngs = [cv2.imread(str(p)) for p in files]
    ref = manual_steps(recording["nets"]["conv3"], pngs, recording["intrinsics"])
    assert np.abs(rows[:, 2] - ref).max() < TOL_DEG
    assert "overlay" not in result.files and not (tmp_path / "out" / "overlay.mp4").exists()


def test_max_frames_and_video_timestamps(recording):
    frames = list(iter_video(recording["root"] / "drive.mp4", max_frames=5))
    assert [f[0] for f in frames] == list(range(5))
    assert np.allclose([f[1] for f in frames], np.arange(5) / 10)
    assert frames[0][2].shape == (H, W, 3)
    # RGB as decoded: the same pixels as the codec's BGR, channels swapped
    assert np.array_equal(
        frames[0][2], decoded_video(recording["root"] / "drive.mp4")[0][..., ::-1]
    )


def test_other_resolution_is_refused_or_rescaled_with_the_same_aspect(recording, tmp_path):
    root, net, conv3 = recording["root"], recording["nets"]["conv3"], recording["ckpt"]["conv3"]
    small = [
        cv2.resize(f, (960, 540), interpolation=cv2.INTER_AREA) for f in recording["frames"][:6]
    ]
    frames = [(i, i / 10, f) for i, f in enumerate(small)]
    refused = Predictor.from_checkpoint(conv3, root / "cal.yaml")
    with pytest.raises(ConfigError) as err:
        list(refused.run(frames, source="small.mp4"))
    msg = str(err.value)
    assert msg.startswith(f"source=small.mp4 is 960x540 but calibration={root / 'cal.yaml'}")
    assert "is for 1280x720; pass rescale=true to resize frames to 1280x720" in msg
    rescaled = Predictor.from_checkpoint(conv3, root / "cal.yaml", rescale=True)
    got = np.array([p.steering_deg for p in rescaled.run(frames)])
    big = [cv2.resize(f, (W, H), interpolation=cv2.INTER_AREA)[..., ::-1] for f in small]
    ref = manual_steps(net, big, recording["intrinsics"])
    assert np.abs(got - ref).max() < TOL_DEG
    square = [(0, 0.0, np.zeros((480, 640, 3), np.uint8))]
    with pytest.raises(ConfigError, match=r"640x480 \(aspect 1.333\).*same aspect ratio"):
        list(rescaled.run(square, source="vga"))


def test_distortion_gives_the_undistorted_rays_of_the_network_pixels(recording, tmp_path):
    intr = recording["intrinsics"]
    dist = np.array([-0.3, 0.1, 0.001, -0.002, 0.0])
    write_calibration(tmp_path / "dist.yaml", intr, dist)
    predictor = Predictor.from_checkpoint(recording["ckpt"]["conv3"], tmp_path / "dist.yaml")
    intr_read, dist_read = read_calibration(tmp_path / "dist.yaml")
    assert np.allclose(dist_read, dist)
    want = network_orientation_maps(intr_read, Crop(**CROP), 66, 200, dist)
    np.testing.assert_allclose(predictor.maps_rad, want, atol=1e-7)
    pinhole = network_orientation_maps(intr, Crop(**CROP), 66, 200)
    assert np.abs(predictor.maps_rad - pinhole).max() > 1e-3
    np.testing.assert_allclose(predictor.maps[0].numpy(), normalise_orientation_maps(want))
    plain = Predictor.from_checkpoint(recording["ckpt"]["none"], tmp_path / "dist.yaml")
    assert plain.maps is None  # an RGB network gets no maps


def test_user_errors_are_named(recording, tmp_path):
    root = recording["root"]
    with pytest.raises(ConfigError, match="ckpt=.*nope.ckpt: no such checkpoint"):
        Predictor.from_checkpoint(tmp_path / "nope.ckpt", root / "cal.yaml")
    with pytest.raises(ConfigError, match="calibration=.*nope.yaml: no such calibration file"):
        Predictor.from_checkpoint(recording["ckpt"]["conv3"], tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="calibration is required: this checkpoint"):
        Predictor.from_checkpoint(recording["ckpt"]["conv3"], None)
    with pytest.raises(ConfigError, match="rescale=true needs calibration"):
        Predictor.from_checkpoint(recording["ckpt"]["old_none"], None, rescale=True)
    assert Predictor.from_checkpoint(recording["ckpt"]["none"], None).maps is None  # RGB: allowed
    with pytest.raises(ConfigError, match="source=.*missing.mp4: no such file or folder"):
        open_source(tmp_path / "missing.mp4")
    (tmp_path / "notes.txt").write_text("not a video\n")
    with pytest.raises(ConfigError, match="notes.txt: neither a video OpenCV can decode nor"):
        open_source(tmp_path / "notes.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="empty: no .jpg/.jpeg/.png images in this folder"):
        open_source(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    img = recording["frames"][0][..., ::-1]
    cv2.imwrite(str(bad / "1.png"), img)
    (bad / "2.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(DataError, match=r"source=.*bad: image 2.jpg could not be decoded"):
        list(open_source(bad))
    sizes = tmp_path / "sizes"
    sizes.mkdir()
    cv2.imwrite(str(sizes / "1.png"), img)
    cv2.imwrite(str(sizes / "2.png"), img[:360])
    with pytest.raises(DataError, match="image 2.png is 1280x360 but 1.png is 1280x720"):
        list(open_source(sizes))
    with pytest.raises(ConfigError, match="output folder is the source folder"):
        predictor = Predictor.from_checkpoint(recording["ckpt"]["none"], root / "cal.yaml")
        predict_to_folder(predictor, open_source(sizes), sizes)


@pytest.mark.slow
def test_predict_command_line(recording, tmp_path):
    root = recording["root"]
    run = run_command(
        "predict",
        tmp_path,
        f"ckpt={recording['ckpt']['conv3']}",
        f"source={root / 'drive.mp4'}",
        f"calibration={root / 'cal.yaml'}",
        "max_frames=10",
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert f"predict: 10 frames of {W}x{H} in " in run.stdout
    assert "frames/s end to end (decode+prepare+model+writing), model " in run.stdout
    (folder,) = (tmp_path / "outputs" / "predict").glob("*/")
    assert f"run folder: {folder}" in run.stdout
    header, rows = read_csv(folder / "predictions.csv")
    assert tuple(header) == CSV_HEADER and len(rows) == 10
    assert mp4_frame_count(folder / "overlay.mp4") == 10
    assert (folder / "steering.png").is_file()
    files = sorted(p.name for p in root.iterdir() if p.is_file())
    assert files == ["cal.yaml", "drive.mp4"]  # nothing written beside the source


@pytest.mark.slow
def test_predict_command_line_user_errors(recording, tmp_path):
    root = recording["root"]
    for args, message in (
        (
            [f"ckpt={recording['ckpt']['conv3']}", f"source={tmp_path / 'none.mp4'}"],
            "none.mp4: no such file or folder",
        ),
        ([f"source={root / 'drive.mp4'}"], "ckpt is required"),
    ):
        run = run_command("predict", tmp_path, *args, f"calibration={root / 'cal.yaml'}")
        assert run.returncode == 2, run.stderr[-2000:]
        lines = [x for x in run.stderr.splitlines() if x.strip()]
        assert len(lines) == 1 and lines[0].startswith("steerlab: error: "), run.stderr
        assert message in lines[0]
        assert "Traceback" not in run.stderr


# ------------------------------------------------ a checkpoint of 320x160 frames, another camera
def hand_cropped_steps(net, bgr_frames, intrinsics, top, bottom, left, right):
    """``net.step`` over frames sliced by hand ``[top:bottom, left:right]`` and resized to 200x66
    (INTER_AREA), with the maps of the sliced camera: independent of ``Crop``."""
    maps = None
    if net.uses_orientations:
        cam = intrinsics.crop(top, left, bottom - top, right - left).resize(200, 66)
        maps = torch.from_numpy(normalise_orientation_maps(orientation_maps(cam)))[None]
    state, out = None, []
    with torch.no_grad():
        for bgr in bgr_frames:
            small = cv2.resize(bgr[top:bottom, left:right], (200, 66), interpolation=cv2.INTER_AREA)
            x = torch.from_numpy(np.ascontiguousarray(small[..., ::-1].transpose(2, 0, 1)))[None]
            pred, state = net.step(x, maps, state)
            out.append(float(pred[0]))
    return np.array(out)


def test_a_320x160_checkpoint_refuses_a_1280x720_source_naming_both_sizes(
    recording, tiny_checkpoints
):
    root, ckpt = recording["root"], recording["ckpt"]
    plain = Predictor.from_checkpoint(ckpt["sim320_none"], None)
    with pytest.raises(ConfigError) as err:
        list(plain.run(open_source(root / "drive.mp4"), source="drive.mp4"))
    msg = str(err.value)
    assert msg.startswith("source=drive.mp4 is 1280x720 but the checkpoint's crop (rows 56:128,")
    assert "is for 320x160 frames" in msg and "crop={top:" in msg and "rescale=true" in msg
    assert "\n" not in msg
    # a fused network: the calibration (the source's camera) already says 1280x720
    with pytest.raises(ConfigError, match=r"cal.yaml is for 1280x720 frames but .* 320x160 frames"):
        Predictor.from_checkpoint(ckpt["sim320_conv3"], root / "cal.yaml")
    # an older simulator checkpoint without raw_size: the size of its simulator config
    old_sim = {key: value for key, value in SIM320.to_dict().items() if key != "raw_size"}
    old_sim.pop("color")  # nor the colour order
    refused = Predictor.from_checkpoint(tiny_checkpoints.get("none", old_sim)[0], None)
    with pytest.raises(ConfigError, match="is 1280x720 but .* is for 320x160 frames"):
        refused(recording["frames"][0])


def test_unknown_raw_size_of_an_older_checkpoint_is_unchecked_with_a_warning(recording, caplog):
    with caplog.at_level(logging.WARNING, logger="steerlab.predict"):
        predictor = Predictor.from_checkpoint(recording["ckpt"]["old_none"])
    assert "does not record the raw frame size" in caplog.text and "unchecked" in caplog.text
    assert np.isfinite(predictor(recording["frames"][0]))  # the crop applied as it is


@pytest.mark.parametrize("crop", [CROP, {"top": 300, "bottom": 620, "left": 160, "right": 1120}])
def test_crop_option_gives_the_new_cameras_crop_and_its_maps(recording, crop):
    root, ckpt = recording["root"], recording["ckpt"]["sim320_conv3"]
    net = tiny_net("conv3")
    predictor = Predictor.from_checkpoint(ckpt, root / "cal.yaml", crop=Crop(**crop))
    got = np.array([p.steering_deg for p in predictor.run(open_source(root / "drive.mp4"))])
    box = (crop["top"], crop["bottom"], crop["left"], crop["right"])
    assert predictor.crop_box == box  # what the overlay outlines
    bgr = decoded_video(root / "drive.mp4")
    ref = hand_cropped_steps(net, bgr, recording["intrinsics"], *box)
    assert np.abs(got - ref).max() < TOL_DEG
    assert ref.std() > 0.01
    want = network_orientation_maps(recording["intrinsics"], Crop(**crop), 66, 200)
    np.testing.assert_allclose(predictor.maps_rad, want, atol=1e-7)
    # the maps follow the crop: the training crop's maps on this camera are others
    trained = network_orientation_maps(recording["intrinsics"], SIM320.crop, 66, 200)
    assert np.abs(predictor.maps_rad - trained).max() > 1e-2


def test_rescale_to_the_training_size_of_the_same_aspect_ratio(recording, tmp_path):
    ckpt, net = recording["ckpt"]["sim320_conv3"], tiny_net("conv3")
    world = drive_world(SimConfig(width=640, height=320), drive_seed(0, "rural", 4), 100.0)
    frames = []
    for _ in range(8):
        frames.append(world.observe())
        world.step(world.expert_steering())
    cam = world.rig.intrinsics
    write_calibration(tmp_path / "cam640.yaml", cam)
    predictor = Predictor.from_checkpoint(ckpt, tmp_path / "cam640.yaml", rescale=True)
    got = [p for p in predictor.run([(i, i / 10, f) for i, f in enumerate(frames)])]
    assert got[0].image.shape == (160, 320, 3) and predictor.crop_box == (56, 128, 0, 320)
    small = [cv2.resize(f, (320, 160), interpolation=cv2.INTER_AREA)[..., ::-1] for f in frames]
    ref = manual_steps(net, small, cam.resize(320, 160), crop=SIM320.crop)
    assert np.abs(np.array([p.steering_deg for p in got]) - ref).max() < TOL_DEG
    # 16:9 is not 2:1: refused, for the calibration and for the frames of an RGB network
    with pytest.raises(ConfigError, match=r"1280x720 \(aspect 1.778\) but .* 320x160 \(aspect"):
        Predictor.from_checkpoint(ckpt, recording["root"] / "cal.yaml", rescale=True)
    plain = Predictor.from_checkpoint(recording["ckpt"]["sim320_none"], rescale=True)
    with pytest.raises(ConfigError, match=r"source=hd is 1280x720 \(aspect 1.778\) but the chec"):
        list(plain.run([(0, 0.0, recording["frames"][0])], source="hd"))
    with pytest.raises(ConfigError, match="crop= and rescale=true exclude each other"):
        Predictor.from_checkpoint(ckpt, tmp_path / "cam640.yaml", rescale=True, crop=Crop(**CROP))


def test_crop_option_values_are_checked(recording):
    assert parse_crop(None) is None
    assert parse_crop({"top": 10, "bottom": None}) == Crop(top=10)
    with pytest.raises(ConfigError, match=r"crop has unknown keys \['rows'\]"):
        parse_crop({"rows": 3})
    with pytest.raises(ConfigError, match="crop.top='a' is not valid"):
        parse_crop({"top": "a"})
    with pytest.raises(ConfigError, match="crop=56 is not valid"):
        parse_crop(56)
    with pytest.raises(ConfigError, match=r"^crop.top=-100 is negative: crop is in the source's"):
        parse_crop({"top": -100, "bottom": 128}, from_end=False)
    with pytest.raises(
        ConfigError,
        match=r"^crop=\{top:800,.*\} does not fit a 1280x720 frame: top=800 is outside its rows "
        r"0..720 \(the frames of calibration=.*cal.yaml\)$",
    ):
        Predictor.from_checkpoint(
            recording["ckpt"]["conv3"],
            recording["root"] / "cal.yaml",
            crop=Crop(top=800),
        )


@pytest.mark.parametrize(
    "crop, why",
    [
        (Crop(top=-100, bottom=128), "top=-100 is negative"),
        (Crop(top=56, right=9999), "right=9999 is outside its cols 0..1280"),
        (Crop(top=600, bottom=900), "bottom=900 is outside its rows 0..720"),
        (Crop(top=300, bottom=300), r"it keeps no pixels \(rows 300:300, cols 0:1280\)"),
    ],
)
def test_a_crop_outside_the_frame_or_empty_is_refused_naming_crop(recording, crop, why):
    """The issue's cases: a negative value is no Python slice, a bound past the edge is no
    clamp, an empty crop stops: one line naming ``crop`` and the frame size."""
    root, ckpt = recording["root"], recording["ckpt"]
    with pytest.raises(ConfigError, match=f"^crop=.* does not fit a 1280x720 frame: {why}") as err:
        Predictor.from_checkpoint(ckpt["sim320_conv3"], root / "cal.yaml", crop=crop)
    assert "\n" not in str(err.value) and err.value.keys == ("crop",)
    if crop.top is not None and crop.top < 0:  # without a calibration: refused at once
        with pytest.raises(ConfigError, match=r"^crop.top=-100 is negative"):
            Predictor.from_checkpoint(ckpt["sim320_none"], None, crop=crop)
        return
    # an RGB network without a calibration: refused on the source's first frame
    predictor = Predictor.from_checkpoint(ckpt["sim320_none"], None, crop=crop)
    with pytest.raises(ConfigError, match=f"does not fit a 1280x720 frame: {why}.*source=hd"):
        list(predictor.run([(0, 0.0, recording["frames"][0])], source="hd"))


@pytest.mark.slow
def test_command_line_refuses_another_size_and_runs_with_crop(recording, tmp_path):
    root, ckpt = recording["root"], recording["ckpt"]
    refused = run_command(
        "predict", tmp_path, f"ckpt={ckpt['sim320_none']}", f"source={root / 'drive.mp4'}"
    )
    assert refused.returncode == 2, refused.stderr[-2000:]
    lines = [x for x in refused.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("steerlab: error: source="), refused.stderr
    assert "is 1280x720 but" in lines[0] and "320x160 frames" in lines[0]
    top, bottom, left, right = 300, 620, 160, 1120
    run = run_command(
        "predict",
        tmp_path,
        f"ckpt={ckpt['sim320_conv3']}",
        f"source={root / 'drive.mp4'}",
        f"calibration={root / 'cal.yaml'}",
        f"crop={{top:{top},bottom:{bottom},left:{left},right:{right}}}",
        "max_frames=5",
        "overlay=false",
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    (csv_file,) = (tmp_path / "outputs" / "predict").glob("*/predictions.csv")
    _, rows = read_csv(csv_file)
    bgr = decoded_video(root / "drive.mp4")[:5]
    net = tiny_net("conv3")  # the checkpoint's seeded network
    ref = hand_cropped_steps(net, bgr, recording["intrinsics"], top, bottom, left, right)
    assert np.abs(rows[:, 2] - ref).max() < 1e-5  # the CSV keeps 6 decimals
