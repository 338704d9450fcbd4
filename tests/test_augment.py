"""Clip augmentation: a mirrored clip is what a mirrored camera would see."""

import numpy as np
import pytest
import torch

from steerlab.data.augment import ClipAugment, mirror_orientation_maps
from steerlab.data.camera import Intrinsics, normalise_orientation_maps, orientation_maps
from steerlab.errors import ConfigError


def test_mirrored_maps_are_the_mirrored_cameras_maps():
    k = Intrinsics(150.0, 140.0, 90.0, 30.0, 200, 66)  # principal point left of centre
    mirrored_camera = Intrinsics(150.0, 140.0, 199 - 90.0, 30.0, 200, 66)
    got = mirror_orientation_maps(orientation_maps(k))
    np.testing.assert_allclose(got, orientation_maps(mirrored_camera), atol=1e-6)
    for norm in ("scale", "minmax"):  # normalising after mirroring stays consistent
        np.testing.assert_allclose(
            normalise_orientation_maps(got, norm),
            normalise_orientation_maps(orientation_maps(mirrored_camera), norm),
            atol=1e-6,
        )


def test_flip_negates_steering_and_mirrors_frames():
    frames = np.arange(2 * 3 * 2 * 4, dtype=np.uint8).reshape(2, 3, 2, 4)
    target = np.array([5.0, -12.5], dtype=np.float32)
    out, y = ClipAugment(flip_prob=1.0).apply(frames, target, flip=True)
    np.testing.assert_array_equal(out, frames[..., ::-1])
    np.testing.assert_array_equal(y, [-5.0, 12.5])
    same, y2 = ClipAugment().apply(frames, target, flip=False)
    np.testing.assert_array_equal(same, frames)
    np.testing.assert_array_equal(y2, target)


def test_brightness_scales_within_bounds():
    torch.manual_seed(0)
    frames = np.full((1, 3, 2, 2), 100, dtype=np.uint8)
    aug = ClipAugment(brightness=0.2)
    values = {int(aug.apply(frames, np.zeros(1), False)[0][0, 0, 0, 0]) for _ in range(50)}
    assert min(values) >= 80 and max(values) <= 120 and len(values) > 5


def test_bad_augment_values():
    with pytest.raises(ConfigError, match="flip_prob"):
        ClipAugment(flip_prob=1.5)
    with pytest.raises(ConfigError, match="brightness"):
        ClipAugment(brightness=-0.1)
