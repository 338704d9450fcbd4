"""The simulator's expert: it follows the planned path, drives every world without help, and
the world gives it roads that can be driven (barriers that follow the bend, curve speeds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from steerlab.evaluation.closed_loop import ExpertPolicy, drive_episode, drive_seed, drive_world
from steerlab.sim import Road, SimConfig, SimWorld
from steerlab.sim.expert import lookahead_m, path_following_wheel_deg
from steerlab.sim.road import CrossSection
from steerlab.sim.scenario import MIXED
from steerlab.sim.scene import BARRIER_SAGITTA_M, Obstacle, Scene, barrier_pieces
from steerlab.sim.vehicle import BicycleModel, VehicleState

ROADS_PER_WORLD = 100


@pytest.mark.slow
@pytest.mark.parametrize("world", MIXED)
def test_the_expert_drives_100_roads_of_every_world_without_an_intervention(world):
    """The label's source never needs help: no lane departure (1 m from the path) and no
    collision on 100 held-out roads of 300 m per world (the drive seeds of the evaluation)."""
    config = SimConfig(scenario=world)
    events = {}
    for episode in range(ROADS_PER_WORLD):
        seed = drive_seed(0, world, episode)
        result = drive_episode(drive_world(config, seed, 300.0), ExpertPolicy(), 300.0)
        if result.events:
            events[seed] = result.events
    assert events == {}


def _scene_on(road: Road) -> Scene:
    return Scene(road, CrossSection(3.5))


def test_on_an_arc_the_expert_steers_the_lane_centre_curvature():
    """On the lane centre of a right bend of 20 m, heading along it: exactly the wheel angle
    of the lane's own circle, radius 20 - 1.75 = 18.25 m (15 x atan(2.7 / 18.25) = 126.2 deg)."""
    road = Road.arc(20.0, length_m=200.0)
    scene = _scene_on(road)
    model = BicycleModel()
    s = 60.0
    x, y = road.point_at(s, 1.75)
    car = VehicleState(x, y, road.pose_at(s)[2], 8.0)
    expected = 15.0 * math.degrees(math.atan(2.7 / 18.25))
    assert path_following_wheel_deg(model, car, scene.path, s) == pytest.approx(126.2, abs=0.2)
    assert path_following_wheel_deg(model, car, scene.path, s) == pytest.approx(expected, abs=0.2)


def test_the_correction_steers_back_to_the_path_gently():
    """0.5 m right of the lane centre on a straight at 10 m/s, heading along the road: the
    curvature -2 e / l^2 with l = 5 + 10 = 15 m, i.e. 15 x atan(2.7 x -1 / 225) = -10.3 deg;
    yawed 2 deg right on the centre: -2 sin(2 deg) / 15 -> -10.8 deg."""
    road = Road.straight(300.0)
    scene = _scene_on(road)
    model = BicycleModel()
    assert lookahead_m(10.0) == 15.0
    x, y = road.point_at(100.0, 1.75 + 0.5)
    off = path_following_wheel_deg(model, VehicleState(x, y, 0.0, 10.0), scene.path, 100.0)
    assert off == pytest.approx(-10.3, abs=0.05)
    x, y = road.point_at(100.0, 1.75)
    yawed = VehicleState(x, y, math.radians(2.0), 10.0)
    turn = path_following_wheel_deg(model, yawed, scene.path, 100.0)
    assert turn == pytest.approx(-10.8, abs=0.05)


def test_the_label_without_noise_is_the_expert_command():
    """``expert_deg`` in the generated columns is what the world's expert steers; with no
    driver noise and no recoveries the label is that command (the rate limit never binds on
    this rural road)."""
    from steerlab.sim.generate import simulate_sequence  # the generator's own columns

    config = SimConfig(steering_noise_deg=0.0, recoveries_per_min=0.0, frames_per_sequence=40)
    _, cols, _ = simulate_sequence(config, seed=3)
    assert np.allclose(cols["steering_deg"], cols["expert_deg"], atol=1e-9)


