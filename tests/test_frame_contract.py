"""The frame contract (``steerlab.data.frame_contract``): one typed record of what a frame goes
through between the camera and the network, built where the data is read, stored in the
checkpoint as plain values and read back unchanged; crops parsed and checked in one place."""

from __future__ import annotations

import dataclasses
import io
import json

import cv2
import numpy as np
import pytest
import torch

from steerlab.data.cache import crop_resize_bgr
from steerlab.data.camera import (
    Crop,
    Intrinsics,
    network_orientation_maps,
    normalise_orientation_maps,
)
from steerlab.data.datamodule import SteeringDataModule
from steerlab.data.dataset_sources import FolderSource
from steerlab.data.frame_contract import FrameContract, crop_bounds, parse_crop
from steerlab.data.readers.folder import read_folder_dataset
from steerlab.errors import ConfigError, DataError, config_scope

SIM = FrameContract(Crop(top=56, bottom=128), 66, 200, raw_size=(320, 160), dataset="sim")


def test_a_known_raw_size_resolves_the_crop_to_absolute_pixels():
    assert SIM.crop == Crop(56, 128, 0, 320)
    slices = FrameContract(Crop(top=60, bottom=-25), raw_size=(320, 160))  # dataset.crop form
    assert slices.crop == Crop(60, 135, 0, 320)
    unknown = FrameContract(Crop(top=60, bottom=-25))  # frames of several sizes
    assert unknown.crop == Crop(top=60, bottom=-25)
    assert unknown.bounds((320, 200)) == (60, 175, 0, 320)


def test_the_contract_is_frozen_and_other_cameras_get_new_ones():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SIM.crop = Crop()  # type: ignore[misc]
    other = SIM.with_crop(Crop(top=300, bottom=620), (1280, 720))
    assert other.crop == Crop(300, 620, 0, 1280) and other.raw_size == (1280, 720)
    assert SIM.crop == Crop(56, 128, 0, 320) and SIM.raw_size == (320, 160)  # unchanged
    assert other.height == SIM.height and other.orientation_norm == SIM.orientation_norm


@pytest.mark.parametrize(
    "contract",
    [SIM, FrameContract(Crop(top=-40), 33, 100, None, "RGB", "linear", "minmax", None, None)],
)
def test_stored_form_is_plain_values_and_reads_back_equal(contract, tmp_path):
    stored = contract.to_dict()
    assert json.loads(json.dumps(stored)) == stored
    buf = io.BytesIO()
    torch.save({"preprocess": stored}, buf)
    buf.seek(0)
    loaded = torch.load(buf, weights_only=True)["preprocess"]  # what checkpoints allow
    assert FrameContract.from_dict(loaded) == contract


def test_prepare_is_the_frame_caches_preparation():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (160, 320, 3), dtype=np.uint8)
    want = crop_resize_bgr(np.ascontiguousarray(rgb[..., ::-1]), Crop(56, 128), 66, 200, 3)
    got = SIM.prepare(rgb)
    assert got.dtype == np.uint8 and got.flags.c_contiguous and np.array_equal(got, want)
    assert np.array_equal(SIM.prepare_bgr(np.ascontiguousarray(rgb[..., ::-1])), want)
    with pytest.raises(DataError, match=r"a 640x320 frame, but the crop \(rows 56:128"):
        SIM.prepare(np.zeros((320, 640, 3), np.uint8))


def test_maps_are_the_cameras_for_the_crop_normalised_as_stored():
    cam = Intrinsics(250.0, 240.0, 161.5, 77.0, 320, 160)
    rad = SIM.maps_rad(cam)
    np.testing.assert_array_equal(rad, network_orientation_maps(cam, Crop(56, 128), 66, 200))
    minmax = dataclasses.replace(SIM, orientation_norm="minmax")
    np.testing.assert_array_equal(
        minmax.normalise_maps(rad), normalise_orientation_maps(rad, "minmax")
    )
    with pytest.raises(DataError, match="intrinsics are for 640x320 frames but the crop"):
        SIM.maps_rad(cam.resize(640, 320))


@pytest.mark.parametrize(
    "crop, why",
    [
        (Crop(top=-200), "top=-200 is outside its rows 0..160"),
        (Crop(right=9999), "right=9999 is outside its cols 0..320"),
        (Crop(bottom=161), "bottom=161 is outside its rows 0..160"),
        (Crop(top=100, bottom=90), r"it keeps no pixels \(rows 100:90, cols 0:320\)"),
        (Crop(left=-1, right=-1), r"it keeps no pixels \(rows 0:160, cols 319:319\)"),
    ],
)
def test_crop_bounds_refuse_crops_outside_the_frame_or_empty(crop, why):
    with pytest.raises(ConfigError, match=f"^crop=.* does not fit a 320x160 frame: {why}$") as err:
        crop_bounds(crop, (320, 160))
    assert err.value.keys == ("crop",)
    with pytest.raises(ConfigError, match="does not fit a 320x160 frame"):
        FrameContract(crop, raw_size=(320, 160))


