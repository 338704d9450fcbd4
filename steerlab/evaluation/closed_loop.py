"""Closed-loop driving: a policy steers the simulator's car, a virtual driver intervenes.

Plain Python (``steerlab.evaluation.driving`` drives a model and the baselines over scenarios
with it; ``steerlab.drive`` is the command)::

    policy = ModelPolicy.from_checkpoint("outputs/runs/.../checkpoints/best.ckpt")
    world = drive_world(SimConfig(scenario="obstacles"), seed=drive_seed(0, "obstacles", 0),
                        distance_m=1000)
    result = drive_episode(world, policy, distance_m=1000)
    summarise([result])    # {"km": ..., "interventions": ..., "autonomy": ..., ...}

**The loop** (10 Hz, the simulator's frame rate): render the camera frame, give it to the
policy (a model gets it cropped and resized as in training and steps its LSTM with the state
carried from the previous frame), hold the returned steering-wheel angle for one frame.

**Interventions** (PilotNet's simulated evaluation): when the car is more than
``InterventionRule.max_path_error_m`` from the expert's planned path (the lane centre, or
the path around an obstacle) or its footprint overlaps an obstacle, a virtual driver puts the
car back on the planned path at the same place, heading along the road, and drives it with
the expert for ``takeover_s`` seconds; then control returns. The policy keeps seeing the
frames meanwhile (its LSTM state stays current), but its output is not applied.

**Metrics** (``EpisodeResult.metrics``, ``summarise``): ``km`` driven, ``interventions``
(lane departures + collisions), ``interventions_per_km``, ``autonomy`` = 1 - interventions x
6 s / elapsed time (PilotNet's formula, floored at 0), ``mean_abs_lateral_m`` /
``max_abs_lateral_m`` (distance from the planned path, over the frames the policy steered),
``collisions``, ``whiteness_deg_s``: the RMS rate of change of the policy's steering
command (deg/s), a smoothness measure (lower is smoother), and ``on_policy_acc_5deg``: the
share of the frames the policy steered on which its command was within 5 degrees (strictly, as
acc@5) of the expert's command for the same state, and the same share per |expert command|
bucket, ``on_policy_acc_5deg_y0-5``, ``_y5-20``, ``_y20-inf`` (degrees; NaN where a bucket has
no frame): the bends are the last. The test split's acc@5 scores a model on the states the
expert drove into; this scores it on the states it drove into itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from steerlab.data.canonical import Mount
from steerlab.data.frame_contract import FrameContract
from steerlab.errors import ConfigError
from steerlab.inference.streaming import StreamingStep
from steerlab.metrics.steering import DEFAULT_BUCKETS_DEG, bucket_name
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import load_steering_checkpoint
from steerlab.sim.config import SimConfig
from steerlab.sim.world import END_MARGIN_M, START_S_M, SimWorld

#: the tolerance of ``on_policy_acc_5deg`` (degrees; the paper's acc@5)
ON_POLICY_TOLERANCE_DEG = 5.0
#: the |expert command| buckets of the on-policy accuracy (degrees, [lo, hi)): those of the
#: test split's ``acc@5_y0-5`` ... (``metrics.steering.DEFAULT_BUCKETS_DEG``)
ON_POLICY_BUCKETS_DEG = DEFAULT_BUCKETS_DEG
#: ``on_policy_acc_5deg_y0-5``, ``..._y5-20``, ``..._y20-inf``
ON_POLICY_BUCKET_KEYS = tuple(
    f"on_policy_acc_5deg_{bucket_name(lo, hi)}" for lo, hi in ON_POLICY_BUCKETS_DEG
)
#: Seconds of manual driving PilotNet's autonomy formula charges per intervention.
PENALTY_S = 6.0
#: Entropy tag of driving seeds (kept apart from the data set's train/val/test seeds).
_DRIVE_TAG = 7919
METRIC_KEYS = (
    "km",
    "interventions",
    "interventions_per_km",
    "autonomy",
    "mean_abs_lateral_m",
    "max_abs_lateral_m",
    "collisions",
    "lane_departures",
    "whiteness_deg_s",
    "on_policy_acc_5deg",
    *ON_POLICY_BUCKET_KEYS,
    "elapsed_s",
)


@dataclass(frozen=True)
class InterventionRule:
    """When the virtual driver takes over, and for how long (metres, seconds)."""

    max_path_error_m: float = 1.0
    takeover_s: float = 3.0

    def __post_init__(self) -> None:
        if not self.max_path_error_m > 0:
            raise ConfigError(
                f"closed_loop.max_path_error_m={self.max_path_error_m} must be > 0 (metres)"
            )
        if not self.takeover_s >= 0:
            raise ConfigError(f"closed_loop.takeover_s={self.takeover_s} must be >= 0 (seconds)")


class Policy(Protocol):
    """Something that steers: ``reset`` at the start of an episode, ``act`` once per frame."""

    name: str
    needs_images: bool

    def reset(self, world: SimWorld) -> None: ...

    def act(self, world: SimWorld, image: np.ndarray | None) -> float: ...


class ExpertPolicy:
    """The simulator's noise-free expert (it follows the planned path:
    ``steerlab.sim.expert.path_following_wheel_deg``)."""

    name = "expert"
    needs_images = False

    def reset(self, world: SimWorld) -> None:
        pass

    def act(self, world: SimWorld, image: np.ndarray | None) -> float:
        return world.expert_steering()


class ZeroPolicy:
    """Always steers straight ahead (0 degrees): the closed-loop counterpart of the all-zeros
    baseline."""

    name = "zero"
    needs_images = False

    def reset(self, world: SimWorld) -> None:
        pass

    def act(self, world: SimWorld, image: np.ndarray | None) -> float:
        return 0.0


def drive_seed(master_seed: int, scenario: str, episode: int) -> int:
    """Seed of driving episode ``episode`` of ``scenario``: never a train/val/test sequence's."""
    tag = sum(ord(c) * 31**i for i, c in enumerate(scenario)) % (2**31)
    ss = np.random.SeedSequence([int(master_seed), _DRIVE_TAG, tag, int(episode)])
    return int(ss.generate_state(1, dtype=np.uint64)[0])


