"""The options of a hyperparameter search (``conf/hydra/sweeper/steerlab_optuna.yaml``), checked
before anything runs, and the sampler they describe.

A ``ConfigError`` names the option by its own name (``direction``, ``n_trials``); the sweeper
places it under ``hydra.sweeper``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hydra.utils import instantiate
from omegaconf import OmegaConf

from steerlab.errors import ConfigError, check_choice

DIRECTIONS = ("maximize", "minimize")
#: the options, in the order of the sweeper's config (``params`` is the search space)
OPTIONS = ("study_name", "storage", "direction", "n_trials", "n_jobs", "sampler", "params")
#: a study name: it is written into each trial's overrides (the tag ``optuna_study``) as it is
STUDY_NAME = re.compile(r"[A-Za-z0-9_.\-]+")
SAMPLER_EXAMPLES = "optuna.samplers.TPESampler, optuna.samplers.RandomSampler"


@dataclass(frozen=True)
class SearchOptions:
    """``study_name``: the study, resumed by this name; ``storage``: its database URL (None: in
    memory, nothing to resume); ``direction``: ``maximize`` or ``minimize`` the value each trial
    returns; ``n_trials``: complete trials the study is to have; ``n_jobs``: trials asked and
    launched together; ``sampler``: ``{_target_: an Optuna sampler class, its arguments}``
    (None: Optuna's default, TPE)."""

    study_name: str
    storage: str | None = None
    direction: str = "maximize"
    n_trials: int = 20
    n_jobs: int = 1
    sampler: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.study_name, str) and STUDY_NAME.fullmatch(self.study_name)):
            raise ConfigError(
                f"study_name={self.study_name!r} is not valid: expected a name of letters, "
                "digits, '_', '-' and '.'",
                "study_name",
            )
        if self.storage is not None and not (
            isinstance(self.storage, str) and "://" in self.storage
        ):
            raise ConfigError(
                f"storage={self.storage!r} is not valid: expected a database URL "
                "(sqlite:///PATH, postgresql://..., mysql://...) or null (in memory: no resume)",
                "storage",
            )
        check_choice("direction", self.direction, DIRECTIONS)
        for name in ("n_trials", "n_jobs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name}={value!r} is not valid: expected an integer >= 1", name)
        if self.sampler is not None:
            target = self.sampler.get("_target_") if isinstance(self.sampler, Mapping) else None
            if not isinstance(target, str):
                raise ConfigError(
                    f"sampler={_shown(self.sampler)} is not valid: expected a mapping with "
                    f"_target_ (a class of optuna.samplers: {SAMPLER_EXAMPLES}) or null (TPE)",
                    "sampler",
                )
            seed = self.sampler.get("seed")
            if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
                raise ConfigError(
                    f"sampler.seed={seed!r} is not valid: expected an integer or null", "sampler"
                )


def make_sampler(spec: Mapping[str, Any] | None, seed_offset: int = 0) -> Any:
    """The Optuna sampler ``spec`` describes (``SearchOptions.sampler``). Its ``seed``, if any,
    is moved on by ``seed_offset`` (the trials the study already has): a resumed search draws
    new points instead of the ones its first run drew, and a rerun of the same command on the
    same study draws the same ones."""
    # optuna is imported where a search runs: Hydra imports the sweeper at every start
    from optuna.samplers import BaseSampler, TPESampler

    if spec is None:
        return TPESampler()
    kwargs = dict(spec)
    if kwargs.get("seed") is not None:
        kwargs["seed"] = int(kwargs["seed"]) + seed_offset
    target = kwargs["_target_"]
    try:
        sampler = instantiate(kwargs)
    except Exception as exc:  # a class that is not there, an argument it does not take
        reason = " ".join(str(exc).split())
        raise ConfigError(f"sampler: {target} could not be made: {reason}", "sampler") from None
    if not isinstance(sampler, BaseSampler):
        raise ConfigError(
            f"sampler._target_={target!r} is not a class of optuna.samplers: {SAMPLER_EXAMPLES}",
            "sampler",
        )
    return sampler


def plain(value: Any) -> Any:
    """A config node as plain Python (the sweeper's options arrive as OmegaConf nodes)."""
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def _shown(value: Any) -> str:
    return repr(plain(value))
