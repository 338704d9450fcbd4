"""The search space of a hyperparameter search, written in Hydra's sweep grammar.

Each entry of ``hydra.sweeper.params`` (``{config key: sweep}``) and each sweep on the command
line (which wins over an entry of the same key) is parsed by Hydra's own override parser and
becomes an Optuna distribution:

- ``interval(low, high)``: ``FloatDistribution(low, high)``; ``tag(log, interval(...))``: the
  same on a log scale (``log=True``);
- ``int(interval(low, high))`` or ``tag(int, interval(...))``: ``IntDistribution(low, high)``,
  both bounds included (Optuna's rule);
- ``range(start, stop[, step])``: the values Hydra's range lists (``stop`` excluded), as
  ``IntDistribution(first, last, step)`` (``FloatDistribution`` with that step for floats);
- ``choice(a, b, ...)`` or ``a,b,...``: ``CategoricalDistribution`` (a config group's options,
  ``loss: choice(mae, steeringloss2)``, included);
- a plain value (``seed: 3``): not searched; every trial gets it, as it gets the command line's
  other overrides.

A ``ConfigError`` names the entry as ``params.<key>``; the sweeper places it under
``hydra.sweeper``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from numbers import Real
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import (
    ChoiceSweep,
    IntervalSweep,
    Override,
    QuotedString,
    RangeSweep,
    ValueType,
)
from hydra.errors import HydraException
from optuna.distributions import (
    BaseDistribution,
    CategoricalDistribution,
    FloatDistribution,
    IntDistribution,
)

from steerlab.errors import ConfigError

#: the tags a sweep may carry: ``log`` samples on a log scale, ``int`` samples integers
TAGS = ("log", "int")
#: the sweeps a search space understands (for the messages)
GRAMMAR = (
    "interval(low, high), tag(log, interval(low, high)), int(interval(low, high)), "
    "range(start, stop[, step]), choice(a, b, ...)"
)


@dataclass(frozen=True)
class Param:
    """One searched config key. ``name``: the key (the Optuna parameter's name); ``key``: the
    key as its override writes it (with a ``+``/``++`` prefix, if any); ``labels``: for a
    categorical, each choice as Hydra's grammar writes it; ``written``: the sweep as the user
    wrote it (``hydra.sweeper.params.loss.beta='interval(0, 1)'``, or the command line's
    ``loss.beta=interval(0,1)``), for messages."""

    name: str
    key: str
    distribution: BaseDistribution
    labels: tuple[str, ...] = ()
    written: str = ""

    def values(self) -> list[Any]:
        """The values that bound the distribution: each choice, or both ends."""
        if isinstance(self.distribution, CategoricalDistribution):
            return list(self.distribution.choices)
        return [self.distribution.low, self.distribution.high]

    def override(self, value: Any) -> str:
        """The override that sets this key to ``value`` (one of the distribution's values)."""
        if isinstance(self.distribution, CategoricalDistribution):
            return f"{self.key}={self.labels[int(self.distribution.to_internal_repr(value))]}"
        return f"{self.key}={element_text(value)}"

    def first(self) -> Any:
        """A value of the distribution: its first choice, or its low bound."""
        if isinstance(self.distribution, CategoricalDistribution):
            return self.distribution.choices[0]
        return self.distribution.low


@dataclass(frozen=True)
class SearchSpace:
    """The searched keys (``params``) and the overrides every trial gets (``fixed``)."""

    params: tuple[Param, ...]
    fixed: tuple[str, ...] = ()

    @property
    def distributions(self) -> dict[str, BaseDistribution]:
        return {p.name: p.distribution for p in self.params}

    def overrides(self, values: Mapping[str, Any]) -> list[str]:
        """A trial's overrides: the fixed ones, then each searched key set to ``values[name]``."""
        return [*self.fixed, *(p.override(values[p.name]) for p in self.params)]

    def first_point(self) -> dict[str, Any]:
        """One point of the space (each key's first choice or low bound): what composing a
        trial's config is checked with before any trial is asked."""
        return {p.name: p.first() for p in self.params}


def element_text(value: Any) -> str:
    """``value`` as the value of a Hydra override (``true``, ``null``, ``0.0003``, ``8``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def parse_space(
    params: Mapping[str, Any] | None, arguments: Sequence[str] = (), config_loader: Any = None
) -> SearchSpace:
    """The search space of ``params`` (``hydra.sweeper.params``; a nested mapping is read as
    dotted keys) and the command line's task overrides ``arguments``: each sweep becomes a
    ``Param``, each plain value a fixed override. ``config_loader``: Hydra's, for ``glob``."""
    parser = OverridesParser.create(config_loader=config_loader)
    entries: dict[str, tuple[Override, str | None]] = {}
    for key, value in _flat(params or {}):
        where = f"params.{key}"
        override = _parse(parser, f"{key}={_value_text(value, where)}", where)
        entries[override.key_or_group] = (override, where)
    for argument in arguments:
        override = _parse(parser, argument, None)
        entries[override.key_or_group] = (override, None)
    searched, fixed = [], []
    for name, (override, where) in entries.items():
        if override.is_sweep_override():
            dist, labels = distribution(override, where)
            written = _written(override, where)
            searched.append(Param(name, override.get_key_element(), dist, labels, written))
        else:
            fixed.append(_plain(override))
    if not searched:
        raise ConfigError(
            f"params: nothing to search: give at least one key a sweep ({GRAMMAR})", "params"
        )
    return SearchSpace(tuple(searched), tuple(fixed))


def distribution(
    override: Override, where: str | None = None
) -> tuple[BaseDistribution, tuple[str, ...]]:
    """The Optuna distribution of a sweep override (see the module docstring), and for a
    categorical each choice's text. ``where``: the key a ``ConfigError`` names."""
    sweep = override.value()
    if override.value_type == ValueType.GLOB_CHOICE_SWEEP:
        raise _refused(override, where, "is not supported: list the options with choice(...)")
    unknown = sorted(set(sweep.tags) - set(TAGS))
    if unknown:
        valid = ", ".join(TAGS)
        raise _refused(override, where, f"has the unknown tag(s) {unknown}; valid tags: {valid}")
    log, integer = "log" in sweep.tags, "int" in sweep.tags
    try:
        if isinstance(sweep, ChoiceSweep):
            return _categorical(override, sweep, where), tuple(override.sweep_string_iterator())
        if isinstance(sweep, RangeSweep):
            return _range(override, sweep, where, log, integer), ()
        if isinstance(sweep, IntervalSweep):
            return _interval(override, sweep, where, log, integer), ()
    except ConfigError:
        raise
    except ValueError as exc:  # Optuna's checks of the bounds and steps
        raise _refused(override, where, f"is not valid: {exc}") from None
    raise _refused(override, where, f"is not a sweep of: {GRAMMAR}")


# --------------------------------------------------------------------------- internals
def _categorical(override: Override, sweep: ChoiceSweep, where: str | None) -> BaseDistribution:
    if sweep.tags:
        raise _refused(override, where, "is not valid: tags (log, int) apply to interval and range")
    values = [v.text if isinstance(v, QuotedString) else v for v in sweep.list]
    if not all(v is None or isinstance(v, str | Real) for v in values):
        raise _refused(override, where, "is not valid: the choices must be numbers or strings")
    return CategoricalDistribution(values)


def _range(
    override: Override, sweep: RangeSweep, where: str | None, log: bool, integer: bool
) -> BaseDistribution:
    values = list(override.sweep_iterator())
    if not values:
        raise _refused(override, where, "is not valid: the range is empty")
    low, high, step = min(values), max(values), abs(sweep.step)
    if all(isinstance(v, int) for v in (*values, sweep.step)):
        return IntDistribution(low, high, log=log, step=step)
    if integer:
        raise _refused(override, where, "is not valid: tag(int, ...) needs whole numbers")
    return FloatDistribution(float(low), float(high), log=log, step=None if log else float(step))


def _interval(
    override: Override, sweep: IntervalSweep, where: str | None, log: bool, integer: bool
) -> BaseDistribution:
    low, high = sweep.start, sweep.end
    if not (math.isfinite(low) and math.isfinite(high)):
        raise _refused(override, where, "is not valid: the bounds must be finite")
    if integer or (isinstance(low, int) and isinstance(high, int)):
        if not (float(low).is_integer() and float(high).is_integer()):
            raise _refused(override, where, "is not valid: integer bounds must be whole numbers")
        return IntDistribution(int(low), int(high), log=log)
    return FloatDistribution(float(low), float(high), log=log)


def _flat(node: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    for key, value in node.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            yield from _flat(value, f"{name}.")
        else:
            yield name, value


def _value_text(value: Any, where: str) -> str:
    if isinstance(value, str):
        return value
    if value is None or isinstance(value, bool | Real):
        return element_text(value)
    raise ConfigError(
        f"{where}={value!r} is not valid: expected a sweep ({GRAMMAR}) or a plain value", where
    )


def _parse(parser: OverridesParser, text: str, where: str | None) -> Override:
    try:
        return parser.parse_override(text)
    except HydraException as exc:
        reason = " ".join(str(exc).split())
        if where is None:
            raise ConfigError(f"{text!r} could not be parsed: {reason}") from None
        value = text.partition("=")[2]
        raise ConfigError(
            f"{where}={value!r} could not be parsed ({reason}); write one of: {GRAMMAR}", where
        ) from None


def _refused(override: Override, where: str | None, why: str) -> ConfigError:
    value = override.get_value_string()  # the sweep as it was written
    if where is None:  # a sweep on the command line: named as it was typed
        return ConfigError(f"{override.get_key_element()}={value} {why}")
    return ConfigError(f"{where}={value!r} {why}", where)


def _written(override: Override, where: str | None) -> str:
    if where is None:  # a sweep on the command line: as it was typed
        return override.input_line or f"{override.get_key_element()}={override.get_value_string()}"
    return f"hydra.sweeper.{where}={override.get_value_string()!r}"


def _plain(override: Override) -> str:
    if override.is_delete() and override.value() is None:
        return override.get_key_element()
    return f"{override.get_key_element()}={override.get_value_element_as_str()}"
