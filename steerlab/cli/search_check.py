"""A hyperparameter search's space checked against the command's schema before the study opens
(``steerlab.cli.sweep_check.CheckSweep``, before the MLflow store is prepared): a space that
cannot work stops with one line naming the sweep and the value, before any trial, MLflow run
or ``optuna.db``::

    steerlab: error: search space: model.optimizer.lr=interval(-1.0,0.1): model.optimizer.lr=-1.0
    is not valid: expected a number > 0

- a config group's choices (``loss=choice(mae, huber)``) must be its options (its
  ``conf/<group>/*.yaml``); the config of each choice is composed and checked;
- the config of one trial (each key at its first choice or low end) is composed (a key the
  config lacks: ``steerlab.cli.composition``'s line) and checked by the schema (a key added
  with ``+`` that the schema does not declare, a value it refuses);
- every choice and both ends of every interval or range must pass the schema's check of its
  key (type and range); a key of the simulator (``dataset.sim.*``), whose ranges are
  ``SimConfig``'s, is checked by building the trial's ``SimConfig`` with each of them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from omegaconf import DictConfig, OmegaConf

from steerlab import group_options
from steerlab.cli.composition import HYDRA_ERRORS, composition_error
from steerlab.cli.schema import check, checked_data, schema_of
from steerlab.errors import ConfigError, check_choice
from steerlab.schema.annotations import field_type
from steerlab.schema.validation import check_value
from steerlab.search.space import Param, SearchSpace
from steerlab.sim.config import SimConfig

SIM_PREFIX = "dataset.sim."

TrialConfig = Callable[[Sequence[str]], DictConfig]


def check_search_space(space: SearchSpace, trial_config: TrialConfig, config_name: str) -> None:
    """Raise ``ConfigError`` for the first part of ``space`` no trial of which could run."""
    first = space.first_point()
    groups = [p for p in space.params if group_options(_key(p))]
    for param in groups:
        for value in param.values():
            try:
                check_choice(_key(param), value, group_options(_key(param)))
            except ConfigError as exc:
                raise _in_space(param, exc) from None
    points = [({}, first)] + [
        ({p.name: v}, {**first, p.name: v}) for p in groups for v in p.values()[1:]
    ]
    configs = []
    for choice, point in points:
        try:
            configs.append(_composed(space, point, trial_config, config_name))
            check(configs[-1], config_name)
        except ConfigError as exc:
            with_choice = " ".join(f"{k}={v}" for k, v in choice.items())
            raise _in_space(_param_of(space, exc), exc, with_choice) from None
    schema, data = schema_of(config_name), checked_data(configs[0])
    _check_sim_values(space, configs[0])
    for param in space.params:
        tp = field_type(schema, data, param.name.split(".")) if schema is not None else None
        if param in groups or tp is None:
            continue
        for value in param.values():
            try:
                check_value(value, tp, param.name)
            except ConfigError as exc:
                raise _in_space(param, exc) from None


def _composed(
    space: SearchSpace, point: dict, trial_config: TrialConfig, config_name: str
) -> DictConfig:
    """The config of the trial at ``point``; Hydra's composition error as one line."""
    try:
        return trial_config(space.overrides(point))
    except HYDRA_ERRORS as exc:
        raise composition_error(exc, config_name) from None


def _check_sim_values(space: SearchSpace, config: DictConfig) -> None:
    """Each choice and both ends of every searched ``dataset.sim.*`` key, set in the trial's
    simulator config, must give a valid ``SimConfig`` (its own checks: the ranges live there)."""
    sim = OmegaConf.select(config, "dataset.sim")
    if OmegaConf.select(config, "dataset.name") != "sim" or sim is None:
        return
    base = OmegaConf.to_container(sim, resolve=True)
    for param in (p for p in space.params if p.name.startswith(SIM_PREFIX)):
        field = param.name[len(SIM_PREFIX) :]
        for value in param.values():
            try:
                SimConfig.from_dict({**base, field: value})
            except ConfigError as exc:
                text = str(exc).replace("SimConfig.", SIM_PREFIX)  # the key as the user wrote it
                raise _in_space(param, ConfigError(text, param.name)) from None


def _key(param: Param) -> str:
    return param.key.lstrip("+~")


def _param_of(space: SearchSpace, error: ConfigError) -> Param | None:
    """The searched key an error names (None: a fixed key's)."""
    keys = {k.lstrip("+~") for k in error.keys}
    return next((p for p in space.params if p.name in keys or _key(p) in keys), None)


def _in_space(param: Param | None, error: ConfigError, with_choice: str = "") -> ConfigError:
    """``error`` placed in the space: the sweep it is about, and the choice of a group it met
    (``with loss=mae``)."""
    where = f"search space: {param.written}" if param is not None else "search space"
    if with_choice:
        where += f" (with {with_choice})"
    return ConfigError(f"{where}: {error}", error.keys)
