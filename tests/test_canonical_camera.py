"""camera=canonical: the warp into one pinhole (against the simulator's own render through that
pinhole), the mount's rotation, coverage refusals, the contract, the cache and the step."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from steerlab.data.camera import Intrinsics, orientation_maps
from steerlab.data.canonical import (
    CameraWarp,
    CanonicalCamera,
    Mount,
    mount_from_metadata,
)
from steerlab.data.frame_contract import FrameContract
from steerlab.errors import ConfigError, DataError
from steerlab.sim.config import SimConfig
from steerlab.sim.render.renderer import Renderer
from steerlab.sim.rig import sample_rig
from steerlab.sim.world import SimWorld

CANONICAL = CanonicalCamera()


def _renders(seed: int, pitch_error_deg: float = 0.0):
    """One pose of a simulator world seen through its own camera A (warped into the canonical
    camera) and through the canonical camera itself (same mount position, level)."""
    world = SimWorld(SimConfig(scenario="rural"), seed=seed)
    rig = world.rig
    canonical_rig = dataclasses.replace(
        rig, intrinsics=CANONICAL.intrinsics(200, 66), pitch_deg=0.0
    )
    pose = world.state.pose
    seen_a = Renderer(world.road, rig, world.appearance, world.scene).render(pose)
    seen_c = Renderer(world.road, canonical_rig, world.appearance, world.scene).render(pose)
    mount = Mount(pitch_deg=rig.pitch_deg + pitch_error_deg)
    warp = CameraWarp.build(rig.intrinsics, None, mount, CANONICAL, 200, 66)
    return warp.apply(seen_a).astype(float), seen_c.astype(float)


def _ground_error(warped: np.ndarray, reference: np.ndarray) -> float:
    """Mean |difference| (grey levels of 255) below the horizon (the sky's clouds are drawn
    per camera, so it is left out)."""
    horizon = int(math.ceil(CANONICAL.cy)) + 2
    return float(np.abs(warped - reference)[horizon:].mean())


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_warp_matches_a_render_through_the_canonical_camera(seed):
    # Bound: 6 grey levels of 255 below the horizon. What is left is resampling: camera A
    # renders the road at its own resolution (fx 190-345 px against the canonical 240), and
    # the warp interpolates it bilinearly, so lane-mark edges and the texture differ by a few
    # levels (measured 1.2-3.7 on these seeds); a pitch wrong by one degree (the smallest error
    # that matters: 4 px at fy 240) gives several times as much.
    warped, reference = _renders(seed)
    right = _ground_error(warped, reference)
    assert right < 6.0
    wrong = _ground_error(*_renders(seed, pitch_error_deg=1.0))
    assert wrong > 1.5 * right


def test_mount_rotation_signs():
    ahead = np.array([0.0, 0.0, 1.0])
    down = Mount(pitch_deg=10).rotation() @ ahead  # tilted down: straight ahead is above centre
    assert down[1] < 0 and down[2] > 0
    right = Mount(yaw_deg=10).rotation() @ ahead  # turned right: straight ahead is to the left
    assert right[0] < 0
    # rolled clockwise (seen from behind): a point to the right of the horizon appears higher
    rolled = Mount(roll_deg=10).rotation() @ np.array([1.0, 0.0, 1.0])
    assert rolled[1] < 0
    rot = Mount(pitch_deg=3, yaw_deg=-2, roll_deg=1).rotation()
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)


def test_level_centred_camera_with_the_canonical_intrinsics_is_the_identity():
    camera = CANONICAL.intrinsics(200, 66)
    warp = CameraWarp.build(camera, None, Mount(), CANONICAL, 200, 66)
    assert warp.shrink == 1
    u, v = np.meshgrid(np.arange(200), np.arange(66))
    np.testing.assert_allclose(warp.map_x, u, atol=1e-3)
    np.testing.assert_allclose(warp.map_y, v, atol=1e-3)


def test_pitch_moves_the_horizon_to_the_canonical_row():
    # A camera pitched down by p sees the horizon at row cy - fy tan(p); the warp samples that
    # row for the canonical horizon row (cy of the canonical camera), at the middle column.
    camera = Intrinsics(300.0, 300.0, 159.5, 79.5, 320, 160)
    warp = CameraWarp.build(camera, None, Mount(pitch_deg=4.0), CANONICAL, 200, 66)
    row = int(CANONICAL.cy)
    expected = 79.5 - 300.0 * math.tan(math.radians(4.0))
    assert warp.map_y[row, 100] == pytest.approx(expected, abs=0.5)
    # and a column straight ahead (canonical cx) comes from the camera's cx
    assert warp.map_x[row, 99] == pytest.approx(159.5 + 300.0 * (99 - 99.5) / 240.0, abs=1e-2)


def test_large_frames_are_shrunk_before_the_remap():
    camera = Intrinsics(1000.0, 1000.0, 639.5, 359.5, 1280, 720)
    warp = CameraWarp.build(camera, None, Mount(), CANONICAL, 200, 66)
    assert warp.shrink == 4  # 1000 / 240 px per canonical pixel
    frame = np.full((720, 1280, 3), 90, np.uint8)
    assert warp.apply(frame).shape == (66, 200, 3)
    assert (warp.apply(frame) == 90).all()


def test_every_default_simulator_camera_covers_the_canonical_view():
    rng = np.random.default_rng(0)
    for _ in range(300):
        rig = sample_rig(rng, 320, 160, (50.0, 80.0), 0.03, (1.2, 1.7), (1.0, 5.0))
        CameraWarp.build(rig.intrinsics, None, Mount(pitch_deg=rig.pitch_deg), CANONICAL, 200, 66)


def test_a_narrower_camera_is_refused_with_both_fields_of_view_and_the_fix():
    narrow = Intrinsics.from_hfov(40.0, 320, 160)
    with pytest.raises(DataError) as info:
        CameraWarp.build(narrow, None, Mount(), CANONICAL, 200, 66, "sequence train/seq_0007")
    message = str(info.value)
    assert "\n" not in message
    assert "sequence train/seq_0007" in message
    have = narrow.field_of_view_deg()[0]
    want = CANONICAL.intrinsics(200, 66).field_of_view_deg()[0]
    assert f"{have:.1f} x" in message and f"{want:.1f} x" in message
    assert "left" in message and "right" in message
    assert "camera.fx" in message


def test_a_pitch_that_leaves_the_view_outside_the_frame_is_refused():
    camera = Intrinsics.from_hfov(60.0, 320, 160)
    with pytest.raises(DataError, match="bottom"):
        CameraWarp.build(camera, None, Mount(pitch_deg=-25.0), CANONICAL, 200, 66)


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"pitch_deg": 45.0}, "beyond the \\+-30 degrees"),
        ({"pitch_deg": float("nan")}, "finite"),
        ({"yaw_deg": "left"}, "a number"),
    ],
)
def test_bad_mount_angles_are_refused_naming_the_sequence(bad, match):
    with pytest.raises(DataError, match=match) as info:
        mount_from_metadata({"mount": {"height_m": 1.4, **bad}}, "sequence train/a")
    assert str(info.value).startswith("sequence train/a: ")


def test_a_calibration_without_angles_is_level():
    assert mount_from_metadata({}, "x") == (Mount(), False)
    assert mount_from_metadata({"mount": {"height_m": 1.5}}, "x") == (Mount(), False)
    assert mount_from_metadata({"mount": {"pitch_deg": 2.0}}, "x") == (Mount(pitch_deg=2.0), True)


@pytest.mark.parametrize(
    "values, match",
    [({"fx": 0.0}, "> 0"), ({"fy": float("inf")}, "finite"), ({"cy": float("nan")}, "finite")],
)
def test_bad_canonical_values_are_refused(values, match):
    with pytest.raises(ConfigError, match=match):
        CanonicalCamera(**values)


@pytest.mark.parametrize("fx", [float("inf"), float("nan"), 0.0, -1.0])
def test_bad_intrinsics_are_refused(fx):
    with pytest.raises(DataError):
        Intrinsics(fx, 300.0, 159.5, 79.5, 320, 160)


def test_nan_distortion_is_refused():
    camera = Intrinsics.from_hfov(65.0, 320, 160)
    with pytest.raises(DataError, match="distortion"):
        CameraWarp.build(camera, np.array([np.nan, 0, 0, 0, 0]), Mount(), CANONICAL, 200, 66)


def test_distortion_is_undone_by_the_warp():
    # A point seen through a distorted lens lands, after the warp, where the canonical pinhole
    # puts its ray: the map at that canonical pixel points at its distorted raw pixel.
    import cv2

    camera = Intrinsics(250.0, 250.0, 160.0, 80.0, 320, 160)
    dist = np.array([-0.25, 0.05, 0.0, 0.0, 0.0])
    warp = CameraWarp.build(camera, dist, Mount(), CANONICAL, 200, 66)
    u, v = 30, 50  # a canonical pixel off centre, where the distortion is strong
    ray = np.array([[(u - CANONICAL.cx) / CANONICAL.fx, (v - CANONICAL.cy) / CANONICAL.fy, 1.0]])
    k = np.array([[250.0, 0, 160.0], [0, 250.0, 80.0], [0, 0, 1]])
    raw, _ = cv2.projectPoints(ray, np.zeros(3), np.zeros(3), k, dist)
    assert warp.map_x[v, u] == pytest.approx(raw[0, 0, 0], abs=0.05)
    assert warp.map_y[v, u] == pytest.approx(raw[0, 0, 1], abs=0.05)


def test_the_contract_stores_the_canonical_camera_and_warps_frames():
    contract = FrameContract(canonical=CanonicalCamera(fx=230.0), raw_size=(320, 160))
    again = FrameContract.from_dict(contract.to_dict())
    assert again == contract and again.canonical == CanonicalCamera(fx=230.0)
    assert again.camera_mode == "canonical"
    assert FrameContract.from_dict({}).canonical is None  # an older checkpoint: native
    camera = Intrinsics.from_hfov(65.0, 640, 320)  # any size: each camera its own warp
    rgb = np.random.default_rng(0).integers(0, 255, (320, 640, 3), dtype=np.uint8)
    with pytest.raises(DataError, match="warp"):
        contract.prepare(rgb)
    warp = contract.warp(camera, None, Mount(pitch_deg=2.0))
    chw = contract.prepare(rgb, warp)
    assert chw.shape == (3, 66, 200) and chw.dtype == np.uint8
    np.testing.assert_array_equal(chw, warp.apply(rgb).transpose(2, 0, 1))
    # the maps are the canonical camera's, whatever the camera
    maps = contract.maps_rad(Intrinsics.from_hfov(80.0, 320, 160))
    np.testing.assert_array_equal(maps, orientation_maps(contract.canonical.intrinsics(200, 66)))
