"""One training run as values (``TrainingPlan``), made from its composed config before anything
runs (``cli.training_plan.plan_training``) and taken by ``training.run.train``: the config
resolved, as ``config.yaml`` holds it, the fingerprints that identify it, the run it resumes,
the job it runs as in Hydra, and the Lightning trainer, loggers and callbacks its ``_target_``
nodes name, as factories (``LightningParts``). Nothing below reads the composed config or
changes it."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from steerlab.runs.contract import logged_params
from steerlab.runs.resume import ResumePoint
from steerlab.runs.sweeps import HydraJob

#: a callable that builds one Lightning object when the run starts (``functools.partial`` of a
#: class and the options of its config node)
Factory = Callable[..., Any]


@dataclass(frozen=True)
class LightningParts:
    """What the ``trainer``, ``logger`` and ``callbacks`` nodes name, each made by calling its
    factory when the run starts. ``trainer`` takes ``logger``, ``callbacks`` and ``plugins``;
    ``loggers``: node key (``mlflow``, ``csv``) -> factory, an MLflow one taking ``run_name`` and
    ``run_id``; ``callbacks``: in the node's order (one may build None: that callback is off)."""

    trainer: Factory
    loggers: dict[str, Factory] = field(default_factory=dict)
    callbacks: list[Factory] = field(default_factory=list)


@dataclass(frozen=True)
class TrainingPlan:
    """A training run, decided.

    ``config``: the resolved config without Hydra's node, ``trainer.precision: auto``
    resolved (what the run logs it used) and ``paths.output_dir`` the run's folder (the
    resumed run's, on resume). ``config_yaml``: its text, as ``config.yaml`` holds it.
    ``results_fingerprint``: the hash of what decides the results, of the config as composed
    (``runs.fingerprints``; ``reuse=true`` and the report match runs by it).
    ``run_fingerprint``: what ``resume=true`` matches a run folder by. ``resume``: where the run
    continues (None: a fresh run). ``job``: its place in Hydra (``HydraJob()`` outside).
    ``lightning``: the trainer, loggers and callbacks of ``config``, as factories."""

    config: Mapping[str, Any]
    config_yaml: str
    results_fingerprint: str
    run_fingerprint: dict
    lightning: LightningParts
    resume: ResumePoint | None = None
    job: HydraJob = field(default_factory=HydraJob)

    @property
    def output_dir(self) -> Path:
        return Path(self.config["paths"]["output_dir"])

    @property
    def params(self) -> dict[str, Any]:
        """The run's MLflow params: ``config`` less ``NOT_LOGGED``."""
        return logged_params(self.config)

    def node(self, key: str) -> Mapping[str, Any]:
        """The config node ``key`` (``dataset``, ``trainer`` ...); empty when absent."""
        return self.config.get(key) or {}