def test_a_long_barrier_on_a_bend_becomes_pieces_that_follow_it():
    """A 16 m barrier on a 25 m bend as one straight box would leave the road's offset by
    16^2 / (8 x 25) = 1.28 m at its ends; its pieces keep within BARRIER_SAGITTA_M and cover
    the same stretch. On a straight it stays one box."""
    barrier = Obstacle("road_works", 50.0, 2.5, 16.0, 2.0, 1.0, (0.9, 0.4, 0.1))
    pieces = barrier_pieces(Road.arc(25.0, length_m=200.0), barrier)
    assert len(pieces) > 1
    assert all(p.length_m**2 / (8 * 25.0) <= BARRIER_SAGITTA_M + 1e-9 for p in pieces)
    assert pieces[0].s_m == 50.0
    assert pieces[-1].s_m + pieces[-1].length_m == pytest.approx(66.0)
    assert barrier_pieces(Road.straight(200.0), barrier) == [barrier]


def test_the_planned_path_clears_a_box_by_its_corners_on_a_bend():
    """A straight box on a right bend reaches further left at its corners than its left side:
    the planned path keeps its clearance from the corners."""
    road = Road.arc(30.0, length_m=300.0)
    box = Obstacle("parked_car", 100.0, 2.6, 6.0, 1.8, 1.5, (0.5, 0.5, 0.5))
    scene = Scene(road, CrossSection(3.5), [box])
    sagitta = 6.0**2 / (8 * 30.0)
    assert scene.plan(103.0) == pytest.approx(box.left_m - sagitta - 0.9 - 0.6, abs=0.03)


def test_the_car_reaches_a_curve_at_its_speed():
    """Braking for a curve is placed early enough for the speed controller's lag: the car
    enters a 40 m curve (2 m/s^2 allowed: 8.9 m/s) from 20 m/s within 10 % of that speed
    (9.6 m/s; placed for no lag it entered at 11.1 m/s, 24 % above)."""
    config = SimConfig(speed_mps_range=(20.0, 20.0), lateral_accel_mps2_range=(2.0, 2.0))
    world = SimWorld(config, seed=1, road_length_m=900.0)
    road = Road.arc(40.0, length_m=900.0, straight_m=300.0)
    world.reset(road=road, lateral_offset_m=0.0, heading_error_deg=0.0, speed_mps=20.0)
    while world.state.s_m < 300.0:
        world.step(world.expert_steering())
    assert world.state.speed_mps <= math.sqrt(2.0 * 40.0) * 1.10


def test_two_obstacles_close_together_are_passed_in_one_smooth_manoeuvre():
    """Two parked cars 45 m apart: one manoeuvre (no return to the lane between them, no kink
    where two ramps would cross), and the path's curvature stays within the ramp's own peak,
    10 / sqrt(3) x offset / ramp^2 for the smootherstep (the kink made it a spike of 1/m)."""
    road = Road.straight(600.0)
    cars = [Obstacle("parked_car", s, 3.0, 4.5, 1.8, 1.5, (0.5, 0.5, 0.5)) for s in (150.0, 195.0)]
    scene = Scene(road, CrossSection(3.5), cars, design_speed_mps=8.0)
    assert len(scene._manoeuvres()) == 1
    (_, _, target), ramp = scene._manoeuvres()[0], 25.0
    assert target == pytest.approx(3.0 - 0.9 - 0.9 - 0.6)
    assert scene.plan(172.0) == pytest.approx(target)  # held between the two cars
    peak = 10 / math.sqrt(3) * (1.75 - target) / ramp**2
    assert np.abs(scene.path.kappa).max() <= peak * 1.02


def test_a_world_reset_to_a_seed_is_the_world_of_that_seed():
    """``reset(seed)`` after another episode gives the state ``SimWorld(config, seed)`` gives:
    nothing of the previous drive (its speed) leaks into the start."""
    config = SimConfig(speed_mps_range=(20.0, 28.0))
    world = SimWorld(config, seed=11)
    for _ in range(80):
        world.step(world.expert_steering())
    for seed in range(5):
        assert world.reset(seed) == SimWorld(config, seed=seed).state
