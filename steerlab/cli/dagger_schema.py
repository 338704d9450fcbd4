"""The typed schema of ``conf/dagger.yaml``: the training config (``train_schema``) plus the
``dagger:`` node and ``output``. The ranges are ``steerlab.imitation.loop.DaggerOptions``'s,
checked before anything is driven, trained or logged."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from steerlab.cli.train_schema import TrainConfig
from steerlab.sim.scenario import SCENARIOS


@dataclass
class Dagger:
    iterations: int
    beta_decay: float
    init: Literal["scratch", "finetune"]
    scenarios: list[Literal[tuple(SCENARIOS)]]
    roads: int
    distance_m: float
    seed: int
    min_frames: int
    epochs: int | None
    start: str | None


@dataclass
class DaggerConfig(TrainConfig):
    output: Literal["text", "json"]
    dagger: Dagger
