"""Hydra's runtime as values: the job a command runs as (``hydra_job``), read here, at the
command boundary, and handed down as ``runs.sweeps.HydraJob`` (the layers below never ask
Hydra)."""

from __future__ import annotations

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode

from steerlab.runs.contract import CHOICE_TAGS
from steerlab.runs.sweeps import HydraJob


def in_multirun() -> bool:
    """Whether this is a job of a Hydra multirun (``-m``)."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def hydra_job() -> HydraJob:
    """This Hydra run's choices of the groups that tag a run (``CHOICE_TAGS``: ``budget``,
    ``experiment``), whether it is a multirun's job, and its task overrides; ``HydraJob()``
    outside Hydra."""
    if not HydraConfig.initialized():
        return HydraJob()
    hc = HydraConfig.get()
    choices = {g: str(hc.runtime.choices.get(g) or "-") for g in CHOICE_TAGS}
    return HydraJob(choices, in_multirun(), tuple(str(o) for o in hc.overrides.task))
