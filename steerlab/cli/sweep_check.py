"""A multirun checked before anything of it runs or is made: the Hydra callback ``CheckSweep``,
first of the multirun's callbacks (``conf/hydra/default.yaml``), before the MLflow store is
prepared, the sweep folder made or the sweeper set up. A refusal is one ``steerlab: error:``
line, exit code 2.

- Hydra's basic sweeper (``-m key=a,b``, an experiment's ``hydra.sweeper.params``): each
  swept config group's options must exist (``argv.check_group_override``: an optional group
  skips a missing file without a word) and the config of every job must compose (an unknown
  key, a value that cannot be merged: ``steerlab.cli.composition``'s line). A job's value the
  schema refuses is that job's failure (a FAILED run; the others go on: ``runs.sweeps``).
- steerlab's Optuna sweeper (``hparams_search=...``): its options (``search.options``), the
  search space's grammar (``search.space``) and the space against the schema
  (``steerlab.cli.search_check``): no trial, no MLflow run, no ``optuna.db`` for a space that
  cannot work.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from steerlab import CONF_DIR
from steerlab.cli.argv import check_group_override, command_defaults
from steerlab.cli.composition import HYDRA_ERRORS, composition_error
from steerlab.cli.search_check import check_search_space
from steerlab.compat.internals import BASIC_SWEEPER, split_sweep
from steerlab.errors import ConfigError, check_keys, config_scope, exit_on_user_error
from steerlab.search import SWEEPER_PLUGIN
from steerlab.search.options import OPTIONS, SearchOptions, plain
from steerlab.search.space import parse_space


class CheckSweep(Callback):
    """Hydra callback: check a multirun before it starts (see the module docstring)."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        with exit_on_user_error():
            check_sweep(config)


def check_sweep(config: DictConfig) -> None:
    """Raise ``ConfigError`` for a multirun of ``config`` (its master config) that cannot run."""
    sweeper = config.hydra.sweeper
    target = str(sweeper.get("_target_", ""))
    config_name = str(config.hydra.job.config_name)
    arguments = [str(a) for a in config.hydra.overrides.task]
    loader = GlobalHydra.instance().config_loader()

    def trial_config(overrides: Sequence[str]) -> DictConfig:
        return loader.load_sweep_config(config, list(overrides))

    if target == SWEEPER_PLUGIN:
        with config_scope("hydra.sweeper"):
            options = {k: plain(v) for k, v in sweeper.items() if not str(k).startswith("_")}
            check_keys("hydra.sweeper", options, OPTIONS)
            SearchOptions(**{k: v for k, v in options.items() if k != "params"})
            space = parse_space(options.get("params"), arguments, loader)
        check_search_space(space, trial_config, config_name)
    elif target == BASIC_SWEEPER:
        params = plain(sweeper.get("params")) or {}
        jobs = _jobs([f"{k}={v}" for k, v in params.items()] + arguments, config_name)
        for job in jobs:
            try:
                trial_config(job)
            except HYDRA_ERRORS as exc:
                raise composition_error(exc, config_name) from None


def _jobs(texts: list[str], config_name: str) -> list[list[str]]:
    """Each job's overrides, as the basic sweeper will make them; the swept group options
    checked against their files first."""
    parser = OverridesParser.create(config_loader=GlobalHydra.instance().config_loader())
    try:
        overrides = parser.parse_overrides(texts)
    except HydraException as exc:
        raise composition_error(exc, config_name) from None
    config_dir = Path(CONF_DIR)
    defaults = command_defaults(config_dir, config_name)
    for override in overrides:
        check_group_override(override, defaults, config_dir, config_name)
    try:
        jobs = split_sweep(overrides)
    except HydraException as exc:  # a sweep the basic sweeper does not take (interval)
        reason = " ".join(str(exc).split())
        raise ConfigError(f"{reason} (-m takes a,b, choice(...) or range(...))") from None
    return jobs
