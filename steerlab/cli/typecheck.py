"""The checker behind ``steerlab.cli.schema``: a composed config node against a dataclass whose
field annotations say what each key holds.

Annotations understood: ``int``, ``float`` (an integer is a number too; never NaN or
infinite), ``bool``, ``str``, ``Any`` (not checked), ``Literal[...]`` (choices), ``X | None``
(null allowed), unions of these, ``list[X]``, ``tuple[X, Y]`` / ``tuple[X, ...]`` (a YAML list),
``dict[str, X]``, a nested dataclass (a config node), a union of dataclasses told apart by
their ``name: Literal["..."]`` field (``dataset``, ``loss``: the members' order is the order
of the choices in the message), and ``Annotated[X, Range(...)]`` or ``Annotated[X, Check(...)]``
for a range or any other rule.

Keys of the node that the dataclass does not declare are left alone (Hydra refuses new keys
without ``+``; a library may check the rest, e.g. unknown simulator options), so are keys left
``???`` (the command says what is required) and keys starting with ``_`` (``_target_``).
Interpolations are resolved before a value is checked.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import InterpolationResolutionError

from steerlab.errors import ConfigError, check_choice

_NAMES = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}
_PLURALS = {int: "integers", float: "numbers", bool: "booleans", str: "strings"}
_COUNTS = {2: "a pair of", 3: "3"}


@dataclass(frozen=True)
class Range:
    """The bounds of a number: ``Annotated[int, Range(ge=1)]`` is an integer >= 1."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None

    def holds(self, value: float) -> bool:
        return (
            (self.ge is None or value >= self.ge)
            and (self.gt is None or value > self.gt)
            and (self.le is None or value <= self.le)
            and (self.lt is None or value < self.lt)
        )

    def text(self) -> str:
        low = f"[{_number(self.ge)}" if self.ge is not None else None
        low = f"({_number(self.gt)}" if self.gt is not None else low
        high = f"{_number(self.le)}]" if self.le is not None else None
        high = f"{_number(self.lt)})" if self.lt is not None else high
        if low and high:
            return f"in {low}, {high}"
        if low:
            return f">= {low[1:]}" if low[0] == "[" else f"> {low[1:]}"
        return f"<= {high[:-1]}" if high and high[-1] == "]" else f"< {(high or '')[:-1]}"


@dataclass(frozen=True)
class Check:
    """A rule of its own: ``holds(value)`` after the annotated type held; ``text`` is what the
    message says is expected."""

    holds: Callable[[Any], bool]
    text: str


def check_node(node: Any, schema: type, key: str = "") -> None:
    """Raise ``ConfigError`` for the first value of ``node`` (a ``DictConfig`` or dict) that
    ``schema`` (a dataclass) refuses; ``key`` is the node's own key (prefix of the messages)."""
    hints = _hints(schema)
    _check_entries(node, [(f.name, hints[f.name]) for f in dataclasses.fields(schema)], key)


def check_value(value: Any, tp: Any, key: str) -> None:
    """Raise ``ConfigError`` naming ``key`` unless ``value`` is of type ``tp``."""
    if not _matches(value, tp, key):
        raise ConfigError(f"{key}={_shown(value)} is not valid: expected {describe(tp)}", key)


def describe(tp: Any) -> str:
    """What the message says a value of ``tp`` is: ``an integer >= 1 or null``."""
    base, rules = _split(tp)
    if rules:
        text = " ".join(r.text() if isinstance(r, Range) else r.text for r in rules)
        return f"{describe(base)} {text}" if isinstance(rules[0], Range) else text
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is Any:
        return "any value"
    if tp in _NAMES:
        return _NAMES[tp]
    if origin is Literal:
        return "one of: " + ", ".join(str(a) for a in args)
    if _is_union(tp):
        members = _members(tp)
        text = " or ".join(describe(a) for a in members)
        return text + " or null" if len(members) < len(args) else text
    if origin in (list, tuple):
        item = args[0] if args else Any
        if origin is tuple and args and args[-1] is not Ellipsis:
            count = _COUNTS.get(len(args), str(len(args)))
            return f"{count} {_plural(item)}"
        plural = _plural(item)
        return f"a list {plural}" if plural.startswith("of:") else f"a list of {plural}"
    if origin is dict:
        return "a mapping"
    if dataclasses.is_dataclass(tp):
        return "a mapping of " + ", ".join(f.name for f in dataclasses.fields(tp))
    return str(tp)