def test_negative_values_count_from_the_end_only_where_they_are_slices():
    assert crop_bounds(Crop(top=-100), (320, 160)) == (60, 160, 0, 320)  # dataset.crop
    with pytest.raises(ConfigError, match=r"^crop=\{top:-100,.*: top=-100 is negative$"):
        crop_bounds(Crop(top=-100), (320, 160), from_end=False)  # a camera's raw pixels
    with pytest.raises(ConfigError, match="top=-100 is negative"):
        SIM.with_crop(Crop(top=-100), (320, 160))
    with pytest.raises(ConfigError, match=r"^crop.top=-100 is negative"):
        SIM.with_crop(Crop(top=-100))  # refused before any frame is seen
    assert parse_crop({"top": -100}) == Crop(top=-100)


def test_parse_crop_names_the_option():
    assert parse_crop(None) is None
    assert parse_crop({"top": 5, "bottom": None}) == Crop(top=5)
    unknown = r"^dataset\.crop has unknown keys \['up'\]"
    with pytest.raises(ConfigError, match=unknown), config_scope("dataset"):
        parse_crop({"up": 1})
    with pytest.raises(ConfigError, match=r"^crop.left=True is not valid"):
        parse_crop({"left": True})
    with pytest.raises(ConfigError, match=r"^crop.left=1.5 is not valid"):
        parse_crop({"left": 1.5})


def test_other_fields_are_checked():
    with pytest.raises(ConfigError, match="interpolation='cubic' is not valid"):
        FrameContract(interpolation="cubic")
    with pytest.raises(ConfigError, match="color='BGR' is not valid"):
        FrameContract(color="BGR")
    with pytest.raises(ConfigError, match="height=0 must be an integer >= 1"):
        FrameContract(height=0)


def test_for_sequences_takes_the_data_sets_crop_and_raw_size(folder_dataset):
    scan = read_folder_dataset(folder_dataset, Crop(top=5, bottom=-5))
    (size,) = {(s.intrinsics.width, s.intrinsics.height) for s in scan.sequences}
    contract = FrameContract(height=20, width=40).for_sequences(scan.sequences)
    assert contract.raw_size == size
    assert contract.crop == Crop(5, size[1] - 5, 0, size[0])
    bad = read_folder_dataset(folder_dataset, Crop(top=size[1]))
    with pytest.raises(ConfigError, match=rf"does not fit a {size[0]}x{size[1]} frame"):
        FrameContract().for_sequences(bad.sequences)


def test_the_datamodule_builds_the_contract_where_it_reads_the_data(folder_dataset, tmp_path):
    dm = SteeringDataModule(
        FolderSource(folder_dataset, crop={"top": 5, "bottom": -5}),
        tmp_path / "cache",
        height=20,
        width=40,
        progress=False,
        orientation_norm="minmax",
    )
    dm.prepare_data()
    dm.setup("fit")
    contract = dm.contract
    w, h = contract.raw_size
    assert contract == FrameContract(
        Crop(5, h - 5, 0, w), 20, 40, (w, h), "RGB", "area", "minmax", "folder", None
    )
    # the training frames are the contract's preparation of the raw frames
    seq = dm.scan.splits["train"][0]
    rgb = cv2.cvtColor(cv2.imread(str(seq.image_paths[0])), cv2.COLOR_BGR2RGB)
    assert np.array_equal(dm.cache.frames[dm.cache.sequences[0].start], contract.prepare(rgb))
    np.testing.assert_array_equal(dm.maps[0], contract.normalise_maps(dm.cache.maps_rad[0]))
    frames, camera = dm.raw_example(frames=2)
    assert frames.shape == (2, h, w, 3) and (camera.width, camera.height) == (w, h)


def test_a_dataset_crop_outside_the_frames_stops_before_caching(folder_dataset, tmp_path):
    dm = SteeringDataModule(
        FolderSource(folder_dataset, crop={"right": 9999}), tmp_path / "cache", progress=False
    )
    outside = r"^dataset\.crop=\{.*right:9999\} does not fit a "
    with pytest.raises(ConfigError, match=outside), config_scope("data", source="dataset"):
        dm.prepare_data()
    assert not (tmp_path / "cache").exists()
