"""The richer simulator world: scenarios, obstacles, the planned path, collisions, weather,
the held-out test camera, and how the renderer draws obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from steerlab.errors import ConfigError
from steerlab.sim import Road, SimConfig, SimWorld
from steerlab.sim.appearance import Appearance, sample_weather_appearance
from steerlab.sim.render.renderer import Renderer
from steerlab.sim.rig import default_rig
from steerlab.sim.road import CrossSection
from steerlab.sim.scenario import MIXED, SCENARIOS
from steerlab.sim.scene import (
    CAR_HALF_WIDTH_M,
    CLEARANCE_M,
    OBSTACLE_KINDS,
    Obstacle,
    Scene,
    _rectangles_overlap,
    place_obstacles,
)


def _box(kind="stalled_car", s=60.0, d=1.75, length=4.5, width=1.8, height=1.5):
    return Obstacle(kind, s, d, length, width, height, (0.6, 0.1, 0.1))


def test_rural_is_the_classic_world():
    w = SimWorld(SimConfig(scenario="rural"), seed=4)
    assert w.section == CrossSection(3.5)
    assert w.obstacles == [] and w.scene.side_roads == []
    assert w.appearance.weather in ("clear", "overcast") or w.appearance.wetness == 0


@pytest.mark.parametrize("name", [*SCENARIOS, "mixed"])
def test_every_scenario_builds_a_world_with_its_features(name):
    worlds = [SimWorld(SimConfig(scenario=name), seed=s, road_length_m=2500) for s in range(4)]
    for w in worlds:
        sc = w.scenario
        assert sc.name in (MIXED if name == "mixed" else (name,))
        lo, hi = sc.lane_width_m_range
        assert lo <= w.section.lane_width_m <= hi
        assert sc.speed_mps_range[0] - 1e-9 <= w.cruise_base <= sc.speed_mps_range[1] + 1e-9
        if sc.obstacles_per_km >= 1:
            assert w.obstacles, f"{sc.name}: expected obstacles on 2.5 km"
        kinds = dict(sc.obstacle_kinds)
        assert all(o.kind in kinds for o in w.obstacles)


def test_planned_path_passes_every_obstacle_with_clearance():
    road = Road.straight(2000.0)
    section = CrossSection(3.3)
    rng = np.random.default_rng(0)
    kinds = {k: 1.0 for k in OBSTACLE_KINDS}
    obstacles = place_obstacles(rng, road, section, 10.0, kinds, 50.0, 1800.0, 60.0)
    assert {o.kind for o in obstacles} == set(OBSTACLE_KINDS)
    scene = Scene(road, section, obstacles, design_speed_mps=15.0)
    plan = scene.plan_array
    assert plan.max() <= section.lane_centre_m + 1e-9
    assert plan.min() >= -section.lane_centre_m - 1e-9
    for o in obstacles:
        along = (road.s >= o.s_m - 3.7) & (road.s <= o.s_m + o.length_m + 1.0)
        # the car's right side passes left of the obstacle's left side with the clearance,
        # unless the obstacle leaves the lane centre free anyway or the left lane is the limit
        right_side = plan[along] + CAR_HALF_WIDTH_M
        needed = o.left_m - CLEARANCE_M
        ok = (right_side <= needed + 1e-6) | np.isclose(plan[along], -section.lane_centre_m)
        ok |= np.isclose(plan[along], section.lane_centre_m) & (
            section.lane_centre_m + CAR_HALF_WIDTH_M <= needed + 1e-6
        )
        assert ok.all(), o


def test_stalled_car_makes_the_expert_change_lanes_and_back():
    road = Road.straight(1200.0)
    scene_box = _box(s=300.0)
    w = SimWorld(SimConfig(scenario="obstacles"), seed=1, road_length_m=1200.0)
    scene = Scene(road, CrossSection(3.5), [scene_box], design_speed_mps=15.0)
    w.reset(lateral_offset_m=0.0, heading_error_deg=0.0, scene=scene)
    offsets = []
    while w.state.s_m < 420.0:
        st = w.step(w.expert_steering())
        assert not st.collision
        offsets.append((st.s_m, st.road_offset_m))
    offsets = np.array(offsets)
    at_box = offsets[(offsets[:, 0] > 300) & (offsets[:, 0] < 304.5), 1]
    assert at_box.max() < 0.0  # in the left lane while passing
    assert offsets[-1, 1] == pytest.approx(1.75, abs=0.15)  # back in the right lane
    assert offsets[offsets[:, 0] < 200, 1] == pytest.approx(1.75, abs=0.15)


def test_rectangle_overlap_hand_cases():
    a = (0.0, 0.0, 0.0, 2.0, 1.0)
    assert _rectangles_overlap(a, (3.9, 0.0, 0.0, 2.0, 1.0))
    assert not _rectangles_overlap(a, (4.1, 0.0, 0.0, 2.0, 1.0))
    assert not _rectangles_overlap(a, (0.0, 2.1, 0.0, 2.0, 1.0))
    # rotated 90 degrees: its half length now lies along y
    assert _rectangles_overlap(a, (0.0, 2.9, math.pi / 2, 2.0, 1.0))
    assert not _rectangles_overlap(a, (0.0, 3.1, math.pi / 2, 2.0, 1.0))
    # diagonal: corner-to-corner gap
    assert not _rectangles_overlap(a, (4.5, 2.5, math.pi / 4, 1.0, 1.0))


def test_collision_is_detected_when_driving_into_an_obstacle():
    road = Road.straight(800.0)
    w = SimWorld(SimConfig(scenario="obstacles"), seed=2, road_length_m=800.0)
    scene = Scene(road, CrossSection(3.5), [_box(s=80.0)], design_speed_mps=15.0)
    w.reset(lateral_offset_m=0.0, heading_error_deg=0.0, scene=scene)
    hit_at = None
    for _ in range(200):
        st = w.step(0.0)  # straight on, in the right lane, into the stalled car
        if st.collision:
            hit_at = st.s_m
            break
    assert hit_at is not None
    # the car's front (3.7 m ahead of the rear axle) reaches the box's start at s = 80
    assert 80.0 - 3.7 - 1.5 < hit_at <= 80.0 - 3.7 + 0.5


def test_weather_presets():
    rng = np.random.default_rng(0)
    for weights, name in (
        ((1, 0, 0, 0), "clear"),
        ((0, 1, 0, 0), "overcast"),
        ((0, 0, 1, 0), "dusk"),
        ((0, 0, 0, 1), "wet"),
    ):
        look = sample_weather_appearance(rng, weights)
        assert look.weather == name
    dusk = sample_weather_appearance(rng, (0, 0, 1, 0))
    assert dusk.brightness < 0.65 and dusk.sky_horizon[0] > dusk.sky_horizon[2]
    wet = sample_weather_appearance(rng, (0, 0, 0, 1))
    assert wet.wetness >= 0.5


def test_wet_road_mirrors_the_sky_at_grazing_angles():
    road = Road.straight(600.0)
    rig = default_rig()
    dry = Appearance.plain()
    from dataclasses import replace

    wet = replace(dry, wetness=1.0)
    a = Renderer(road, rig, dry).render((10.0, 1.75, 0.0)).astype(float)
    wet_renderer = Renderer(road, rig, wet)
    b = wet_renderer.render((10.0, 1.75, 0.0)).astype(float)
    col = int(rig.intrinsics.cx)  # straight ahead: the right lane's asphalt
    horizon = int(math.ceil(rig.horizon_row()))
    no_hood = np.nonzero(wet_renderer._layers.hood_alpha[:, col] < 0.01)[0]
    far_row, near_row = horizon + 3, int(no_hood.max())
    assert near_row > far_row + 10
    gain_far = b[far_row, col].mean() - a[far_row, col].mean()
    gain_near = b[near_row, col].mean() - a[near_row, col].mean()
    assert gain_far > gain_near > 0


def _render_with(obstacles, pose=(10.0, 1.75, 0.0), shadows=False):
    from dataclasses import replace

    road = Road.straight(600.0)
    scene = Scene(road, CrossSection(3.5), obstacles, sun_azimuth_rad=0.0, sun_elevation_rad=0.5)
    look = replace(Appearance.plain(), shadow_darkness=0.45 if shadows else 0.0)
    return Renderer(road, default_rig(), look, scene).render(pose)


def _changed_columns(img, base):
    diff = np.abs(img.astype(int) - base.astype(int)).sum(axis=2) > 30
    cols = np.nonzero(diff.any(axis=0))[0]
    rows = np.nonzero(diff.any(axis=1))[0]
    return cols, rows


def test_obstacles_are_drawn_in_perspective():
    base = _render_with([])
    rig = default_rig()
    widths = {}
    for dist in (20.0, 40.0):
        # a box centred on the camera's line (d = 1.75 is where the car drives)
        img = _render_with([_box(s=10.0 + rig.forward_m + dist, length=1.0, width=2.0)])
        cols, rows = _changed_columns(img, base)
        assert cols.size and rows.size
        widths[dist] = cols.max() - cols.min() + 1
        expected = rig.intrinsics.fx * 2.0 / dist
        assert widths[dist] == pytest.approx(expected, rel=0.2)
        centre = 0.5 * (cols.max() + cols.min())
        assert centre == pytest.approx(rig.intrinsics.cx, abs=2.0)
    assert widths[20.0] / widths[40.0] == pytest.approx(2.0, rel=0.15)


def test_near_obstacle_occludes_far_one():
    rig = default_rig()
    near = _box(s=10.0 + rig.forward_m + 15.0, length=1.0, width=2.0, height=1.0)
    far = Obstacle("debris", 10.0 + rig.forward_m + 30.0, 1.75, 1.0, 1.0, 0.5, (0.1, 0.1, 0.9))
    both = _render_with([near, far])
    only_near = _render_with([near])
    # the far (blue, smaller in the image) box lies entirely behind the near one's silhouette
    assert np.array_equal(both, only_near)
    only_far = _render_with([far])
    assert not np.array_equal(only_far, _render_with([]))


def test_obstacles_cast_shadows_away_from_the_sun():
    # the sun in the east (azimuth 0 = +x, the driving direction): shadows fall towards the car
    box = _box(s=40.0, length=1.0, width=2.0, height=2.0)
    lit = _render_with([box]).astype(int)
    shaded = _render_with([box], shadows=True).astype(int)
    darker = shaded.sum(axis=2) < lit.sum(axis=2) - 10
    rows = np.nonzero(darker.any(axis=1))[0]
    assert rows.size
    _, box_rows = _changed_columns(_render_with([box]), _render_with([]))
    # the shadow lies on the ground in front of the box (nearer the car: lower in the image)
    assert rows.max() > box_rows.max()


def test_obstacle_behind_the_camera_is_not_drawn():
    base = _render_with([], pose=(20.0, 1.75, 0.0))
    img = _render_with([_box(s=2.0)], pose=(20.0, 1.75, 0.0))
    assert np.array_equal(img, base)


def test_held_out_test_camera():
    cfg = SimConfig(test_hfov_deg_range=(86.0, 88.0), test_principal_shift_frac=(0.08, -0.02))
    train = SimWorld(cfg, seed=3)
    test = SimWorld(cfg, seed=3, test_rig=True)
    assert 50.0 <= train.rig.hfov_deg <= 80.5
    intr = test.rig.intrinsics
    assert intr.cx == pytest.approx((intr.width - 1) / 2 + 0.08 * intr.width, abs=1.0)
    assert intr.cy == pytest.approx((intr.height - 1) / 2 - 0.02 * intr.height, abs=1.0)
    assert 85.5 <= test.rig.hfov_deg <= 88.5
    assert cfg.has_test_rig and not SimConfig().has_test_rig


@pytest.mark.parametrize(
    "kwargs, option",
    [
        ({"scenario": "moon"}, "scenario"),
        ({"test_principal_shift_frac": (0.5, 0.0)}, "test_principal_shift_frac"),
        ({"test_hfov_deg_range": (90.0, 80.0)}, "test_hfov_deg_range"),
    ],
)
def test_scenario_options_are_validated(kwargs, option):
    with pytest.raises(ConfigError, match=option) as e:
        SimConfig(**kwargs)
    if option == "scenario":
        assert "highway" in str(e.value) and "mixed" in str(e.value)


def test_scenario_generation_is_deterministic():
    cfg = SimConfig(scenario="mixed")
    a = SimWorld(cfg, seed=11, road_length_m=1500)
    b = SimWorld(cfg, seed=11, road_length_m=1500)
    assert a.scenario == b.scenario and a.obstacles == b.obstacles
    pose = a.state.pose
    assert np.array_equal(a.renderer.render(pose), b.renderer.render(pose))
