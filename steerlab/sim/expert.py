"""The expert driver: path following on the planned path, human-like noise, and recoveries.

**What the label is.** ``steering_deg`` of frame ``i`` is the steering-WHEEL angle (degrees,
positive = right) that the expert driver commands at the frame's time ``t_i``, computed from the
car's state at ``t_i`` (the state the frame's image shows):

    label_i = rate_limit( expert(state_i) + noise_i )

* ``expert``: the noise-free command of ``path_following_wheel_deg``: the curvature of the
  planned path (the lane centre, moved around obstacles) plus a gentle correction of the car's
  distance and heading from it, taken out over ``lookahead = 5 m + 1 s * speed``. It is
  ``SimWorld.expert_steering``, and ``frames.csv`` records it as ``expert_deg``;
* ``noise``: a slow Ornstein-Uhlenbeck wander of the driver's hands (std ``steering_noise_deg``,
  time constant 1 s);
* ``rate_limit``: the driver turns the wheel at most ``MAX_DRIVER_RATE_DEG_S`` (250 deg/s).

In normal driving the car is steered by exactly this command (so the label is what a steering
angle sensor records, up to the actuator's lag). During a *perturbation episode* (a Poisson
process, ``recoveries_per_min``) the car is steered by ``label + perturbation``: a smooth
sin^2-shaped pulse lasting ``recovery_duration_s_range`` whose peak adds a yaw rate drawn from
``recovery_yaw_rate_deg_s_range`` (either direction). The label stays the expert's command from
the *perturbed* state, so images of a car that drifted off-centre or off-heading are labelled
with the steering that brings it back. ``frames.csv`` records the perturbation
(``perturbation_deg``, ``applied_steering_deg = steering_deg + perturbation_deg``) and a
``recovery`` flag (1 from a perturbation's start until 2 s after its end).
"""

from __future__ import annotations

import math

import numpy as np

from steerlab.sim.scene import PlannedPath
from steerlab.sim.vehicle import BicycleModel, VehicleState

MAX_DRIVER_RATE_DEG_S = 250.0
NOISE_TIME_CONSTANT_S = 1.0
RECOVERY_TAIL_S = 2.0


def lookahead_m(speed_mps: float) -> float:
    """The expert's preview distance (m): 5 m plus 1 s of travel, a human-like preview.

    Lateral and heading errors are taken out over about this distance (the correction gains
    of ``path_following_wheel_deg``), so a 1 degree heading error asks for a few degrees of
    steering wheel, not the twitchy response of a short preview.
    """
    return 5.0 + 1.0 * max(speed_mps, 0.0)


def path_following_wheel_deg(
    model: BicycleModel, car: VehicleState, path: PlannedPath, s_m: float, preview_s: float = 0.05
) -> float:
    """Steering-wheel angle (deg, + = right) that keeps the car on the planned path.

    ``s_m`` is the arc length of the car's projection on the road. With ``e`` the car's
    (rear axle's) signed distance from the path (+ = right of it), ``psi`` its heading minus
    the path's heading there, ``kappa_p`` the path's curvature and ``l = lookahead_m(v)``::

        kappa = kappa_p(s + v * preview_s) - 2 sin(psi) / l - 2 e / l**2

    and the wheel angle drives that curvature. The first term follows the road's (and the
    avoidance manoeuvre's) bends exactly, read a little ahead for the frame the command is held
    (``preview_s``: half a frame, ``SimWorld`` passes ``dt / 2``);
    the others are the linearised pure-pursuit correction towards a point ``l`` ahead on the path
    (damping ratio 0.71). Plain pure pursuit also turns in by the curve it sees ``l`` ahead and so
    cut the inside of every sharp corner by up to a metre (and into parked cars); this expert
    stays within centimetres of the path.
    """
    x, y, heading, _ = path.at(s_m)
    c, s = math.cos(heading), math.sin(heading)
    e = -(car.x_m - x) * s + (car.y_m - y) * c
    psi = math.remainder(car.heading_rad - heading, 2 * math.pi)
    lead = path.curvature_at(s_m + max(car.speed_mps, 0.0) * preview_s)
    look = lookahead_m(car.speed_mps)
    kappa = lead - 2.0 * math.sin(psi) / look - 2.0 * e / look**2
    return model.curvature_to_wheel_deg(kappa)


class ExpertDriver:
    """Turns the expert's commands into labels and applied steering (noise, limits, recoveries).

    Call ``act(command_deg, speed_mps)`` once per frame, in order; it returns
    ``(label_deg, applied_deg, perturbation_deg, recovering)``.
    """

    def __init__(
        self,
        rng: np.random.Generator,
        model: BicycleModel,
        dt_s: float,
        noise_deg: float = 0.8,
        recoveries_per_min: float = 5.0,
        yaw_rate_deg_s_range: tuple[float, float] = (8.0, 20.0),
        duration_s_range: tuple[float, float] = (0.8, 2.0),
        warmup_s: float = 2.0,
    ):
        self.rng = rng
        self.model = model
        self.dt = dt_s
        self.noise_deg = noise_deg
        self.rate = recoveries_per_min / 60.0
        self.yaw_range = yaw_rate_deg_s_range
        self.duration_range = duration_s_range
        self.warmup_s = warmup_s
        self.t = 0.0
        self.noise = float(rng.normal(0.0, noise_deg)) if noise_deg > 0 else 0.0
        self.label: float | None = None
        self._pert_start: float | None = None
        self._pert_len = 0.0
        self._pert_amp = 0.0
        self._pert_end = -1e9

    def _noise_step(self) -> float:
        if self.noise_deg <= 0:
            return 0.0
        a = math.exp(-self.dt / NOISE_TIME_CONSTANT_S)
        self.noise = a * self.noise + math.sqrt(1 - a * a) * self.noise_deg * float(
            self.rng.normal()
        )
        return self.noise

    def _perturbation(self, speed_mps: float) -> float:
        t = self.t
        idle = self._pert_start is None and t >= max(
            self.warmup_s, self._pert_end + RECOVERY_TAIL_S
        )
        if idle and self.rate > 0 and self.rng.random() < self.rate * self.dt:
            self._pert_start = t
            self._pert_len = float(self.rng.uniform(*self.duration_range))
            yaw = math.radians(self.rng.uniform(*self.yaw_range))
            sign = 1.0 if self.rng.random() < 0.5 else -1.0
            delta = math.atan(yaw * self.model.wheelbase_m / max(speed_mps, 3.0))
            self._pert_amp = sign * self.model.road_to_wheel_deg(delta)
        if self._pert_start is None:
            return 0.0
        phase = (t - self._pert_start) / self._pert_len
        if phase >= 1.0:
            self._pert_end = self._pert_start + self._pert_len
            self._pert_start = None
            return 0.0
        return self._pert_amp * math.sin(math.pi * phase) ** 2

    def act(self, command_deg: float, speed_mps: float) -> tuple[float, float, float, bool]:
        raw = command_deg + self._noise_step()
        if self.label is None:
            label = raw
        else:
            max_step = MAX_DRIVER_RATE_DEG_S * self.dt
            label = self.label + min(max(raw - self.label, -max_step), max_step)
        self.label = label
        pert = self._perturbation(speed_mps)
        recovering = self._pert_start is not None or self.t < self._pert_end + RECOVERY_TAIL_S
        self.t += self.dt
        return label, label + pert, pert, recovering
