"""``DaggerOptions``: the ``dagger:`` config node, declared once. Its defaults are the command's
(``conf/dagger.yaml`` holds the same values, and a test holds the two equal) and its annotations
are the node's schema: ``steerlab.cli`` checks a composed config against them before anything
runs, and an instance built in a notebook checks itself the same way."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from steerlab.schema.annotations import Check, Range
from steerlab.schema.validation import check_options
from steerlab.sim.scenario import SCENARIOS

#: how each iteration after the first starts: a fresh network, or the previous one's weights
INITS = ("scratch", "finetune")
Scenario = Literal[tuple(SCENARIOS)]


@dataclass(frozen=True)
class DaggerOptions:
    """The ``dagger:`` options (module docstring of ``steerlab.dagger``)."""

    #: DAgger iterations after iteration 0 (expert data only)
    iterations: Annotated[int, Range(ge=0, le=20)] = 3
    #: the expert's share of the driving in iteration i: beta_decay ** i
    beta_decay: Annotated[float, Range(ge=0, le=1)] = 0.5
    init: Literal[INITS] = "finetune"
    #: where the model is driven to collect data (``steerlab.sim.scenario``)
    scenarios: Annotated[
        tuple[Scenario, ...], Check(bool, "a non-empty list of: " + ", ".join(SCENARIOS))
    ] = ("rural", "highway", "urban", "obstacles")
    #: fresh roads per scenario and iteration
    roads: Annotated[int, Range(ge=1)] = 4
    #: metres driven per road
    distance_m: Annotated[float, Range(gt=0)] = 500.0
    #: DAgger's roads derive from this (never a training or evaluation road)
    seed: Annotated[int, Range(ge=0)] = 0
    #: pieces of a drive between interventions shorter than this are dropped (frames)
    min_frames: Annotated[int, Range(ge=1)] = 16
    #: training epochs of iterations >= 1 (None: trainer.max_epochs)
    epochs: Annotated[int, Range(ge=1)] | None = 1
    #: a finished, driven training run folder to take as iteration 0
    start: str | None = None

    def __post_init__(self) -> None:
        check_options(self, "dagger")
        object.__setattr__(self, "scenarios", tuple(self.scenarios))