def drive_world(config: SimConfig, seed: int, distance_m: float, test_rig: bool = True) -> SimWorld:
    """A world whose road is long enough to drive ``distance_m`` from the start.

    ``test_rig``: use the config's held-out camera when it has one (driving is a test)."""
    length = START_S_M + distance_m + END_MARGIN_M + 100.0
    return SimWorld(
        config,
        seed,
        road_length_m=length,
        test_rig=test_rig,
        lateral_offset_m=0.0,
        heading_error_deg=0.0,
    )


@dataclass
class EpisodeResult:
    """Per-frame record of one drive (arrays of equal length) and its interventions."""

    policy: str
    scenario: str
    seed: int
    dt_s: float
    time_s: np.ndarray
    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    path_error_m: np.ndarray
    command_deg: np.ndarray  # what the policy asked for
    expert_deg: np.ndarray  # what the expert would have steered
    applied_deg: np.ndarray  # what the car got (the expert's during a takeover)
    in_control: np.ndarray  # bool: the policy steered this frame
    events: list[tuple[int, str]] = field(default_factory=list)  # (frame, lane|collision)

    @property
    def interventions(self) -> int:
        return len(self.events)

    def metrics(self) -> dict[str, float]:
        return summarise([self])


def drive_episode(
    world: SimWorld,
    policy: Policy,
    distance_m: float,
    rule: InterventionRule | None = None,
    on_frame: Callable[[int, np.ndarray | None, dict], None] | None = None,
    max_frames: int | None = None,
) -> EpisodeResult:
    """Let ``policy`` drive ``world`` (already reset) for ``distance_m`` along the road.

    ``on_frame(i, image, info)`` is called for every frame (the video writer); ``image`` is
    None when nothing needs images. ``max_frames`` caps the episode (a car that stops).
    """
    rule = rule or InterventionRule()
    policy.reset(world)
    dt = world.config.dt_s
    s_start = world.state.s_m
    goal = s_start + distance_m
    cap = max_frames or int(math.ceil(distance_m / 1.0 / dt))  # 1 m/s would be very slow
    takeover_frames = int(round(rule.takeover_s / dt))
    takeover_left = 0
    rec: dict[str, list] = {k: [] for k in ("t", "s", "x", "y", "err", "cmd", "exp", "app", "ctl")}
    events: list[tuple[int, str]] = []
    want_images = policy.needs_images or on_frame is not None
    i = 0
    while world.state.s_m < goal and not world.done and i < cap:
        st = world.state
        image = world.observe() if want_images else None
        command = float(policy.act(world, image if policy.needs_images else None))
        expert = world.expert_steering()
        in_control = takeover_left == 0
        applied = command if in_control else expert
        rec["t"].append(st.time_s)
        rec["s"].append(st.s_m)
        rec["x"].append(st.x_m)
        rec["y"].append(st.y_m)
        rec["err"].append(st.path_error_m)
        rec["cmd"].append(command)
        rec["exp"].append(expert)
        rec["app"].append(applied)
        rec["ctl"].append(in_control)
        if on_frame is not None:
            on_frame(
                i,
                image,
                {
                    "state": st,
                    "command_deg": command,
                    "expert_deg": expert,
                    "in_control": in_control,
                    "events": events,
                },
            )
        nxt = world.step(applied)
        if takeover_left > 0:
            takeover_left -= 1
        elif nxt.collision or abs(nxt.path_error_m) > rule.max_path_error_m:
            events.append((i + 1, "collision" if nxt.collision else "lane"))
            world.place_on_path(nxt.s_m + (6.0 if nxt.collision else 0.0))
            takeover_left = takeover_frames
        i += 1
    arr = {k: np.asarray(v) for k, v in rec.items()}
    return EpisodeResult(
        policy=policy.name,
        scenario=world.scenario.name,
        seed=world.seed,
        dt_s=dt,
        time_s=arr["t"].astype(float),
        s_m=arr["s"].astype(float),
        x_m=arr["x"].astype(float),
        y_m=arr["y"].astype(float),
        path_error_m=arr["err"].astype(float),
        command_deg=arr["cmd"].astype(float),
        expert_deg=arr["exp"].astype(float),
        applied_deg=arr["app"].astype(float),
        in_control=arr["ctl"].astype(bool),
        events=events,
    )


