"""Viewpoint augmentation (PilotNet): frames of a driven sequence seen from shifted, yawed poses.

Behaviour cloning only sees the states the expert visits; PilotNet's remedy for the covariate
shift is to render extra frames from camera poses moved off the driven trajectory and to label
each with the command that brings the car back. Here, with the driven pose ``(x_i, y_i, th_i)``
of frame ``i`` (rear axle, heading clockwise from +x in the world frame of
``steerlab.sim.road``) and a shift ``d_i`` (m) and yaw ``psi_i`` (deg), **both + = right**:

    pose'_i  = (x_i - d_i sin th_i,  y_i + d_i cos th_i,  th_i + radians(psi_i))
    label'_i = label_i + ( expert(pose'_i) - expert(pose_i) )

``label_i = rate_limit(expert(pose_i) + noise_i)`` is the frame's label
(``steerlab.sim.expert``), so ``label'_i`` is the expert's command from the shifted pose with the
same driver noise and rate-limit term (the rate limit is not applied again). ``expert``
is ``SimWorld.expert_steering_at``: the driven expert's command (following the planned path
from ``s``, the pose's own road projection), at the frame's speed; ``expert_deg`` of the copy
is ``expert(pose'_i)``. A car shifted
to the left (``d < 0``) is labelled further to the right than the driven frame; a car yawed to
the right (``psi > 0``) gets a correction to the left. Zero shift and yaw give the label exactly.

Each copy ``k`` (1, 2, ...) of a sequence draws its shift and yaw at the sequence's start and
at its end from ``SeedSequence([sequence_seed, VIEWPOINT_SEED_TAG, k])`` (independent of
everything else the sequence draws): magnitudes uniform in the configured ranges, signs
independent and equally likely; frame ``i`` of ``n`` interpolates them with the cosine weight
``w_i = (1 - cos(pi i / (n - 1))) / 2``.

    shifts, yaws = draw_viewpoint(seed, 1, len(poses), (0.2, 1.0), (0.0, 5.0))
    cols_1, poses_1 = viewpoint_frames(world, cols, poses, shifts, yaws)
"""

from __future__ import annotations

import math

import numpy as np

from steerlab.sim.render.renderer import Pose
from steerlab.sim.world import STATE_COLUMNS, SimWorld

#: Mixed into each copy's seed so that its draws are independent of the sequence's own.
VIEWPOINT_SEED_TAG = 0x76696577  # "view"

#: frames.csv columns a copy takes from its shifted pose (the others are the driven frame's).
POSE_COLUMNS = ("steering_deg", "expert_deg", *STATE_COLUMNS)
#: Columns only copies have.
VIEWPOINT_COLUMNS = ("viewpoint_shift_m", "viewpoint_yaw_deg")


def shifted_pose(pose: Pose, shift_m: float, yaw_deg: float) -> Pose:
    """``pose`` moved ``shift_m`` sideways (+ = right of its heading) and turned by ``yaw_deg``
    (+ = right, clockwise)."""
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    return Pose(
        pose.x_m - shift_m * s, pose.y_m + shift_m * c, pose.heading_rad + math.radians(yaw_deg)
    )


def draw_viewpoint(
    sequence_seed: int,
    copy: int,
    n_frames: int,
    shift_m_range: tuple[float, float],
    yaw_deg_range: tuple[float, float],
) -> tuple[list[float], list[float]]:
    """Per-frame shift (m) and yaw (deg) of copy ``copy`` of a sequence (module docstring)."""
    rng = np.random.default_rng(
        np.random.SeedSequence([int(sequence_seed), VIEWPOINT_SEED_TAG, int(copy)])
    )

    def signed(lo: float, hi: float) -> float:
        magnitude = float(rng.uniform(lo, hi))
        return (magnitude if rng.random() < 0.5 else -magnitude) + 0.0  # never -0.0

    (shift0, yaw0), (shift1, yaw1) = (
        (signed(*shift_m_range), signed(*yaw_deg_range)) for _ in range(2)
    )
    shifts, yaws = [], []
    for i in range(n_frames):
        w = (1.0 - math.cos(math.pi * i / (n_frames - 1))) / 2.0 if n_frames > 1 else 0.0
        shifts.append(shift0 + (shift1 - shift0) * w)
        yaws.append(yaw0 + (yaw1 - yaw0) * w)
    return shifts, yaws


def viewpoint_frames(
    world: SimWorld,
    cols: dict[str, list],
    poses: list[Pose],
    shifts_m: list[float],
    yaws_deg: list[float],
) -> tuple[dict[str, list], list[Pose]]:
    """The frames.csv columns and poses of one copy of a driven sequence.

    ``world``, ``cols`` and ``poses``: what ``steerlab.sim.simulate_sequence`` returned.
    ``POSE_COLUMNS`` come from each shifted pose (``steering_deg`` is ``label'``, see the
    module docstring); the others are the driven frame's: ``speed_mps``, ``throttle``,
    ``brake``, ``perturbation_deg``, ``recovery`` and ``applied_steering_deg``, which is what
    the car got on the driven trajectory (a copy was never driven, so it is no command for the
    copy's pose). ``VIEWPOINT_COLUMNS`` are added.
    """
    out = {k: list(v) for k, v in cols.items()}
    new_poses = []
    for i, (pose, shift, yaw) in enumerate(zip(poses, shifts_m, yaws_deg, strict=True)):
        s_i, speed = cols["s_m"][i], cols["speed_mps"][i]
        q = shifted_pose(pose, shift, yaw)
        driven = world.expert_steering_at(*pose, speed, s_hint=s_i)
        shifted = world.expert_steering_at(*q, speed, s_hint=s_i)
        st = world.pose_state(q, s_hint=s_i)
        row = {
            "steering_deg": cols["steering_deg"][i] + (shifted - driven),
            "expert_deg": shifted,
            **st.columns(),
        }
        for k in POSE_COLUMNS:
            out[k][i] = row[k] if isinstance(row[k], int) else float(row[k])
        new_poses.append(q)
    out["viewpoint_shift_m"] = [float(v) for v in shifts_m]
    out["viewpoint_yaw_deg"] = [float(v) for v in yaws_deg]
    return out, new_poses
