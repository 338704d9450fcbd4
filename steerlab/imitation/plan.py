"""A DAgger run as values (``DaggerPlan``), made from the command's composed config by
``steerlab.dagger.plan_dagger`` and taken by ``imitation.loop.run_dagger``: the resolved
config, the ``dagger:`` options, the fingerprint a resumed run must share, and how the
training run of an iteration is planned (``IterationSpec`` in, a ``TrainingPlan`` out)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from steerlab.imitation.options import DaggerOptions
from steerlab.runs.contract import logged_params
from steerlab.runs.sweeps import HydraJob
from steerlab.training.plan import TrainingPlan


@dataclass(frozen=True)
class IterationSpec:
    """What the training run of iteration ``iteration`` differs in from the DAgger config:
    its run folder, the aggregated drives it adds to the training data
    (``dataset.extra_train``), its run name and tags, and its epochs (None: the config's)."""

    iteration: int
    run_dir: Path
    extra_train: tuple[str, ...]
    run_name: str
    tags: Mapping[str, str]
    max_epochs: int | None = None


@dataclass(frozen=True)
class DaggerPlan:
    """A DAgger run, decided: ``config`` resolved (``task_name`` the MLflow experiment),
    ``options`` its ``dagger:`` node, ``fingerprint`` what a resumed run must share with the run
    it continues, ``plan_iteration`` the training plan of an iteration, ``job`` its place in
    Hydra."""

    config: Mapping[str, Any]
    options: DaggerOptions
    fingerprint: dict
    plan_iteration: Callable[[IterationSpec], TrainingPlan]
    job: HydraJob = field(default_factory=HydraJob)

    @property
    def params(self) -> dict[str, Any]:
        """The parent run's MLflow params: ``config`` less ``NOT_LOGGED``."""
        return logged_params(self.config)

    def node(self, key: str) -> Mapping[str, Any]:
        """The config node ``key``; empty when absent."""
        return self.config.get(key) or {}