def rates_of_sums(interventions, elapsed_s, km) -> tuple[np.ndarray, np.ndarray]:
    """``interventions_per_km`` and ``autonomy`` from summed interventions, seconds and km (a
    ratio of sums; numbers or arrays of the same shape): ``interventions / km`` and PilotNet's
    ``max(0, 1 - interventions x 6 s / elapsed)``; nan where ``km`` or ``elapsed_s`` is 0.
    ``summarise`` and the bootstrap over roads (``drive_intervals``) both use it."""
    n, t, d = (np.asarray(v, dtype=float) for v in (interventions, elapsed_s, km))
    with np.errstate(divide="ignore", invalid="ignore"):
        per_km = np.where(d > 0, n / np.where(d > 0, d, 1.0), np.nan)
        autonomy = np.where(
            t > 0, np.maximum(0.0, 1.0 - n * PENALTY_S / np.where(t > 0, t, 1.0)), np.nan
        )
    return per_km, autonomy


def summarise(results: list[EpisodeResult]) -> dict[str, float]:
    """The metrics of the module docstring over several episodes (sums and frame-weighted
    means)."""
    if not results:
        raise ValueError("no episodes to summarise")
    km = sum(float(r.s_m[-1] - r.s_m[0]) if r.s_m.size else 0.0 for r in results) / 1000.0
    elapsed = sum(r.time_s.size * r.dt_s for r in results)
    n_int = sum(r.interventions for r in results)
    collisions = sum(sum(1 for _, k in r.events if k == "collision") for r in results)
    errors = np.concatenate([np.abs(r.path_error_m[r.in_control]) for r in results])
    # steering rate between consecutive frames that the policy both steered
    rates = np.concatenate(
        [(np.diff(r.command_deg) / r.dt_s)[r.in_control[1:] & r.in_control[:-1]] for r in results]
    )
    gaps = np.concatenate([np.abs(r.command_deg - r.expert_deg)[r.in_control] for r in results])
    asked = np.concatenate([np.abs(r.expert_deg)[r.in_control] for r in results])
    per_km, autonomy = rates_of_sums(n_int, elapsed, km)
    return {
        "km": km,
        "interventions": float(n_int),
        "interventions_per_km": float(per_km),
        "autonomy": float(autonomy),
        "mean_abs_lateral_m": float(errors.mean()) if errors.size else float("nan"),
        "max_abs_lateral_m": float(errors.max()) if errors.size else float("nan"),
        "collisions": float(collisions),
        "lane_departures": float(n_int - collisions),
        "whiteness_deg_s": float(np.sqrt(np.mean(rates**2))) if rates.size else float("nan"),
        "on_policy_acc_5deg": _share_within(gaps),
        **{
            key: _share_within(gaps[(asked >= lo) & (asked < hi)])
            for key, (lo, hi) in zip(ON_POLICY_BUCKET_KEYS, ON_POLICY_BUCKETS_DEG, strict=True)
        },
        "elapsed_s": float(elapsed),
    }