# --------------------------------------------------------------------------- internals
def _matches(value: Any, tp: Any, key: str) -> bool:
    """Whether ``value`` is a ``tp``; raises itself where it can say more (a choice, a nested
    key), returns False for the caller's generic message."""
    base, rules = _split(tp)
    if rules:
        if not _matches(value, base, key):
            return False
        for rule in rules:
            if isinstance(rule, Range) and not rule.holds(value):
                return False
            if isinstance(rule, Check) and not rule.holds(value):
                return False
        return True
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is Any:
        return True
    if tp is bool:
        return isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is float:
        number = isinstance(value, int | float) and not isinstance(value, bool)
        return number and math.isfinite(value)
    if tp is str:
        return isinstance(value, str)
    if origin is Literal:
        if not any(_same(value, a) for a in args):
            check_choice(key, value, args)
        return True
    if _is_union(tp) and _is_optional_choice(tp):
        if value is not None:  # the choice's message, with null among the choices
            choices = typing.get_args(_members(tp)[0])
            if not any(_same(value, a) for a in choices):
                check_choice(key, value, [*choices, _NULL])
        return True
    if _is_union(tp):
        return _matches_union(value, tp, key)
    if origin in (list, tuple):
        return _matches_list(value, origin, args, key)
    if origin is dict:
        if not isinstance(value, DictConfig | dict):
            return False
        item = args[1] if args else Any
        _check_entries(value, [(name, item) for name in value], key)
        return True
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, DictConfig | dict):
            return False
        check_node(value, tp, key)
        return True
    raise TypeError(f"schema type {tp!r} of {key} is not supported")


def _matches_union(value: Any, tp: Any, key: str) -> bool:
    args = typing.get_args(tp)
    if value is None:
        return type(None) in args
    members = _members(tp)
    if len(members) == 1:
        return _matches(value, members[0], key)
    if all(dataclasses.is_dataclass(a) for a in members):  # told apart by their name
        if not isinstance(value, DictConfig | dict):
            return False
        by_name = {typing.get_args(_hints(m)["name"])[0]: m for m in members}
        name = value.get("name")
        check_choice(f"{key}.name", name, by_name)
        check_node(value, by_name[name], key)
        return True
    for member in members:
        try:
            if _matches(value, member, key):
                return True
        except ConfigError:  # a member's own message (a choice): the union says more
            continue
    return False


def _matches_list(value: Any, origin: type, args: tuple, key: str) -> bool:
    if not isinstance(value, list | tuple):
        return False
    if origin is tuple and args and args[-1] is not Ellipsis:
        return len(value) == len(args) and all(
            _matches(v, a, key) for v, a in zip(value, args, strict=True)
        )
    item = args[0] if args else Any
    if typing.get_origin(item) is Literal:  # each element a choice: the choice's message
        for v in value:
            _matches(v, item, key)
        return True
    return all(_matches(v, item, key) for v in value)


def _check_entries(node: Any, entries: list[tuple[Any, Any]], key: str) -> None:
    """Check ``node[name]`` against ``tp`` for each ``(name, tp)`` that ``node`` holds."""
    for name, tp in entries:
        if name not in node or str(name).startswith("_") or _is_missing(node, name):
            continue
        try:
            value = _value(node, name)
        except _Unresolved:
            continue
        check_value(value, tp, f"{key}.{name}" if key else str(name))


class _Unresolved(Exception):
    """A value whose interpolation cannot be resolved here: the command meets the error where
    it reads the value, as without the check (``out: .../${report.experiment}`` with the
    experiment left ``???`` is the report's "experiment is required")."""


def _value(node: Any, name: str) -> Any:
    """``node[name]`` with interpolations resolved, as plain Python below a config node."""
    if not isinstance(node, DictConfig):
        return node[name]
    try:
        value = node[name]
        if isinstance(value, ListConfig):
            return OmegaConf.to_container(value, resolve=True)
    except InterpolationResolutionError:
        raise _Unresolved from None
    return value


def _is_missing(node: Any, name: str) -> bool:
    if isinstance(node, DictConfig):
        return OmegaConf.is_missing(node, name)
    return node[name] == "???"


@functools.cache
def _hints(schema: type) -> dict[str, Any]:
    return typing.get_type_hints(schema, include_extras=True)


def _split(tp: Any) -> tuple[Any, list]:
    """``Annotated[X, *rules]`` -> ``(X, rules)``; any other type -> ``(tp, [])``."""
    if typing.get_origin(tp) is Annotated:
        base, *meta = typing.get_args(tp)
        return base, [m for m in meta if isinstance(m, Range | Check)]
    return tp, []


def _is_union(tp: Any) -> bool:
    return typing.get_origin(tp) in (Union, types.UnionType)


def _members(tp: Any) -> list:
    """The members of a union other than ``None``."""
    return [a for a in typing.get_args(tp) if a is not type(None)]


def _is_optional_choice(tp: Any) -> bool:
    """``Literal[...] | None``."""
    members = _members(tp)
    return len(members) == 1 and typing.get_origin(members[0]) is Literal


class _Null:
    """``null`` among the choices of a message."""

    def __str__(self) -> str:
        return "null"

    __repr__ = __str__


_NULL = _Null()


def _same(value: Any, choice: Any) -> bool:
    """``value == choice`` of the same kind (``True`` is not the choice ``1``)."""
    return value == choice and isinstance(value, bool) == isinstance(choice, bool)


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def _plural(tp: Any) -> str:
    if typing.get_origin(tp) is Literal:
        return describe(tp).removeprefix("one ")  # "of: a, b"
    base, _ = _split(tp)
    if base in _PLURALS:
        return _PLURALS[base] if base is tp else f"{_PLURALS[base]} ({describe(tp)})"
    return f"values ({describe(tp)})"


def _shown(value: Any) -> str:
    if isinstance(value, DictConfig | ListConfig):
        value = OmegaConf.to_container(value, resolve=False)
    return repr(value)
