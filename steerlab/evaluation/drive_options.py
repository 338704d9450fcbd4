"""``ClosedLoopOptions``: the ``closed_loop`` config node, declared once. Its defaults are the
commands' (``conf/closed_loop/default.yaml`` holds the same values but for the baselines'
cache folder, which it places under ``paths.cache_dir``; a test holds the two equal) and its
annotations are the node's schema: ``steerlab.cli`` checks a composed config against them
before anything runs (its values are read when the drive starts, after training), and an
instance built in a notebook checks itself the same way."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

from steerlab.errors import check_choice
from steerlab.evaluation.closed_loop import InterventionRule
from steerlab.schema.annotations import (
    AtLeastOne,
    Check,
    Count,
    FilePath,
    NonNegative,
    Positive,
)
from steerlab.schema.validation import check_options
from steerlab.sim.config import SimConfig
from steerlab.sim.scenario import SCENARIOS, WORLDS

Scenario = Literal[tuple(SCENARIOS)]


@dataclass(frozen=True)
class ClosedLoopOptions:
    """Driving after training (``steerlab.train`` with ``enabled``) or of a checkpoint
    (``steerlab.drive``), ``run_closed_loop``'s options."""

    #: steerlab.train: drive the best checkpoint after testing it
    enabled: bool = False
    scenarios: Annotated[
        tuple[Scenario, ...], Check(bool, "a non-empty list of: " + ", ".join(SCENARIOS))
    ] = WORLDS
    #: roads per scenario, each its own held-out road (never a training sequence)
    episodes: AtLeastOne = 2
    #: metres driven per episode
    distance_m: Positive = 500.0
    #: the driving seeds derive from this
    seed: Count = 0
    #: an intervention when the car is farther than this from the planned path (m)
    max_path_error_m: Positive = 1.0
    #: seconds the virtual driver steers after an intervention
    takeover_s: NonNegative = 3.0
    #: reset the LSTM state every N frames; None: carry it (streaming)
    context: AtLeastOne | None = None
    #: drive the expert and zero steering on the same roads too
    baselines: bool = True
    #: the baselines' drives, kept per road set (None: drive them every time)
    baseline_cache: FilePath | None = None
    #: the scenario whose first episode is written as MP4 (None: no video)
    video: Scenario | None = "obstacles"
    #: frames of the video at most (10 Hz)
    video_max_frames: Count = 600
    #: torch device of the model (cuda for a GPU)
    device: str = "cpu"
    #: processes driving the roads (each a copy of the model on one thread; the report is the
    #: same for any number)
    workers: AtLeastOne = 1
    #: overrides of the simulator config driven in (some of ``SimConfig``'s fields, each
    #: checked as its type); by default the config the model was trained on
    sim: SimConfig = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_options(self, "closed_loop")
        object.__setattr__(self, "scenarios", tuple(self.scenarios))
        object.__setattr__(self, "sim", dict(self.sim or {}))

    @classmethod
    def from_node(cls, node: dict[str, Any]) -> ClosedLoopOptions:
        """The options of a ``closed_loop`` node as plain Python (keys it lacks: defaults)."""
        return cls(**node)

    @property
    def rule(self) -> InterventionRule:
        return InterventionRule(float(self.max_path_error_m), float(self.takeover_s))

    def check_video_driven(self) -> None:
        """``ConfigError`` unless ``video`` is None or one of ``scenarios``."""
        if self.video is not None:
            check_choice("closed_loop.video", self.video, self.scenarios)