def _share_within(gaps: np.ndarray) -> float:
    """The share of ``gaps`` below the on-policy tolerance; NaN for none (an empty bucket is
    never 0 % or 100 %)."""
    return float(np.mean(gaps < ON_POLICY_TOLERANCE_DEG)) if gaps.size else float("nan")


# ---------------------------------------------------------------------------- model policy
class ModelPolicy:
    """A trained ``SteeringNet`` driving through the streaming step
    (``steerlab.inference.streaming.StreamingStep``: the frame cropped and resized as in
    training, the camera's orientation maps, the LSTM state carried).

    ``contract``: the ``FrameContract`` for the simulator's camera (``evaluation.driving
    .drive_contract``: the checkpoint's, or its crop for the driving config's image size).
    ``jpeg_quality``: the frames go through a JPEG round trip as the simulator's training frames
    did (0 = none; default 95). ``context``: None (default) = the
    streaming step, the LSTM state carried from frame to frame for the whole drive; N = each
    frame predicted by running the LSTM from a zero state over the last N frames' features
    (what evaluation does with ``data.eval_context``; each frame is still encoded once).
    ``stream`` is the step (``stream.network_input``, ``stream.maps``).
    """

    needs_images = True

    def __init__(
        self,
        net: SteeringNet,
        contract: FrameContract,
        name: str = "model",
        device: str = "cpu",
        context: int | None = None,
        jpeg_quality: int = 95,
    ):
        self.contract = contract
        self.stream = StreamingStep(net, contract, device, jpeg_quality=jpeg_quality)
        self.net = self.stream.net
        self.device = device
        self.name = name
        self.context = context
        self._feats: list = []

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", **kwargs) -> ModelPolicy:
        net, contract = load_steering_checkpoint(path, device=device)
        return cls(net, contract, device=device, **kwargs)

    def reset(self, world: SimWorld) -> None:
        rig = world.rig  # the simulator's cameras are pitched, never yawed or rolled
        self.stream.set_camera(rig.intrinsics, mount=Mount(pitch_deg=rig.pitch_deg))
        self.stream.reset()
        self._feats = []

    def act(self, world: SimWorld, image: np.ndarray | None) -> float:
        if image is None:
            raise ValueError("ModelPolicy needs the camera image")
        speed = float(world.state.speed_mps) if self.net.speed_input else None
        if not self.context:
            return self.stream(image, speed)
        with torch.inference_mode():
            frame = self.stream.network_input(image)
            feats = self.net.encode(frame, self.stream.maps)
            if speed is not None:
                feats = self.net.with_speed(feats, torch.tensor([speed]))
            self._feats.append(feats)
            del self._feats[: -int(self.context)]
            window = torch.cat(self._feats, dim=0).unsqueeze(0)
            return float(self.net.temporal(window)[0][0, -1])
