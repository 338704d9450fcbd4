"""Readers of the data sets users have: frame counts, ordering, label conversion and the
intrinsics after crop and resize, on fixture trees in each exact layout."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.layouts import (
    write_livi,
    write_pandora,
    write_udacity_evaluation,
    write_udacity_recording,
    write_udacity_sim,
)

from steerlab.data.calibration import write_calibration
from steerlab.data.camera import Crop, Intrinsics
from steerlab.data.frame_checks import check_images
from steerlab.data.readers.livi import read_livi
from steerlab.data.readers.pandora import PANDORA_CROP, read_pandora
from steerlab.data.readers.udacity import read_udacity
from steerlab.data.readers.udacity_sim import image_timestamp_s, read_udacity_sim
from steerlab.errors import ConfigError


def net(seq, width=200, height=66):
    """The intrinsics the network sees for a sequence."""
    return seq.crop.apply_to(seq.intrinsics).resize(width, height)


# --------------------------------------------------------------------------- LiVi-Set
@pytest.fixture(scope="module")
def livi(tmp_path_factory):
    root = tmp_path_factory.mktemp("dbnet-2018")
    lengths = {"train": {"9": 12, "10": 10, "2": 11}, "val": {"0": 10}, "test": {"5": 9}}
    return root, write_livi(root, lengths)


def test_livi_reads_splits_in_numeric_folder_order(livi):
    root, truth = livi
    scan = read_livi(root)
    assert scan.problems == []
    assert [s.name for s in scan.splits["train"]] == ["train/2", "train/9", "train/10"]
    assert [len(s) for s in scan.splits["train"]] == [11, 12, 10]
    seq = scan.splits["train"][1]
    np.testing.assert_allclose(seq.steering_deg, truth["train/9"]["angle"], atol=1e-4)
    np.testing.assert_allclose(seq.extras["speed_mps"], truth["train/9"]["speed"] / 3.6, rtol=1e-6)
    # line i labels image (i-1).jpg: frame 10 is 10.jpg, after 9.jpg (numeric, not text order)
    assert [p.name for p in seq.image_paths[8:11]] == ["8.jpg", "9.jpg", "10.jpg"]
    assert seq.sources[10].endswith("train/9/behavior.csv:11")
    assert check_images(scan) == []


def test_livi_test_split_is_unlabelled_but_readable(livi):
    root, _ = livi
    (test,) = read_livi(root).splits["test"]
    assert not test.labelled and len(test) == 9
    assert test.image_paths[0].name == "0.jpg"


def test_livi_default_camera_is_the_released_codes_60_degree_assumption(livi):
    root, _ = livi
    seq = read_livi(root).splits["val"][0]
    k = net(seq)  # dvr_66x200 is already the network size: nothing changes
    assert (k.width, k.height) == (200, 66)
    assert k.cx == pytest.approx(100.0) and k.cy == pytest.approx(33.0)
    assert k.fx == pytest.approx(100 / math.tan(math.radians(30))) == k.fy  # 173.205


def test_livi_hfov_and_calibration_overrides(livi, tmp_path):
    root, _ = livi
    seq = read_livi(root, hfov_deg=90.0).splits["val"][0]
    assert seq.intrinsics.fx == pytest.approx(100.0)
    cal = tmp_path / "cam.yaml"
    write_calibration(cal, Intrinsics(150.0, 151.0, 99.0, 34.0, 200, 66), [0.1, 0, 0, 0, 0])
    seq = read_livi(root, calibration=cal).splits["val"][0]
    assert (seq.intrinsics.fx, seq.intrinsics.cy) == (150.0, 34.0)
    assert seq.distortion is not None and seq.distortion[0] == pytest.approx(0.1)
    with pytest.raises(ConfigError, match="^calibration: .*missing.yaml"):
        read_livi(root, calibration=tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="^images='dvr_640x480'.*dvr_66x200"):
        read_livi(root, images="dvr_640x480")


def test_livi_full_resolution_images_with_a_crop(tmp_path):
    write_livi(tmp_path, {"train": {"0": 3}, "val": {"0": 2}, "test": {"0": 2}}, hires=True)
    crop = Crop(top=400, bottom=-80)  # rows 400..999 of 1080: 600 rows
    scan = read_livi(tmp_path, images="dvr_1920x1080", crop=crop)
    seq = scan.splits["train"][0]
    assert seq.image_paths[0].parent.name == "dvr_1920x1080"
    k = net(seq)
    fx = 960 / math.tan(math.radians(30))
    assert k.fx == pytest.approx(fx * 200 / 1920)
    assert k.fy == pytest.approx(fx * 66 / 600)
    assert k.cx == pytest.approx((960 + 0.5) * 200 / 1920 - 0.5)
    assert k.cy == pytest.approx((540 - 400 + 0.5) * 66 / 600 - 0.5)
    assert check_images(scan) == []


# --------------------------------------------------------------------------- PandoraDriving
@pytest.fixture(scope="module")
def pandora(tmp_path_factory):
    root = tmp_path_factory.mktemp("pandora")
    lengths = {"train": {"seq_b": 6, "seq_a": 5}, "val": {"seq_c": 4}, "test": {"seq_d": 4}}
    return root, write_pandora(root, lengths)


def test_pandora_records_convert_to_degrees_with_the_centre_offset(pandora):
    root, truth = pandora
    scan = read_pandora(root)
    assert scan.problems == []
    assert [s.name for s in scan.splits["train"]] == ["train/seq_a", "train/seq_b"]
    seq = scan.splits["train"][1]
    t = truth["train/seq_b"]
    want = np.clip(t["Steer_Position"] / 1000 * 180 / math.pi - 12, -180, 180)
    np.testing.assert_allclose(seq.steering_deg, want, atol=1e-3)
    assert seq.steering_deg[1] == pytest.approx(180.0)  # 300 deg at the wheel: clipped
    np.testing.assert_allclose(seq.extras["brake"], (t["Break_Position"] - 50) / 50)
    np.testing.assert_allclose(seq.extras["throttle"], t["Throttle_Position"])
    assert [p.name for p in seq.image_paths] == [f"{n:08d}.jpg" for n in t["image"]]
    np.testing.assert_allclose(seq.timestamps_s, t["FrameID"] / 10.0)
    # hand-computed: Steer_Position 1000 * pi/180 * 20 -> 20 - 12 = 8 degrees
    from steerlab.data.readers.pandora import steering_deg_from_steer_position

    assert steering_deg_from_steer_position(np.array([1000 * math.pi / 9]))[0] == pytest.approx(8)
    assert check_images(scan) == []


def test_pandora_test_split_is_the_sorted_images_unlabelled(pandora):
    root, truth = pandora
    (seq,) = read_pandora(root).splits["test"]
    assert not seq.labelled
    assert [p.name for p in seq.image_paths] == [
        f"{n:08d}.jpg" for n in truth["test/seq_d"]["image"]
    ]


def test_pandora_crop_and_intrinsics_after_resize(pandora):
    root, _ = pandora
    seq = read_pandora(root).splits["val"][0]
    assert seq.crop == PANDORA_CROP == Crop(top=-433, bottom=-10)
    k = net(seq)
    # rows [-433:-10] of 720 = rows 287..709 (423 rows), full 1280 width, then 200x66
    sx, sy = 200 / 1280, 66 / 423
    assert k.fx == pytest.approx(1452.267863 * sx)
    assert k.fy == pytest.approx(1438.239667 * sy)
    assert k.cx == pytest.approx((607.192313 + 0.5) * sx - 0.5)
    assert k.cy == pytest.approx((348.549486 - 287 + 0.5) * sy - 0.5)


# --------------------------------------------------------------------------- Udacity challenge 2
@pytest.fixture(scope="module")
def udacity(tmp_path_factory):
    root = tmp_path_factory.mktemp("udacity")
    truth = {
        name: write_udacity_recording(root / name, n, seed=i)
        for i, (name, n) in enumerate({"HMB_1": 12, "HMB_2": 10, "HMB_4": 9, "HMB_5": 9}.items())
    }
    truth["Ch2_001"] = write_udacity_evaluation(root / "Ch2_001", 8)
    return root, truth


def test_udacity_center_camera_radians_to_degrees_in_time_order(udacity):
    root, truth = udacity
    scan = read_udacity(root)
    assert scan.problems == []
    seqs = {s.name.split("/", 1)[1]: s for s in scan.sequences}
    assert set(seqs) == {"HMB_1", "HMB_2", "HMB_4", "HMB_5", "Ch2_001"}
    seq = seqs["HMB_1"]
    t = truth["HMB_1"]
    assert len(seq) == 12  # center rows only
    assert [p.name for p in seq.image_paths] == [f"{ts}.jpg" for ts in t["center_ts"]]
    assert all(p.parent.name == "center" for p in seq.image_paths)
    np.testing.assert_allclose(seq.steering_deg, np.degrees(t["center_angle"]), atol=1e-4)
    np.testing.assert_allclose(seq.timestamps_s, t["center_ts"] * 1e-9)
    np.testing.assert_allclose(seq.extras["speed_mps"], t["speed"], atol=1e-5)
    k = net(seq)
    assert (seq.intrinsics.width, seq.intrinsics.height) == (640, 480)
    assert k.fy == pytest.approx(320 / math.tan(math.radians(30)) * 66 / 280)  # crop top 200
    assert check_images(scan) == []


def test_udacity_recordings_are_split_whole_and_the_evaluation_set_is_test(udacity):
    root, truth = udacity
    scan = read_udacity(root)
    assert [s.name for s in scan.splits["test"]] == ["test/Ch2_001"]
    (test,) = scan.splits["test"]
    np.testing.assert_allclose(test.steering_deg, np.degrees(truth["Ch2_001"]["angle"]), atol=1e-4)
    names = [s.name for s in scan.splits["train"] + scan.splits["val"]]
    assert sorted(n.split("/")[1] for n in names) == ["HMB_1", "HMB_2", "HMB_4", "HMB_5"]
    assert scan.splits["val"] and scan.splits["train"]
    again = read_udacity(root)
    assert [s.name for s in again.sequences] == [s.name for s in scan.sequences]  # seeded


def test_udacity_side_cameras_get_their_offset(udacity):
    root, truth = udacity
    scan = read_udacity(
        root, cameras=["left", "right"], camera_offset_deg={"left": 3.0, "right": -3.0}
    )
    seqs = {s.name.split("/", 1)[1]: s for s in scan.sequences if "HMB_2" in s.name}
    assert set(seqs) == {"HMB_2/left", "HMB_2/right"}
    assert {s.split for s in seqs.values()} == {seqs["HMB_2/left"].split}  # same split
    want = np.degrees(truth["HMB_2"]["left_angle"])
    np.testing.assert_allclose(seqs["HMB_2/left"].steering_deg, want + 3.0, atol=1e-4)
    np.testing.assert_allclose(seqs["HMB_2/right"].steering_deg, want - 3.0, atol=1e-4)
    assert seqs["HMB_2/left"].image_paths[0].parent.name == "left"
    with pytest.raises(ConfigError, match="^cameras has .*center, left, right"):
        read_udacity(root, cameras=["front"])


# --------------------------------------------------------------------------- Udacity simulator
def test_udacity_sim_windows_paths_header_and_units(tmp_path):
    truth = write_udacity_sim(tmp_path / "run1", 20, header=True, paths="windows")
    write_udacity_sim(tmp_path / "run2", 20, header=False, paths="posix", seed=1)
    write_udacity_sim(tmp_path / "run3", 20, header=True, paths="relative", seed=2)
    scan = read_udacity_sim(tmp_path, chunk_frames=None)
    assert scan.problems == []
    seqs = {s.name.split("/", 1)[1]: s for s in scan.sequences}
    assert set(seqs) == {"run1", "run2", "run3"}
    seq = seqs["run1"]
    assert len(seq) == 20  # the header line is not a frame
    assert [p.name for p in seq.image_paths] == truth["center"]
    assert seq.image_paths[0].parent == tmp_path / "run1" / "IMG"
    np.testing.assert_allclose(seq.steering_deg, truth["steering"] * 25, atol=1e-4)
    np.testing.assert_allclose(seq.extras["speed_mps"], truth["speed"] * 0.44704, rtol=1e-5)
    np.testing.assert_allclose(np.diff(seq.timestamps_s), 0.067, atol=1e-6)
    assert len(seqs["run2"]) == 20  # no header: every line is a frame
    assert check_images(scan) == []
    k = net(seq)  # 320x160, rows 60..134 kept
    assert k.fy == pytest.approx(160 / math.tan(math.radians(30)) * 66 / 75)


def test_udacity_sim_side_cameras_default_offset_is_5_degrees(tmp_path):
    truth = write_udacity_sim(tmp_path, 12)
    scan = read_udacity_sim(tmp_path, cameras=["left", "right"], split_ratios=[1, 0, 0])
    by_cam = {s.name.rsplit("/", 1)[1]: s for s in scan.sequences}
    np.testing.assert_allclose(by_cam["left"].steering_deg, truth["steering"] * 25 + 5, atol=1e-4)
    np.testing.assert_allclose(by_cam["right"].steering_deg, truth["steering"] * 25 - 5, atol=1e-4)


def test_udacity_sim_splits_at_clock_gaps_and_into_chunks(tmp_path):
    write_udacity_sim(tmp_path, 30, gap_after=9)
    scan = read_udacity_sim(tmp_path, chunk_frames=8, split_ratios=[1, 0, 0])
    lengths = [len(s) for s in scan.sequences]
    assert lengths == [8, 2, 8, 8, 4]  # 10 frames before the pause, 20 after, chunks of 8
    for seq in scan.sequences:
        assert np.all(np.diff(seq.timestamps_s) < 1.0)


def test_udacity_sim_file_name_clock():
    a = image_timestamp_s("center_2016_12_01_13_30_48_287.jpg")
    b = image_timestamp_s("C:\\x\\IMG\\left_2016_12_01_13_30_49_004.jpg")
    assert b - a == pytest.approx(0.717)
    assert image_timestamp_s("frame_0001.jpg") is None


def test_udacity_problems_name_the_sequence_they_belong_to_in_split_folders(tmp_path):
    for i, split in enumerate(("train", "val", "test")):
        write_udacity_recording(tmp_path / split / f"HMB_{i}", 6, seed=i, shuffle=False)
    csv = tmp_path / "train" / "HMB_0" / "interpolated.csv"
    lines = csv.read_text().splitlines()
    row = lines[8].split(",")  # a center_camera row (after the header and 6 left rows)
    row[6] = "abc"
    lines[8] = ",".join(row)
    csv.write_text("\n".join(lines) + "\n")
    scan = read_udacity(tmp_path)
    (problem,) = scan.problems
    assert problem.sequence == "train/HMB_0" == scan.splits["train"][0].name  # so skip can drop it
