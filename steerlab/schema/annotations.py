"""The annotations of the config schemas (the dataclasses the library's option classes and
``steerlab.cli``'s command schemas are), what a message says each one expects, and where a
dotted key leads in a schema. The checking itself is pydantic's (``steerlab.schema.validation``).

Annotations understood: ``int``, ``float`` (an integer is a number too; never NaN or
infinite), ``bool``, ``str`` (none of them converted from another type: ``1`` is not
``true``), ``Any`` (not checked), ``Literal[...]`` (choices), ``X | None`` (null allowed),
unions of these, ``list[X]``, ``tuple[X, Y]`` / ``tuple[X, ...]`` (a YAML list),
``dict[str, X]``, a nested dataclass (a config node), a union of dataclasses told apart by
their ``name: Literal["..."]`` field (``dataset``, ``loss``: the members' order is the order
of the choices in the message), and ``Annotated[X, Range(...)]`` or ``Annotated[X, Check(...)]``
for a range or any other rule.

A node holds the keys its dataclass declares and no others (a key added with ``+`` that the
schema lacks is refused, naming the valid ones), unless the dataclass says otherwise:
``TargetNode`` (a node Hydra instantiates: it may also hold any parameter of its
``_target_``'s class, ``+trainer.max_steps=5``) or ``OpenNode`` (any further entries,
``+callbacks.mine={_target_: ...}``). Keys left ``???`` (the command says what is required),
keys whose interpolation cannot be resolved here and keys starting with ``_`` are not checked;
a declared key a node lacks is not required.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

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


class TargetNode:
    """A schema dataclass of a node Hydra instantiates (``_target_``): besides its declared
    keys the node may hold any parameter of that class (``+trainer.max_steps=5``)."""


class OpenNode:
    """A schema dataclass of a node that may hold entries besides its declared keys (more
    callbacks, more loggers: ``+callbacks.mine={_target_: ...}``)."""


def describe(tp: Any) -> str:
    """What the message says a value of ``tp`` is: ``an integer >= 1 or null``."""
    base, rules = split(tp)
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
    if is_union(tp):
        members = members_of(tp)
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


def unknown_key(key: str, valid: list[str], more: str = "", others: Sequence[str] = ()) -> str:
    """The message of a key that is not there: ``data.sampling.powr: no such key (did you mean
    data.sampling.power?); valid keys of data.sampling: balanced, bin_deg, power``. ``more``:
    what else is valid (``any parameter of lightning.pytorch.Trainer``), ``others``: its
    names, for the suggestion."""
    parent, _, name = key.rpartition(".")
    close = difflib.get_close_matches(name, [*valid, *others], n=1, cutoff=0.6)
    hint = f" (did you mean {'.'.join(filter(None, (parent, close[0])))}?)" if close else ""
    where = f"of {parent}" if parent else "at the top level"
    listed = ", ".join(valid) if valid else "none"
    listed += f", or {more}" if more else ""
    return f"{key}: no such key{hint}; valid keys {where}: {listed}"


# --------------------------------------------------------------------------- schema lookups
def field_type(schema: type, data: Any, path: list[str]) -> Any:
    """The annotation of the dotted key ``path`` in ``schema`` (``data``: the config as plain
    Python, to tell a union's dataclasses apart by ``name``); None where the schema has none."""
    tp: Any = schema
    for name in path:
        node = node_type(tp, data)
        if dataclasses.is_dataclass(node):
            tp = hints(node).get(name)
        elif typing.get_origin(node) is dict:
            args = typing.get_args(node)
            tp = args[1] if args else Any
        else:
            return Any if node is Any else None
        if tp is None:
            return None
        data = data.get(name) if isinstance(data, dict) else None
    return tp


def node_type(tp: Any, data: Any) -> Any:
    """``tp`` as the type of a config node holding ``data``: without ``Annotated`` and null;
    of a union of dataclasses, the one ``data["name"]`` names (the first if none does)."""
    base, _ = split(tp)
    if not is_union(base):
        return base
    members = [split(m)[0] for m in members_of(base)]
    nodes = [m for m in members if dataclasses.is_dataclass(m) or typing.get_origin(m) is dict]
    if not nodes:
        return base
    name = data.get("name") if isinstance(data, dict) else None
    for member in nodes:
        if dataclasses.is_dataclass(member) and name in typing.get_args(hints(member).get("name")):
            return member
    return nodes[0]


def declared_keys(tp: Any) -> list[str]:
    """The keys a schema dataclass declares (none for any other type)."""
    return [f.name for f in dataclasses.fields(tp)] if dataclasses.is_dataclass(tp) else []


# --------------------------------------------------------------------------- annotations
@functools.cache
def hints(schema: type) -> dict[str, Any]:
    return typing.get_type_hints(schema, include_extras=True)


def split(tp: Any) -> tuple[Any, list]:
    """``Annotated[X, *rules]`` -> ``(X, rules)``; any other type -> ``(tp, [])``."""
    if typing.get_origin(tp) is Annotated:
        base, *meta = typing.get_args(tp)
        return base, [m for m in meta if isinstance(m, Range | Check)]
    return tp, []


def is_union(tp: Any) -> bool:
    return typing.get_origin(tp) in (Union, types.UnionType)


def members_of(tp: Any) -> list:
    """The members of a union other than ``None``."""
    return [a for a in typing.get_args(tp) if a is not type(None)]


def choices_of(tp: Any) -> list | None:
    """The choices of ``Literal[...]``, ``Literal[...] | None`` (null among them),
    ``list[Literal[...]]`` or ``tuple[Literal[...], ...]``; None for any other type."""
    base, _ = split(tp)
    if typing.get_origin(base) in (list, tuple) and typing.get_args(base):
        base, _ = split(typing.get_args(base)[0])
    if typing.get_origin(base) is Literal:
        return list(typing.get_args(base))
    members = members_of(base) if is_union(base) else []
    if len(members) == 1 and typing.get_origin(members[0]) is Literal:
        return [*typing.get_args(members[0]), NULL]
    return None


class _Null:
    """``null`` among the choices of a message."""

    def __str__(self) -> str:
        return "null"

    __repr__ = __str__


NULL = _Null()


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def _plural(tp: Any) -> str:
    if typing.get_origin(tp) is Literal:
        return describe(tp).removeprefix("one ")  # "of: a, b"
    base, _ = split(tp)
    if base in _PLURALS:
        return _PLURALS[base] if base is tp else f"{_PLURALS[base]} ({describe(tp)})"
    return f"values ({describe(tp)})"


# --------------------------------------------------------------------------- common types
Positive = Annotated[float, Range(gt=0)]
NonNegative = Annotated[float, Range(ge=0)]
AtLeastOne = Annotated[int, Range(ge=1)]
Count = Annotated[int, Range(ge=0)]
#: a file or folder (relative ones are relative to the current folder)
FilePath = str
