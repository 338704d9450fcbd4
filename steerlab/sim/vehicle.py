"""Kinematic bicycle model, referenced at the rear-axle midpoint.

World frame and signs as in ``steerlab.sim.road`` (x east, y south, heading clockwise from +x,
positive = right). With road-wheel angle ``delta`` (positive = right), speed ``v`` and
wheelbase ``L``::

    dx/dt = v cos(heading)     dy/dt = v sin(heading)     d heading/dt = v tan(delta) / L

so at a constant ``delta`` the rear axle follows a circle of radius ``L / tan(delta)``, centred
on its right for ``delta > 0``. The steering-WHEEL angle (what steerlab labels, in degrees) is
``steering_ratio * delta``. Each step holds the commanded wheel angle and acceleration and
integrates ``substeps`` exact arcs; the applied wheel angle slews towards the command at most
``max_rate_deg_s`` (the actuator limit) and is clamped to +-``max_wheel_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class VehicleState:
    """Rear-axle position (m), heading (rad, clockwise from +x), speed (m/s), applied
    steering-wheel angle (deg, positive = right) and longitudinal acceleration (m/s^2)."""

    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = 0.0
    speed_mps: float = 0.0
    wheel_deg: float = 0.0
    accel_mps2: float = 0.0


@dataclass(frozen=True)
class BicycleModel:
    wheelbase_m: float = 2.7
    steering_ratio: float = 15.0
    max_wheel_deg: float = 540.0
    max_rate_deg_s: float = 400.0
    max_accel_mps2: float = 2.0
    max_decel_mps2: float = 6.0

    def wheel_to_road_rad(self, wheel_deg: float) -> float:
        return math.radians(wheel_deg / self.steering_ratio)

    def road_to_wheel_deg(self, delta_rad: float) -> float:
        return math.degrees(delta_rad) * self.steering_ratio

    def curvature_to_wheel_deg(self, kappa: float) -> float:
        """Steering-wheel angle (deg) that drives a path of curvature ``kappa`` (1/m, + = right)."""
        return self.road_to_wheel_deg(math.atan(self.wheelbase_m * kappa))

    def step(
        self,
        state: VehicleState,
        wheel_cmd_deg: float,
        accel_cmd_mps2: float,
        dt_s: float,
        substeps: int = 10,
    ) -> VehicleState:
        """State after ``dt_s`` seconds holding the commands."""
        h = dt_s / substeps
        max_dw = self.max_rate_deg_s * h
        cmd = min(max(wheel_cmd_deg, -self.max_wheel_deg), self.max_wheel_deg)
        acc = min(max(accel_cmd_mps2, -self.max_decel_mps2), self.max_accel_mps2)
        x, y, psi, v, w = state.x_m, state.y_m, state.heading_rad, state.speed_mps, state.wheel_deg
        L = self.wheelbase_m
        for _ in range(substeps):
            w += min(max(cmd - w, -max_dw), max_dw)
            v_new = max(v + acc * h, 0.0)
            dist = 0.5 * (v + v_new) * h
            v = v_new
            k = math.tan(math.radians(w / self.steering_ratio)) / L
            dpsi = k * dist
            if abs(dpsi) < 1e-9:
                x += dist * math.cos(psi + 0.5 * dpsi)
                y += dist * math.sin(psi + 0.5 * dpsi)
            else:
                r = 1.0 / k
                x += r * (math.sin(psi + dpsi) - math.sin(psi))
                y += r * (math.cos(psi) - math.cos(psi + dpsi))
            psi += dpsi
        return replace(
            state, x_m=x, y_m=y, heading_rad=psi, speed_mps=v, wheel_deg=w, accel_mps2=acc
        )
