"""``SimWorld``: one drivable episode (road, camera rig, look, car) with a small step API.

    world = SimWorld(SimConfig(), seed=7)     # or world.reset(seed)
    image = world.observe()                   # uint8 (H, W, 3) RGB from the current pose
    state = world.step(steering_deg)          # hold this steering-wheel angle for 1/fps s
    world.expert_steering()                   # what the expert would steer now (deg)
    world.expert_steering_at(x, y, heading, speed)   # ... from any other pose

Everything about an episode derives from its seed: the road, the rig, the look, the cruise
speed and the initial offset (and, in data generation, the expert's noise and perturbations),
so ``SimWorld(config, seed=sequence_seed(config.seed, "test", 3))`` is exactly the road and
camera of the generated ``test/seq_0003``. The speed is always the world's own controller:
a per-episode cruise speed that wanders slowly, reduced before curves so that the lateral
acceleration stays below the episode's comfortable limit. ``step`` only takes the steering.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from steerlab.data.sequence import SPLITS
from steerlab.errors import check_choice
from steerlab.sim import road as rd
from steerlab.sim.appearance import Appearance, sample_appearance, sample_weather_appearance
from steerlab.sim.config import SimConfig
from steerlab.sim.expert import path_following_wheel_deg
from steerlab.sim.render.renderer import Pose, Renderer
from steerlab.sim.rig import CameraRig, sample_rig
from steerlab.sim.scenario import Scenario, pick_scenario
from steerlab.sim.scene import Obstacle, Scene, place_obstacles, place_side_roads
from steerlab.sim.vehicle import BicycleModel, VehicleState

#: Substeps of the vehicle integration per frame.
SUBSTEPS = 10
#: Arc length where episodes start (m).
START_S_M = 15.0
#: An episode is done this far before the road's end (the view must not reach the end).
END_MARGIN_M = 300.0
#: ... or when the car is this far from the road centreline (m).
LOST_OFFSET_M = 40.0
_BRAKE_COMFORT_MPS2 = 1.5
#: Gain of the speed controller (1/s): acceleration = gain x (target - speed), clamped.
_SPEED_GAIN_PER_S = 0.8
#: the ``frames.csv`` columns of a state (``WorldState.columns``), in the file's order
STATE_COLUMNS = (
    "lateral_offset_m",
    "heading_error_deg",
    "road_curvature_1pm",
    "s_m",
    "x_m",
    "y_m",
    "heading_deg",
    "planned_offset_m",
    "path_error_m",
    "collision",
)


def sequence_seed(master_seed: int, split: str, index: int) -> int:
    """Episode seed of sequence ``index`` of ``split`` in a data set made with ``master_seed``."""
    check_choice("split", split, SPLITS)
    split_id = SPLITS.index(split)
    ss = np.random.SeedSequence([int(master_seed), split_id, int(index)])
    return int(ss.generate_state(1, dtype=np.uint64)[0])


@dataclass(frozen=True)
class WorldState:
    """The car and where it is on the road, after a ``reset`` or ``step``.

    ``steering_deg``: the steering-wheel angle applied at this instant (after the actuator's
    rate limit). ``lateral_offset_m``: rear axle from the centre of the right lane (+ = right);
    ``road_offset_m``: from the road centreline; ``planned_offset_m``: where the expert's path
    (the lane centre, or around an obstacle) is, from the centreline; ``path_error_m``:
    ``road_offset_m - planned_offset_m``. ``collision``: the car's footprint overlaps an
    obstacle. ``heading_error_deg``: car heading minus road
    direction (+ = pointing right). ``curvature_1pm``: road curvature at ``s_m`` (+ = bends
    right). ``on_road``: the rear axle is on the asphalt. ``done``: the end of the road is near
    or the car is lost (more than 40 m from the road).
    """

    time_s: float
    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    steering_deg: float
    accel_mps2: float
    s_m: float
    lateral_offset_m: float
    road_offset_m: float
    heading_error_deg: float
    curvature_1pm: float
    on_road: bool
    done: bool
    planned_offset_m: float = 0.0
    path_error_m: float = 0.0
    collision: bool = False

    @property
    def pose(self) -> Pose:
        return Pose(self.x_m, self.y_m, self.heading_rad)

    def columns(self) -> dict[str, float | int]:
        """The state's ``frames.csv`` columns (``steerlab.sim.generate``; ``STATE_COLUMNS``):
        where the car is on the road and its pose, in the data sets' units (heading in
        degrees, collision 0/1)."""
        return {
            "lateral_offset_m": self.lateral_offset_m,
            "heading_error_deg": self.heading_error_deg,
            "road_curvature_1pm": self.curvature_1pm,
            "s_m": self.s_m,
            "x_m": self.x_m,
            "y_m": self.y_m,
            "heading_deg": math.degrees(self.heading_rad),
            "planned_offset_m": self.planned_offset_m,
            "path_error_m": self.path_error_m,
            "collision": int(self.collision),
        }


class SimWorld:
    """A road world with one car; see the module docstring."""

    def __init__(
        self,
        config: SimConfig | None = None,
        seed: int = 0,
        *,
        road_length_m: float | None = None,
        test_rig: bool = False,
        lateral_offset_m: float | None = None,
        heading_error_deg: float | None = None,
    ):
        """``test_rig``: draw the camera from the config's held-out test rig, if it has one.
        ``lateral_offset_m`` / ``heading_error_deg``: the start, as in ``reset``."""
        self.config = config or SimConfig()
        self.test_rig = bool(test_rig)
        self.model = BicycleModel(self.config.wheelbase_m, self.config.steering_ratio)
        self.road_length_m = road_length_m or self.config.road_length_m()
        self.reset(seed, lateral_offset_m=lateral_offset_m, heading_error_deg=heading_error_deg)

    # ------------------------------------------------------------------ episode set-up
    def reset(
        self,
        seed: int | None = None,
        *,
        road: rd.Road | None = None,
        rig: CameraRig | None = None,
        appearance: Appearance | None = None,
        lateral_offset_m: float | None = None,
        heading_error_deg: float | None = None,
        speed_mps: float | None = None,
        scene: Scene | None = None,
    ) -> WorldState:
        """Start an episode from ``seed`` (the previous seed if None); return the first state.

        ``road``/``rig``/``appearance`` replace what the seed would draw, and so does ``scene``
        (obstacles, side roads, lane width, sun; its road is the episode's road).
        ``lateral_offset_m`` (from the planned path, + = right), ``heading_error_deg`` and
        ``speed_mps`` set the start.
        """
        if seed is not None:
            self.seed = int(seed)
        cfg = self.config
        ss = np.random.SeedSequence(self.seed)
        r_road, r_rig, r_look, r_speed, r_init, r_driver = (
            np.random.default_rng(s) for s in ss.spawn(6)
        )
        r_scenario, r_scene, r_section = (np.random.default_rng(s) for s in ss.spawn(3))
        self.driver_rng = r_driver
        self.scenario: Scenario = pick_scenario(cfg.scenario, r_scenario)
        sc = self.scenario
        if scene is not None:
            road = scene.road
        self.road = (
            road
            if road is not None
            else rd.generate_road(r_road, self.road_length_m, profile=sc.profile)
        )
        self.rig = rig or self._draw_rig(r_rig)
        self.appearance = appearance if appearance is not None else self._draw_look(r_look)
        speed_range = cfg.speed_mps_range or sc.speed_mps_range
        self.scene = scene or self._make_scene(r_scene, r_section, speed_range[1])
        self._renderer: Renderer | None = None
        # Speed behaviour of this episode's driver.
        self._speed_rng = r_speed
        lo, hi = speed_range
        self.cruise_base = float(r_speed.uniform(lo, hi))
        self._cruise_wander = 0.0
        self.lat_accel = float(r_speed.uniform(*cfg.lateral_accel_mps2_range))
        return self._start(r_init, lateral_offset_m, heading_error_deg, speed_mps)

    def _draw_rig(self, r_rig: np.random.Generator) -> CameraRig:
        """The episode's camera, from the config's ranges (its held-out test camera for a
        ``test_rig`` world, when it has one)."""
        cfg = self.config
        held_out = self.test_rig and cfg.has_test_rig
        return sample_rig(
            r_rig,
            cfg.width,
            cfg.height,
            cfg.test_hfov_deg_range if held_out and cfg.test_hfov_deg_range else cfg.hfov_deg_range,
            cfg.principal_offset_frac,
            cfg.mount_height_m_range,
            cfg.pitch_deg_range,
            principal_shift_frac=cfg.test_principal_shift_frac if held_out else None,
        )

    def _draw_look(self, r_look: np.random.Generator) -> Appearance:
        """The episode's look: the classic sampler, or the scenario's weather and tree
        shadows."""
        sc = self.scenario
        if sc.weather is None:
            return sample_appearance(r_look)
        return sample_weather_appearance(r_look, sc.weather, sc.tree_shadows)

    def _start(
        self,
        r_init: np.random.Generator,
        lateral_offset_m: float | None,
        heading_error_deg: float | None,
        speed_mps: float | None,
    ) -> WorldState:
        """Put the car at the episode's start (the offsets drawn from ``r_init`` where not
        given), with the wheel where the expert would hold it; the first state."""
        off = (
            lateral_offset_m
            if lateral_offset_m is not None
            else float(np.clip(r_init.normal(0, 0.3), -0.8, 0.8))
        )
        herr = (
            heading_error_deg
            if heading_error_deg is not None
            else float(np.clip(r_init.normal(0, 1.5), -4, 4))
        )
        s0 = START_S_M
        x, y = self.road.point_at(s0, self.scene.plan(s0) + off)
        _, _, th = self.road.pose_at(s0)
        self.time_s = 0.0
        self._s = s0
        v0 = (
            speed_mps
            if speed_mps is not None
            else self._speed_target(s0, self.cruise_base, self.cruise_base)
        )
        self.vehicle = VehicleState(x, y, th + math.radians(herr), v0, 0.0, 0.0)
        # Start with the wheel where the expert would hold it (no start-up transient).
        self.vehicle = replace(self.vehicle, wheel_deg=self.expert_steering())
        self._state = self._make_state()
        return self._state

    @property
    def renderer(self) -> Renderer:
        """The episode's renderer (built on first use)."""
        if self._renderer is None:
            self._renderer = Renderer(self.road, self.rig, self.appearance, self.scene)
        return self._renderer

    def _make_scene(self, r_scene, r_section, design_speed: float) -> Scene:
        sc, road = self.scenario, self.road
        lo, hi = sc.lane_width_m_range
        section = rd.CrossSection(float(r_section.uniform(lo, hi)) if hi > lo else lo)
        end = road.length_m - END_MARGIN_M + 100.0
        obstacles = place_obstacles(
            r_scene,
            road,
            section,
            sc.obstacles_per_km,
            dict(sc.obstacle_kinds),
            START_S_M + 60.0,
            end,
            min_gap_m=max(40.0, 5.0 * design_speed),
        )
        sides = place_side_roads(r_scene, sc.side_roads_per_km, START_S_M + 40.0, end)
        dusk = self.appearance.weather == "dusk"
        elev = r_scene.uniform(0.1, 0.25) if dusk else r_scene.uniform(0.35, 1.1)
        return Scene(
            road,
            section,
            obstacles,
            sides,
            sun_azimuth_rad=float(r_scene.uniform(-math.pi, math.pi)),
            sun_elevation_rad=float(elev),
            design_speed_mps=design_speed,
        )

    @property
    def section(self) -> rd.CrossSection:
        return self.scene.section

    @property
    def obstacles(self) -> list[Obstacle]:
        return self.scene.obstacles

    @property
    def intrinsics(self):
        return self.rig.intrinsics

    @property
    def state(self) -> WorldState:
        return self._state

    @property
    def lateral_offset_m(self) -> float:
        return self._state.lateral_offset_m

    @property
    def done(self) -> bool:
        return self._state.done

    # ------------------------------------------------------------------ per frame
    def observe(self) -> np.ndarray:
        """The camera image (uint8 (H, W, 3) RGB) from the current pose."""
        return self.renderer.render(self._state.pose)

    def expert_steering(self) -> float:
        """The expert's noise-free steering-wheel angle (deg, + = right) for the current state:
        it follows the planned path (the lane centre, moved around obstacles;
        ``steerlab.sim.expert.path_following_wheel_deg``)."""
        return path_following_wheel_deg(
            self.model, self.vehicle, self.scene.path, self._s, self.config.dt_s / 2
        )

    def expert_steering_at(
        self,
        x_m: float,
        y_m: float,
        heading_rad: float,
        speed_mps: float,
        s_hint: float | None = None,
    ) -> float:
        """``expert_steering`` for a car at another pose (rear axle ``x_m, y_m``, heading) and
        speed, ``s`` the pose's road projection (``s_hint``: a nearby arc length, for a local
        search)."""
        s, _ = self.road.project(x_m, y_m, s_hint=s_hint)
        car = VehicleState(x_m, y_m, heading_rad, speed_mps)
        return path_following_wheel_deg(self.model, car, self.scene.path, s, self.config.dt_s / 2)

    def pose_state(self, pose: Pose, s_hint: float | None = None) -> WorldState:
        """The state the car would have at ``pose`` (where it is on the road, collision);
        speed, wheel, acceleration and time are the current ones. Changes nothing."""
        car = replace(self.vehicle, x_m=pose.x_m, y_m=pose.y_m, heading_rad=pose.heading_rad)
        return self._state_of(car, self._s if s_hint is None else s_hint)

    def step(self, steering_deg: float) -> WorldState:
        """Command the steering-wheel angle (deg, + = right) for the next ``1 / fps`` seconds."""
        if not math.isfinite(steering_deg):
            raise ValueError(f"steering_deg must be finite, got {steering_deg}")
        dt = self.config.dt_s
        target = self._speed_target(self._s, self._cruise(dt), self.vehicle.speed_mps)
        accel = min(max(_SPEED_GAIN_PER_S * (target - self.vehicle.speed_mps), -4.0), 1.5)
        self.vehicle = self.model.step(self.vehicle, steering_deg, accel, dt, SUBSTEPS)
        self.time_s += dt
        self._state = self._make_state()
        return self._state

    def place_on_path(self, s_m: float) -> WorldState:
        """Put the car on the planned path at arc length ``s_m``, heading along the road, with
        the wheel where the expert would hold it (an intervention's reset); speed is kept."""
        x, y = self.road.point_at(s_m, self.scene.plan(s_m))
        th = self.road.pose_at(s_m)[2]
        self._s = s_m
        self.vehicle = replace(self.vehicle, x_m=x, y_m=y, heading_rad=th)
        self.vehicle = replace(self.vehicle, wheel_deg=self.expert_steering())
        self._state = self._make_state()
        return self._state

    # ------------------------------------------------------------------ helpers
    def _make_state(self) -> WorldState:
        state = self._state_of(self.vehicle, self._s)
        self._s = state.s_m
        return state

    def _state_of(self, v: VehicleState, s_hint: float) -> WorldState:
        s, d = self.road.project(v.x_m, v.y_m, s_hint=s_hint)
        _, _, th = self.road.pose_at(s)
        herr = math.degrees(math.remainder(v.heading_rad - th, 2 * math.pi))
        sec = self.scene.section
        plan = self.scene.plan(s)
        hit = bool(self.scene.obstacles) and (
            self.scene.collision(v.x_m, v.y_m, v.heading_rad, s) is not None
        )
        return WorldState(
            time_s=self.time_s,
            x_m=v.x_m,
            y_m=v.y_m,
            heading_rad=v.heading_rad,
            speed_mps=v.speed_mps,
            steering_deg=v.wheel_deg,
            accel_mps2=v.accel_mps2,
            s_m=s,
            lateral_offset_m=d - sec.lane_centre_m,
            road_offset_m=d,
            heading_error_deg=herr,
            curvature_1pm=self.road.curvature_at(s),
            on_road=abs(d) <= sec.asphalt_half_m,
            done=s >= self.road.length_m - END_MARGIN_M or abs(d) > LOST_OFFSET_M,
            planned_offset_m=plan,
            path_error_m=d - plan,
            collision=hit,
        )

    def _cruise(self, dt: float) -> float:
        """The driver's wished-for speed: the episode's base speed plus a slow wander."""
        tau, sigma = 15.0, 1.0
        a = math.exp(-dt / tau)
        self._cruise_wander = a * self._cruise_wander + math.sqrt(1 - a * a) * sigma * float(
            self._speed_rng.normal()
        )
        lo, hi = self.config.speed_mps_range or self.scenario.speed_mps_range
        return min(max(self.cruise_base + self._cruise_wander, lo), hi)

    def _speed_target(self, s: float, cruise: float, speed: float) -> float:
        """Cruise speed, capped so the car can brake comfortably to each curve's speed ahead.

        The speed controller follows a falling target ``1 / _SPEED_GAIN_PER_S`` seconds late,
        so the braking curve is placed that much travel (at ``speed``, the car's) earlier: the
        car reaches each curve at about its speed (lateral acceleration within the episode's
        limit), not 2 m/s above it."""
        road = self.road
        lag_m = max(speed, 0.0) / _SPEED_GAIN_PER_S
        i0 = int(s / road.step_m)
        i1 = min(int((s + 5.0 * cruise + 20.0 + lag_m) / road.step_m), road.kappa.size - 1)
        if i1 <= i0:
            return cruise
        k = np.abs(road.kappa[i0 : i1 + 1 : 4])
        dist = np.maximum(np.arange(k.size) * (4 * road.step_m) - lag_m, 0.0)
        v_curve2 = self.lat_accel / np.maximum(k, 1e-5)
        allowed = np.sqrt(v_curve2 + 2.0 * _BRAKE_COMFORT_MPS2 * dist)
        return float(min(cruise, allowed.min()))
