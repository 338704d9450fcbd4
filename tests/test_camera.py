"""Intrinsics transforms and orientation maps."""

import math

import cv2
import numpy as np
import pytest

from steerlab.data.camera import (
    Crop,
    Intrinsics,
    network_orientation_maps,
    normalise_orientation_maps,
    orientation_maps,
)
from steerlab.errors import DataError

PANDORA = Intrinsics(1452.267863, 1438.239667, 607.192313, 348.549486, 1280, 720)


def test_maps_follow_the_paper_formula():
    k = Intrinsics(100.0, 50.0, 10.0, 5.0, 200, 20)
    m = orientation_maps(k)
    assert m.shape == (2, 20, 200)
    assert m[0, 0, 10] == pytest.approx(0.0)  # u = cx
    assert m[0, 3, 110] == pytest.approx(math.pi / 4)  # u - cx = fx
    assert m[0, 0, 0] == pytest.approx(math.atan2(-10, 100))
    assert m[1, 15, 7] == pytest.approx(math.atan2(10, 50))  # v - cy = 10
    assert np.all(m[0] == m[0, :1])  # theta depends on u only, beta on v only
    assert np.all(m[1] == m[1, :, :1])


def test_crop_and_resize_use_opencv_pixel_centres():
    k = Intrinsics(100.0, 100.0, 1.5, 1.5, 4, 4)
    half = k.resize(2, 2)
    assert (half.fx, half.cx, half.cy) == (50.0, 0.5, 0.5)  # centre stays the centre
    c = Intrinsics(100.0, 90.0, 50.0, 40.0, 100, 80).crop(top=10, left=20, height=30, width=60)
    assert (c.cx, c.cy, c.width, c.height, c.fy) == (30.0, 30.0, 60, 30, 90.0)
    assert Crop(top=-433, bottom=-10).bounds(720, 1280) == (287, 710, 0, 1280)
    with pytest.raises(DataError, match="outside"):
        k.crop(0, 0, 5, 4)


def test_pandora_maps_match_the_released_code_route():
    """Released code: maps at 1280x720, crop rows [-433:-10], cv2.resize to 200x66."""
    full = np.degrees(orientation_maps(PANDORA))
    released = np.stack([cv2.resize(np.ascontiguousarray(m[-433:-10]), (200, 66)) for m in full])
    ours = np.degrees(network_orientation_maps(PANDORA, Crop(top=-433, bottom=-10), 66, 200))
    assert ours.shape == (2, 66, 200)
    assert np.abs(ours - released).max() < 0.05


def test_distortion_uses_undistorted_rays():
    k = Intrinsics(300.0, 300.0, 159.5, 119.5, 320, 240)
    plain = network_orientation_maps(k, Crop(), 60, 80)
    same = network_orientation_maps(k, Crop(), 60, 80, np.zeros(5))
    np.testing.assert_array_equal(plain, same)
    barrel = network_orientation_maps(k, Crop(), 60, 80, np.array([-0.3, 0.1, 0, 0, 0]))
    # barrel distortion pulls edge pixels inwards: their true rays are wider than the pinhole's
    assert abs(barrel[0, 30, 0]) > abs(plain[0, 30, 0])
    assert barrel[0, 30, 40] == pytest.approx(plain[0, 30, 40], abs=1e-3)


def test_normalisation():
    m = orientation_maps(Intrinsics(100.0, 100.0, 0.0, 0.0, 101, 2))  # theta 0..45 deg
    scaled = normalise_orientation_maps(m, "scale")
    assert scaled[0, 0, 100] == pytest.approx(1.0)  # 45 deg -> 1
    assert scaled[0, 0, 0] == pytest.approx(0.0)
    mm = normalise_orientation_maps(m, "minmax")
    assert mm.min() == pytest.approx(0.0) and mm.max() == pytest.approx(1.0)
    with pytest.raises(DataError, match="scale, minmax"):
        normalise_orientation_maps(m, "zscore")
