"""Tests of the built-in driving simulator (steerlab.sim)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from steerlab.data.readers.folder import read_folder_dataset
from steerlab.errors import ConfigError, DataError
from steerlab.sim import (
    DEFAULT_CROP,
    LANE_CENTRE_M,
    SIM_VERSION,
    Appearance,
    BicycleModel,
    ExpertDriver,
    Renderer,
    Road,
    SimConfig,
    SimWorld,
    VehicleState,
    default_rig,
    generate_dataset,
    generate_road,
    read_dataset_info,
    sequence_seed,
    simulate_sequence,
)
from steerlab.sim import generate as gen_module
from steerlab.sim.road import ASPHALT_HALF_WIDTH_M, SHARP_RADIUS_M
from steerlab.sim.world import STATE_COLUMNS

TINY = dict(n_train=2, n_val=1, n_test=1, frames_per_sequence=12)


def quiet_driver(world: SimWorld) -> ExpertDriver:
    """The expert without noise or perturbations."""
    return ExpertDriver(
        world.driver_rng, world.model, world.config.dt_s, noise_deg=0.0, recoveries_per_min=0.0
    )


def drive(world: SimWorld, driver: ExpertDriver, frames: int) -> list[tuple]:
    out = []
    for _ in range(frames):
        st = world.state
        label, applied, _, _ = driver.act(world.expert_steering(), st.speed_mps)
        out.append((st, label))
        world.step(applied)
    return out


# --------------------------------------------------------------------------- vehicle
@pytest.mark.parametrize("wheel_deg", [90.0, -45.0, 200.0])
def test_bicycle_constant_steering_follows_circle(wheel_deg):
    model = BicycleModel(wheelbase_m=2.7, steering_ratio=15.0)
    delta = math.radians(wheel_deg / 15.0)
    radius = 2.7 / math.tan(delta)  # signed: > 0 turns right
    psi0 = 0.3
    state = VehicleState(x_m=5.0, y_m=-2.0, heading_rad=psi0, speed_mps=10.0, wheel_deg=wheel_deg)
    # Centre of the circle: to the right of the car (right = (-sin, cos)) for a right turn.
    cx, cy = 5.0 - radius * math.sin(psi0), -2.0 + radius * math.cos(psi0)
    for _ in range(100):
        state = model.step(state, wheel_deg, 0.0, 0.1)
        assert math.hypot(state.x_m - cx, state.y_m - cy) == pytest.approx(abs(radius), rel=1e-9)
    # 10 s at 10 m/s: the heading turned by distance / radius, clockwise (= right) if positive.
    assert state.heading_rad - psi0 == pytest.approx(100.0 / radius, rel=1e-9)


def test_bicycle_actuator_limits():
    model = BicycleModel(max_rate_deg_s=400.0, max_wheel_deg=540.0)
    s = model.step(VehicleState(speed_mps=10.0), 1000.0, 0.0, 0.1)
    assert s.wheel_deg == pytest.approx(40.0)
    for _ in range(30):
        s = model.step(s, 1000.0, 0.0, 0.1)
    assert s.wheel_deg == pytest.approx(540.0)


# --------------------------------------------------------------------------- road
def test_road_signs_and_projection():
    road = Road.arc(100.0, length_m=300.0)  # bends right
    x, y, th = road.pose_at(100.0)
    assert th == pytest.approx(1.0, rel=1e-3)  # heading grows = clockwise = right
    assert y > 0  # +y is south: right of a car heading east
    for s, d in [(50.0, 1.75), (120.0, -3.0), (200.0, 0.4)]:
        px, py = road.point_at(s, d)
        s2, d2 = road.project(px, py, s_hint=s + 5.0)
        assert (s2, d2) == pytest.approx((s, d), abs=1e-3)
        s3, d3 = road.project(px, py)
        assert (s3, d3) == pytest.approx((s, d), abs=1e-3)


def test_generated_roads_mix_smooth_curves_both_ways():
    signs = set()
    sharp = gentle = 0
    for seed in range(8):
        road = generate_road(np.random.default_rng(seed), 2000.0)
        k = road.kappa
        assert np.abs(k).max() <= 1 / SHARP_RADIUS_M[0] + 1e-9
        assert np.abs(np.diff(k)).max() < 0.003 * road.step_m + 1e-9  # linear ramps, no steps
        assert np.mean(np.abs(k) < 1e-6) > 0.2  # straights
        assert road.length_m >= 2000.0 - road.step_m
        signs |= set(np.sign(k[np.abs(k) > 1e-3]).astype(int).tolist())
        sharp += int(np.any(np.abs(k) > 1 / SHARP_RADIUS_M[1] - 1e-9))
        gentle += int(np.any((np.abs(k) > 1 / 600.5) & (np.abs(k) < 1 / 149.5)))
    assert signs == {-1, 1}
    assert sharp >= 3 and gentle >= 6


def test_road_field_matches_exact_projection():
    road = generate_road(np.random.default_rng(3), 600.0)
    rng = np.random.default_rng(0)
    s = rng.uniform(10, 590, 500)
    d = rng.uniform(-6, 6, 500)
    pts = np.array([road.point_at(a, b) for a, b in zip(s, d, strict=True)], dtype=np.float32)
    fd, fs = road.field.lookup(pts[None, :, 0], pts[None, :, 1])
    ok = np.abs(d) < 5  # away from where another stretch could be nearer
    assert np.abs(fd[0] - d)[ok].max() < 0.05
    assert np.median(np.abs(fs[0] - s)) < 0.05
    fd, _ = road.field.lookup(np.float32([[1e5]]), np.float32([[-1e5]]))
    assert fd[0, 0] > 100  # far from the road


# --------------------------------------------------------------------------- expert
def test_expert_steers_zero_on_straight_road_at_lane_centre():
    world = SimWorld(SimConfig(), seed=1)
    world.reset(road=Road.straight(2000.0), lateral_offset_m=0.0, heading_error_deg=0.0)
    assert world.expert_steering() == pytest.approx(0.0, abs=1e-9)
    assert world.state.lateral_offset_m == pytest.approx(0.0, abs=1e-9)
    for st, label in drive(world, quiet_driver(world), 100):
        assert abs(label) < 1e-6
        assert abs(st.lateral_offset_m) < 1e-6
    # With the human-like noise the labels stay small around zero.
    world.reset(road=Road.straight(2000.0), lateral_offset_m=0.0, heading_error_deg=0.0)
    driver = ExpertDriver(world.driver_rng, world.model, 0.1, noise_deg=0.8, recoveries_per_min=0)
    labels = np.array([lab for _, lab in drive(world, driver, 200)])
    assert np.abs(labels).max() < 5.0


@pytest.mark.parametrize("radius", [80.0, -80.0, 300.0])
def test_curve_right_gives_positive_label(radius):
    world = SimWorld(SimConfig(), seed=2)
    world.reset(
        road=Road.arc(radius, length_m=3000.0, straight_m=40.0),
        lateral_offset_m=0.0,
        heading_error_deg=0.0,
    )
    frames = drive(world, quiet_driver(world), 120)
    steady = [(st, lab) for st, lab in frames if st.s_m > 120.0]
    assert len(steady) > 20
    # Right lane: the lane's radius is the road's minus the lane offset (both signed).
    lane_kappa = 1.0 / (radius - LANE_CENTRE_M)
    expected = world.model.curvature_to_wheel_deg(lane_kappa)
    for st, label in steady:
        assert np.sign(label) == np.sign(radius)
        assert label == pytest.approx(expected, rel=0.05)
        assert abs(st.lateral_offset_m) < 0.1


def test_recovery_labels_oppose_the_perturbation():
    config = SimConfig(recoveries_per_min=20.0)
    pert, corr = [], []
    for i in range(4):
        world, cols, _ = simulate_sequence(config, sequence_seed(5, "train", i))
        p = np.array(cols["perturbation_deg"])
        y = np.array(cols["steering_deg"])
        ff = np.array([world.model.curvature_to_wheel_deg(k) for k in cols["road_curvature_1pm"]])
        m = np.abs(p) > 5
        pert.append(p[m])
        corr.append((y - ff)[m])
        applied = np.array(cols["applied_steering_deg"])
        assert applied == pytest.approx(y + p, abs=1e-5)
    p, c = np.concatenate(pert), np.concatenate(corr)
    assert p.size > 20
    assert np.mean(np.sign(p) * c) < -3.0  # the label steers against the perturbation


def test_label_distribution_is_long_tailed():
    config = SimConfig()
    labels = []
    for i in range(config.n_train):
        _, cols, _ = simulate_sequence(config, sequence_seed(config.seed, "train", i))
        labels.append(cols["steering_deg"])
    y = np.concatenate(labels)
    assert y.size == config.n_train * config.frames_per_sequence
    share = np.mean(np.abs(y) < 5.0)
    assert 0.3 < share < 0.85
    assert np.abs(y).max() > 20.0
    assert y.min() < -10.0 and y.max() > 10.0


# --------------------------------------------------------------------------- rendering
def _road_mask(img: np.ndarray) -> np.ndarray:
    """Asphalt/markings in a plain rendering: grey (grass is clearly green)."""
    f = img.astype(np.int32)
    return (f[..., 1] - f[..., 0] < 12) & (np.abs(f[..., 2] - f[..., 1]) < 15)


def test_render_straight_road_is_left_right_symmetric():
    rig = default_rig(320, 160)
    assert rig.intrinsics.cx == pytest.approx((320 - 1) / 2)
    renderer = Renderer(Road.straight(600.0), rig, Appearance.plain())
    img = renderer.render((60.0, 0.0, 0.0))  # on the road centreline, heading along it
    assert img.shape == (160, 320, 3) and img.dtype == np.uint8
    diff = np.abs(img.astype(np.int32) - img[:, ::-1].astype(np.int32))
    assert diff.mean() < 0.5
    assert diff.max() <= 24
    mask = _road_mask(img)
    horizon = int(math.ceil(rig.horizon_row()))
    assert not mask[: horizon - 1].any()  # the sky is above the horizon
    row = horizon + 20
    cols = np.nonzero(mask[row])[0]
    assert cols.size > 10
    assert (cols.min() + cols.max()) / 2 == pytest.approx(159.5, abs=1.0)


@pytest.mark.parametrize("radius", [60.0, -60.0])
def test_render_curve_right_bends_right_in_the_image(radius):
    rig = default_rig(320, 160)
    renderer = Renderer(Road.arc(radius, 500.0, straight_m=20.0), rig, Appearance.plain())
    img = renderer.render((10.0, LANE_CENTRE_M, 0.0))
    mask = _road_mask(img)
    horizon = int(math.ceil(rig.horizon_row()))
    far = mask[horizon + 2 : horizon + 8]
    u = np.nonzero(far)[1]
    assert u.size > 5
    assert np.sign(u.mean() - rig.intrinsics.cx) == np.sign(radius)


def test_render_from_any_pose():
    world = SimWorld(SimConfig(), seed=4)
    road = world.road
    x, y, th = road.pose_at(100.0)
    poses = [
        (
            x - 20 * math.sin(th),
            y + 20 * math.cos(th),
            th - math.pi / 2,
        ),  # off-road, facing the road
        (x, y, th + math.pi),  # backwards
        (1e5, -1e5, 1.0),  # far from everything
        (x, y, th + 40.0),  # unwrapped heading
    ]
    for pose in poses:
        img = world.renderer.render(pose)
        assert img.shape == (world.config.height, world.config.width, 3) and img.dtype == np.uint8
        assert img.std() > 1.0
        assert np.array_equal(img, world.renderer.render(pose))
    # Driving off the road in closed loop works and is reported.
    world.reset()
    states = [world.step(60.0) for _ in range(40)]
    assert not all(st.on_road for st in states)
    assert max(st.road_offset_m for st in states) > 10.0
    assert world.observe().shape == (world.config.height, world.config.width, 3)


def test_render_is_deterministic_per_seed():
    a = SimWorld(SimConfig(), seed=11)
    b = SimWorld(SimConfig(), seed=11)
    c = SimWorld(SimConfig(), seed=12)
    assert np.array_equal(a.observe(), b.observe())
    assert not np.array_equal(a.observe(), c.observe())
    a.step(3.0)
    b.step(3.0)
    assert np.array_equal(a.observe(), b.observe())


def test_step_api_closed_loop_with_expert():
    world = SimWorld(SimConfig(), seed=21)
    st = world.reset(21)
    assert st.time_s == 0.0 and st.on_road and not st.done
    for _ in range(200):
        st = world.step(world.expert_steering())
        assert st.on_road
        assert abs(world.lateral_offset_m) < 1.0
    assert st.time_s == pytest.approx(20.0)
    assert 1.0 < st.speed_mps <= world.config.top_speed_mps() + 1e-6
    with pytest.raises(ValueError):
        world.step(float("nan"))


# --------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    ("kwargs", "option"),
    [
        ({"hfov_deg_range": (90.0, 40.0)}, "hfov_deg_range"),
        ({"workers": 0}, "workers"),
        ({"jpeg_quality": 101}, "jpeg_quality"),
        ({"frames_per_sequence": 0}, "frames_per_sequence"),
        ({"speed_mps_range": (5.0,)}, "speed_mps_range"),
        ({"n_train": 0, "n_val": 0, "n_test": 0}, "n_train"),
        ({"width": 10}, "width"),
    ],
)
def test_config_rejects_bad_values(kwargs, option):
    with pytest.raises(ConfigError, match=option):
        SimConfig(**kwargs)


def test_config_normalises_values_and_names_the_first_bad_one():
    cfg = SimConfig(width=64.0, hfov_deg_range=[40, 60], speed_mps_range=(5, 9), fps=20)
    assert (cfg.width, cfg.hfov_deg_range, cfg.speed_mps_range) == (64, (40.0, 60.0), (5.0, 9.0))
    assert type(cfg.width) is int and type(cfg.fps) is float and cfg.test_hfov_deg_range is None
    with pytest.raises(ConfigError, match="pitch_deg_range=None"):  # only some ranges are optional
        SimConfig(pitch_deg_range=None)
    # the checks run field group by field group: the seed before the camera, the camera first
    with pytest.raises(ConfigError, match="^SimConfig.seed="):
        SimConfig(seed=-1, width=10, workers=0)
    with pytest.raises(ConfigError, match="^SimConfig.test_hfov_deg_range="):
        SimConfig(seed=-1, test_hfov_deg_range=(1, 2))


def test_state_columns_are_the_frames_csv_columns():
    state = SimWorld(SimConfig(), seed=1).state
    assert tuple(state.columns()) == STATE_COLUMNS
    _, cols, _ = simulate_sequence(SimConfig(frames_per_sequence=2), 1)
    assert tuple(cols)[-len(STATE_COLUMNS) :] == STATE_COLUMNS


def test_config_round_trip_and_crop():
    cfg = SimConfig.smoke(seed=3)
    assert SimConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="bogus"):
        SimConfig.from_dict({"bogus": 1})
    top, bottom, left, right = (DEFAULT_CROP[k] for k in ("top", "bottom", "left", "right"))
    assert 0 <= top < bottom <= cfg.height and 0 <= left < right <= cfg.width


# --------------------------------------------------------------------------- generation
@pytest.fixture(scope="module")
def smoke_dataset(tmp_path_factory) -> tuple[SimConfig, Path]:
    cfg = SimConfig.smoke(seed=7)
    out = tmp_path_factory.mktemp("sim") / "ds"
    assert generate_dataset(cfg, out, progress=False) == out
    return cfg, out


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_generated_dataset_reads_back(smoke_dataset):
    cfg, out = smoke_dataset
    scan = read_folder_dataset(out)
    assert scan.problems == []
    ds = scan.splits
    assert [len(ds[s]) for s in ("train", "val", "test")] == [3, 1, 1]
    assert sorted(p.name for p in (out / "train").iterdir()) == ["seq_0000", "seq_0001", "seq_0002"]
    for split in ("train", "val", "test"):
        for i, seq in enumerate(ds[split]):
            assert len(seq) == cfg.frames_per_sequence
            assert seq.labelled and np.all(np.isfinite(seq.steering_deg))
            assert np.allclose(np.diff(seq.timestamps_s), 0.1)
            assert (seq.intrinsics.width, seq.intrinsics.height) == (cfg.width, cfg.height)
            assert "speed_mps" in seq.extras and "throttle" in seq.extras
            world = SimWorld(cfg, sequence_seed(cfg.seed, split, i))
            assert seq.intrinsics.fx == pytest.approx(world.rig.intrinsics.fx, rel=1e-9)
            assert seq.intrinsics.cx == pytest.approx(world.rig.intrinsics.cx, rel=1e-9)
            calib = yaml.safe_load((out / split / f"seq_{i:04d}" / "calibration.yaml").read_text())
            mount = calib["mount"]
            assert mount["height_m"] == pytest.approx(world.rig.height_m, abs=1e-5)
            assert mount["pitch_deg"] == pytest.approx(world.rig.pitch_deg, abs=1e-5)
            assert 1.2 <= mount["height_m"] <= 1.7
    info = read_dataset_info(out)
    assert info["version"] == SIM_VERSION
    assert "workers" not in info["config"]  # how fast, not what: the file leaves it out
    assert SimConfig.from_dict({**info["config"], "workers": cfg.workers}) == cfg
    rigs = {round(s.intrinsics.fx, 3) for split in ds.values() for s in split}
    assert len(rigs) == 5  # every sequence has its own camera


def test_generation_is_deterministic(smoke_dataset, tmp_path):
    cfg, out = smoke_dataset
    again = generate_dataset(cfg, tmp_path / "again", progress=False)
    assert _files(out) == _files(again)
    other = generate_dataset(SimConfig.smoke(seed=8), tmp_path / "other", progress=False)
    a, b = _files(out), _files(other)
    assert a.keys() == b.keys()
    assert a["train/seq_0000/frames.csv"] != b["train/seq_0000/frames.csv"]
    assert a["train/seq_0000/images/000000.jpg"] != b["train/seq_0000/images/000000.jpg"]


def test_parallel_generation_matches_serial(tmp_path):
    serial = generate_dataset(SimConfig(**TINY, workers=1), tmp_path / "serial", progress=False)
    parallel = generate_dataset(SimConfig(**TINY, workers=2), tmp_path / "parallel", progress=True)
    assert _files(serial) == _files(parallel)


def test_failed_generation_leaves_no_output(tmp_path, monkeypatch):
    calls = []
    real = gen_module.write_sequence

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("disk full (simulated)")
        return real(*args, **kwargs)

    monkeypatch.setattr(gen_module, "write_sequence", failing)
    out = tmp_path / "ds"
    with pytest.raises(RuntimeError, match="disk full"):
        generate_dataset(SimConfig(**TINY, workers=1), out, progress=False)  # in this process
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary folder left either


def test_existing_output_is_refused_unless_overwrite(tmp_path):
    out = tmp_path / "ds"
    out.mkdir()
    (out / "stale.txt").write_text("old")
    with pytest.raises(DataError, match="already exists"):
        generate_dataset(SimConfig(**TINY), out, progress=False)
    generate_dataset(SimConfig(**TINY), out, progress=False, overwrite=True)
    assert not (out / "stale.txt").exists()
    assert (out / "dataset.yaml").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]


def test_road_is_long_enough_for_a_sequence():
    cfg = SimConfig(speed_mps_range=(20.0, 20.0), frames_per_sequence=300)
    world, cols, _ = simulate_sequence(cfg, 123)
    assert len(cols["steering_deg"]) == 300
    assert not world.state.done
    assert max(abs(v) for v in cols["lateral_offset_m"]) < ASPHALT_HALF_WIDTH_M
