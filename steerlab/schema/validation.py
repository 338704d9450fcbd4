"""A composed config checked against its schema dataclass by pydantic, and pydantic's errors as
steerlab's one line (the annotations are ``steerlab.schema.annotations``').

Each schema dataclass becomes a pydantic model (``model_of``, made once per dataclass) whose
scalars are strict (``1`` is not ``true``, ``"1"`` is not a number; a float is never NaN or
infinite), whose ``Range`` is a ``Field(ge=..., gt=..., le=..., lt=...)``, whose ``Check`` is
an ``AfterValidator``, and whose union of dataclasses is discriminated by ``name``. A node
holds only its declared keys (``extra="forbid"``) unless its dataclass is a ``TargetNode``
(and the key a parameter of its ``_target_``) or an ``OpenNode``. Every field has a default,
so a key a node lacks is not required (``???`` keys are left out before the check).

The first error pydantic reports becomes a ``ConfigError`` naming the full dotted key, the value
and what the key expects, as ``annotations.describe`` says it::

    model.optimizer.lr=0 is not valid: expected a number > 0
    fusion.at='conv9' is not valid; choose one of: none, input, conv1, ...
    data.sampling.powr: no such key (did you mean data.sampling.power?); valid keys of ...
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import pydoc
import typing
from typing import Annotated, Any, Literal, Union

from pydantic import (
    AfterValidator,
    AllowInfNan,
    ConfigDict,
    Field,
    Strict,
    TypeAdapter,
    ValidationError,
    create_model,
    model_validator,
)

from steerlab.errors import ConfigError, check_choice
from steerlab.schema.annotations import (
    Check,
    OpenNode,
    Range,
    TargetNode,
    choices_of,
    declared_keys,
    describe,
    field_type,
    hints,
    is_union,
    members_of,
    node_type,
    split,
    unknown_key,
)

_SCALARS = {
    bool: Annotated[bool, Strict()],
    int: Annotated[int, Strict()],
    str: Annotated[str, Strict()],
    float: Annotated[float, Strict(), AllowInfNan(False)],
}


def check_node(data: Any, schema: type, key: str = "") -> None:
    """Raise ``ConfigError`` for the first value of ``data`` (a config node as plain Python)
    that ``schema`` (a dataclass) refuses; ``key`` is the node's own key (prefix of the
    messages)."""
    try:
        adapter(schema).validate_python(data)
    except ValidationError as exc:
        raise as_config_error(exc, schema, data, key) from None


def check_options(options: Any, key: str) -> None:
    """Raise ``ConfigError`` for the first field of ``options`` (an instance of a schema
    dataclass: a library option class checking itself) that its own annotations refuse;
    ``key``: the config node it is (the messages' prefix)."""
    check_node(dataclasses.asdict(options), type(options), key)


def check_value(value: Any, tp: Any, key: str) -> None:
    """Raise ``ConfigError`` naming ``key`` unless ``value`` (plain Python) is of type ``tp``:
    the check of one value, e.g. each end of a search interval."""
    try:
        adapter(tp).validate_python(value)
    except ValidationError as exc:
        raise _one_value_error(exc, tp, value, key) from None


@functools.cache
def adapter(tp: Any) -> TypeAdapter:
    """pydantic's validator of schema type ``tp`` (made once: a few milliseconds each)."""
    return TypeAdapter(pydantic_type(tp))


def pydantic_type(tp: Any) -> Any:
    """``tp`` (a schema annotation) as the type pydantic validates (the module docstring)."""
    base, rules = split(tp)
    if rules:
        return Annotated[(pydantic_type(base), *(_rule(r) for r in rules))]
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is Any or tp is type(None) or origin is Literal:
        return tp
    if tp in _SCALARS:
        return _SCALARS[tp]
    if is_union(tp):
        members = tuple(pydantic_type(a) for a in args)
        nodes = [a for a in args if a is not type(None)]
        if len(nodes) > 1 and all(dataclasses.is_dataclass(a) for a in nodes):
            return Annotated[Union[members], Field(discriminator="name")]  # noqa: UP007
        return Union[members]  # noqa: UP007
    if origin is list:
        return list[pydantic_type(args[0]) if args else Any]
    if origin is tuple:
        return tuple[tuple(a if a is Ellipsis else pydantic_type(a) for a in args)]
    if origin is dict:
        return dict[str, pydantic_type(args[1]) if args else Any]
    if dataclasses.is_dataclass(tp):
        return model_of(tp)
    raise TypeError(f"schema type {tp!r} is not supported")


@functools.cache
def model_of(schema: type) -> type:
    """The pydantic model of the schema dataclass ``schema``."""
    names = {f.name for f in dataclasses.fields(schema)}
    fields: dict[str, Any] = {
        name: (pydantic_type(tp), None) for name, tp in hints(schema).items() if name in names
    }
    fields["target_"] = (_SCALARS[str] | None, Field(None, alias="_target_"))
    open_node = issubclass(schema, TargetNode | OpenNode)
    validators = {}
    if issubclass(schema, TargetNode):
        validators["target_parameters"] = model_validator(mode="before")(
            functools.partial(_target_parameters, names)
        )
    return create_model(
        f"{schema.__name__}Node",
        __config__=ConfigDict(extra="allow" if open_node else "forbid", protected_namespaces=()),
        __validators__=validators,
        **fields,
    )


def _rule(rule: Range | Check) -> Any:
    if isinstance(rule, Range):
        return Field(gt=rule.gt, ge=rule.ge, lt=rule.lt, le=rule.le)

    def holds(value: Any) -> Any:
        if not rule.holds(value):
            raise ValueError(rule.text)
        return value

    return AfterValidator(holds)


def _target_parameters(declared: set[str], data: Any) -> Any:
    """A ``TargetNode``'s keys beyond its declared ones must be parameters of its class."""
    if not isinstance(data, dict):
        return data
    extra = [k for k in data if k not in declared and k != "_target_"]
    target = data.get("_target_")
    if extra and isinstance(target, str):
        params = target_parameters(target)
        for key in extra:
            if params is not None and key not in params:
                raise UnknownParameter(key, target, params)
    return data


class UnknownParameter(ValueError):
    """A key of a ``TargetNode`` that is neither declared nor a parameter of its class."""

    def __init__(self, key: str, target: str, params: list[str]) -> None:
        super().__init__(f"{target} takes no parameter {key}")
        self.key, self.target, self.params = key, target, params


@functools.cache
def target_parameters(target: str) -> list[str] | None:
    """The parameters of the class (or function) ``target`` names; None where any name goes
    (``**kwargs``) or the class cannot be found (instantiating it will say so)."""
    try:
        params = inspect.signature(pydoc.locate(target)).parameters.values()
    except Exception:  # not importable here, or no signature: the instantiation says more
        return None
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    return [p.name for p in params if p.kind is not inspect.Parameter.VAR_POSITIONAL]


# --------------------------------------------------------------------------- the message
def as_config_error(exc: ValidationError, schema: type, data: Any, prefix: str) -> ConfigError:
    """pydantic's first error about ``data`` (checked against ``schema``) as one line."""
    err = exc.errors(include_url=False)[0]
    path = config_path(err["loc"], schema, data)
    key = ".".join(filter(None, (prefix, *path)))
    kind = err["type"]
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        parent = field_type(schema, data, path[:-1]) if path[:-1] else schema
        node = node_type(parent, _at(data, path[:-1]))
        return ConfigError(unknown_key(key, declared_keys(node)), key)
    unknown = err.get("ctx", {}).get("error")
    if isinstance(unknown, UnknownParameter):
        node = node_type(field_type(schema, data, path), _at(data, path))
        full = f"{key}.{unknown.key}" if key else unknown.key
        more = f"any parameter of {unknown.target}"
        return ConfigError(unknown_key(full, declared_keys(node), more, unknown.params), full)
    tp = field_type(schema, data, path)
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        names = [typing.get_args(hints(m)["name"])[0] for m in _members(tp)]
        return _choice_error(f"{key}.name", err.get("ctx", {}).get("tag"), names)
    value = _at(data, path)
    choices = choices_of(tp)
    if choices is not None and kind == "literal_error":
        one = err["input"] if isinstance(value, list | tuple) else value
        return _choice_error(key, one, choices)
    return ConfigError(f"{key}={_shown(value)} is not valid: expected {describe(tp)}", key)


def config_path(loc: tuple, schema: type, data: Any) -> list[str]:
    """The config keys of an error's location: pydantic's ``loc`` walked beside the schema,
    less the tags it adds for a union's member; it ends at a list or at a union of other
    types than dataclasses (a key names the whole value)."""
    path: list[str] = []
    tp: Any = schema
    parts = list(loc)
    while parts:
        base, _ = split(tp)
        members = members_of(base) if is_union(base) else []
        if len(members) > 1 and not all(dataclasses.is_dataclass(m) for m in members):
            break  # a union of types: the key names the whole value
        if len(members) > 1:
            parts.pop(0)  # the tag of the member the ``name`` chose
        node = node_type(tp, data)
        part = parts.pop(0) if parts else None
        if not isinstance(part, str) or not isinstance(data, dict) or part not in data:
            break
        path.append(part)
        data = data[part]
        if dataclasses.is_dataclass(node):
            tp = hints(node).get(part)
        elif typing.get_origin(node) is dict:
            tp = typing.get_args(node)[1] if typing.get_args(node) else Any
        else:
            break
        if tp is None:  # a key the dataclass does not declare
            break
    return path


def _one_value_error(exc: ValidationError, tp: Any, value: Any, key: str) -> ConfigError:
    err = exc.errors(include_url=False)[0]
    choices = choices_of(tp)
    if choices is not None and err["type"] == "literal_error":
        return _choice_error(key, err["input"] if isinstance(value, list) else value, choices)
    return ConfigError(f"{key}={_shown(value)} is not valid: expected {describe(tp)}", key)


def _choice_error(key: str, value: Any, choices: list) -> ConfigError:
    try:
        check_choice(key, value, choices)
    except ConfigError as exc:
        return exc
    return ConfigError(f"{key}={_shown(value)} is not valid", key)


def _members(tp: Any) -> list:
    base, _ = split(tp)
    return [m for m in typing.get_args(base) if dataclasses.is_dataclass(m)]


def _at(data: Any, path: list[str]) -> Any:
    for name in path:
        data = data.get(name) if isinstance(data, dict) else None
    return data


def _shown(value: Any) -> str:
    return repr(value)
