"""DAgger's data collection: drive the current model (mixed with the expert) on fresh simulator
roads and record every visited frame with the expert's label for that state.

    net, contract = load_steering_checkpoint(ckpt)  # steerlab.runs.checkpoints
    stats = collect_drives(net, contract, DriveSpec(...), out_dir, iteration=1, beta=0.5)

**The driving policy** (Ross, Gordon and Bagnell 2011, "A Reduction of Imitation Learning and
Structured Prediction to No-Regret Online Learning"): pi_i = beta_i pi* + (1 - beta_i)
pi_hat_i. Each frame, with probability ``beta`` the car gets the expert's steering, otherwise the
model's; the model sees (and its LSTM state steps through) every frame either way. The
intervention rule of the closed loop stays active (``InterventionRule``): a car that leaves
the planned path is put back and driven by the expert for ``takeover_s``, so a drive goes on.

**The record**: every frame the car visited, labelled with ``steering_deg`` = the noise-free
expert's command for that state (following the planned path,
``SimWorld.expert_steering``), written in the folder format as sequences of
``<out_dir>/d<road>_<scenario>_p<piece>/``. A drive is cut into pieces at each intervention
(the car jumps back onto the path there, so no clip spans the jump); pieces shorter than
``min_frames`` are left out. Extra columns: ``policy_deg`` (the model's command),
``applied_steering_deg`` (what the car got), ``expert_applied`` (1 where the mixture or a
takeover gave the car the expert's command), and the state as in generated data.

The roads are drawn from ``dagger_seed(seed, iteration, scenario, road)``: never a training,
validation, test or closed-loop evaluation road.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from steerlab.data.frame_contract import FrameContract
from steerlab.data.readers.folder import write_sequence
from steerlab.evaluation.closed_loop import (
    InterventionRule,
    ModelPolicy,
    drive_episode,
    summarise,
)
from steerlab.evaluation.driving import drive_contract
from steerlab.sim.config import SimConfig
from steerlab.sim.world import END_MARGIN_M, START_S_M, SimWorld

#: Entropy tag of DAgger's roads (apart from the data set's and the closed loop's seeds).
_DAGGER_TAG = 4099


def dagger_seed(master_seed: int, iteration: int, scenario: str, road: int) -> int:
    """Seed of DAgger road ``road`` of ``scenario`` in iteration ``iteration``."""
    tag = sum(ord(c) * 31**i for i, c in enumerate(scenario)) % (2**31)
    ss = np.random.SeedSequence([int(master_seed), _DAGGER_TAG, int(iteration), tag, int(road)])
    return int(ss.generate_state(1, dtype=np.uint64)[0])


def beta_at(iteration: int, decay: float) -> float:
    """The expert's share of the driving in iteration ``iteration`` (>= 1): ``decay ** i``, the
    geometric schedule of Ross et al. (iteration 0 is the expert's own data, beta = 1)."""
    return float(decay) ** int(iteration)


@dataclass(frozen=True)
class DriveSpec:
    """Where and how far DAgger drives in one iteration."""

    sim: SimConfig  # the training data's simulator config (its scenario is replaced)
    scenarios: tuple[str, ...]
    roads: int  # per scenario
    distance_m: float
    rule: InterventionRule
    seed: int = 0
    min_frames: int = 16  # shorter pieces are dropped (a training clip's length)


class MixturePolicy:
    """``beta`` pi* + (1 - beta) pi_hat, drawn per frame (see the module docstring)."""

    needs_images = True

    def __init__(self, model: ModelPolicy, beta: float, rng: np.random.Generator):
        self.model, self.beta, self.rng = model, float(beta), rng
        self.name = "dagger"
        self.model_deg = math.nan
        self.expert_chosen = False

    def reset(self, world: SimWorld) -> None:
        self.model.reset(world)

    def act(self, world: SimWorld, image: np.ndarray | None) -> float:
        self.model_deg = float(self.model.act(world, image))
        self.expert_chosen = bool(self.rng.random() < self.beta)
        return world.expert_steering() if self.expert_chosen else self.model_deg


class _Recorder:
    """Collects one drive's frames and columns (``drive_episode``'s ``on_frame``)."""

    def __init__(self, policy: MixturePolicy):
        self.policy = policy
        self.images: list[np.ndarray] = []
        self.cols: dict[str, list] = {}

    def __call__(self, i: int, image: np.ndarray | None, info: dict) -> None:
        st = info["state"]
        expert_applied = (not info["in_control"]) or self.policy.expert_chosen
        row = {
            "timestamp_s": st.time_s,
            "steering_deg": info["expert_deg"],
            "speed_mps": st.speed_mps,
            "policy_deg": self.policy.model_deg,
            "applied_steering_deg": info["expert_deg"] if expert_applied else info["command_deg"],
            "expert_applied": int(expert_applied),
            **st.columns(),
        }
        self.images.append(image)
        for k, v in row.items():
            self.cols.setdefault(k, []).append(v if isinstance(v, int) else float(v))


def _pieces(n: int, cuts: list[int], min_frames: int) -> list[tuple[int, int]]:
    """``[a, b)`` frame ranges of a drive of ``n`` frames cut before each frame in ``cuts``,
    at least ``min_frames`` long."""
    edges = [0, *sorted(c for c in set(cuts) if 0 < c < n), n]
    return [(a, b) for a, b in zip(edges, edges[1:], strict=False) if b - a >= min_frames]


def collect_drives(
    net,
    contract: FrameContract,
    spec: DriveSpec,
    out_dir: Path,
    iteration: int,
    beta: float,
    device: str = "cpu",
) -> dict:
    """Drive ``spec.roads`` fresh roads of each scenario with the beta-mixture of the expert and
    ``net`` (its frame ``contract``, for ``spec.sim``'s camera: ``drive_contract``); write the
    visited frames with expert labels into ``out_dir`` (folder format); return ``{"frames",
    "sequences", "drives", "beta", "mixture": summarise(...)}``: the recorded frames and how
    the mixture drove (its interventions and autonomy)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = ModelPolicy(net, drive_contract(contract, spec.sim), name="model", device=device)
    frames = sequences = 0
    results = []
    for sc in spec.scenarios:
        config = SimConfig.from_dict({**spec.sim.to_dict(), "scenario": sc, "workers": 1})
        for road in range(spec.roads):
            seed = dagger_seed(spec.seed, iteration, sc, road)
            policy = MixturePolicy(model, beta, np.random.default_rng(seed))
            length = spec.distance_m
            world = SimWorld(
                config,
                seed,
                road_length_m=_road_length(length),
                lateral_offset_m=0.0,
                heading_error_deg=0.0,
            )
            rec = _Recorder(policy)
            res = drive_episode(world, policy, length, spec.rule, on_frame=rec)
            results.append(res)
            cuts = [frame for frame, _ in res.events]
            for p, (a, b) in enumerate(_pieces(len(rec.images), cuts, spec.min_frames)):
                write_sequence(
                    out_dir / f"d{road:03d}_{sc}_p{p:02d}",
                    rec.images[a:b],
                    {k: v[a:b] for k, v in rec.cols.items()},
                    world.rig.intrinsics,
                    jpeg_quality=config.jpeg_quality,
                    calibration_extra={
                        "mount": world.rig.mount_dict(),  # camera=canonical warps with it
                        "sim": {
                            "sequence_seed": int(seed),
                            "scenario": sc,
                            "dagger_iteration": int(iteration),
                            "beta": float(beta),
                        },
                    },
                )
                frames += b - a
                sequences += 1
    return {
        "frames": frames,
        "sequences": sequences,
        "drives": len(results),
        "beta": float(beta),
        "mixture": summarise(results),
    }


def _road_length(distance_m: float) -> float:
    """As ``closed_loop.drive_world``: the start, the distance, the view margin at the end."""
    return START_S_M + distance_m + END_MARGIN_M + 100.0
