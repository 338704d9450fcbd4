"""Hydra's composition errors as steerlab's one line (``steerlab: error: ...``, exit code 2)
instead of Hydra's several lines, exit code 1 and its ``HYDRA_FULL_ERROR`` hint::

    data.sampling.powr: no such key (did you mean data.sampling.power?); valid keys of
    data.sampling: balanced, bin_deg, power; +data.sampling.powr=2 would not be valid either:
    data.sampling takes only these keys

``composition_error`` reads the exception (an unknown key: whether ``+key=`` would be valid,
from the command's schema; a value that cannot be merged; a missing option; an override that
cannot be parsed; a sweep without ``-m``); ``hydra_errors_as_user_errors`` applies it where
Hydra reports errors, so single runs, ``-m`` multiruns (every job's config is composed before
the first runs) and ``--cfg`` all print it.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, NamedTuple

from hydra.errors import ConfigCompositionException, MissingConfigException, OverrideParseException
from omegaconf import DictConfig
from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

from steerlab.cli.schema import plain, schema_of
from steerlab.compat.internals import HydraText, config_root, reporting_through
from steerlab.errors import ConfigError
from steerlab.schema.annotations import (
    OpenNode,
    TargetNode,
    declared_keys,
    describe,
    field_type,
    node_type,
    unknown_key,
)
from steerlab.schema.validation import target_parameters

#: the exceptions of Hydra's composition
HYDRA_ERRORS = (ConfigCompositionException, OverrideParseException)


@contextmanager
def hydra_errors_as_user_errors(config_name: str) -> Iterator[None]:
    """Inside, a composition error Hydra would report (``HYDRA_ERRORS``) is printed as one
    ``steerlab: error:`` line and exits with code 2 (Hydra reports every error of a command
    through one function of its own, ``compat.internals.reporting_through``)."""

    def translating(func: Any) -> Any:
        def translated() -> Any:
            try:
                return func()
            except HYDRA_ERRORS as exc:
                error = composition_error(exc, config_name)
                print(f"steerlab: error: {error}", file=sys.stderr)
                sys.exit(2)

        return translated

    with reporting_through(translating):
        yield


def composition_error(exc: BaseException, config_name: str) -> ConfigError:
    """Hydra's composition error ``exc`` (of ``config_name``'s config) as one line."""
    cause = _omegaconf_cause(exc)
    message = str(exc)
    if isinstance(exc, OverrideParseException):
        reason = _flat(exc.message).removesuffix(".")
        return ConfigError(f"{exc.override!r} could not be parsed: {reason}")
    if isinstance(exc, MissingConfigException) or HydraText.MISSING_OPTION.search(message):
        return _missing_option(message)
    if isinstance(cause, ConfigKeyError | ConfigAttributeError) and message.startswith(
        HydraText.NO_KEY
    ):
        line = HydraText.NO_KEY_ADD.search(message)
        return _unknown_key(cause, line.group(1) if line else None, config_name)
    if message.startswith(HydraText.MERGE) and cause is not None:
        return _merge_error(message.split(" ", 3)[-1], cause, config_name)
    found = HydraText.APPEND_EXISTS.match(message)
    if found:
        key = found.group(1)
        line = HydraText.APPEND_LINE.search(message)
        plain_line = line.group(1) if line else f"{key}=..."
        return ConfigError(
            f"+{plain_line}: {key} is in the config already: write {plain_line} "
            f"(or ++{plain_line}: set whether there or not)",
            key,
        )
    found = HydraText.DELETE_MISSING.match(message)
    if found:
        key = found.group(1)
        return ConfigError(f"~{key}: {key} is not in the config: nothing to delete", key)
    found = HydraText.AMBIGUOUS.match(message)
    if found:
        line = found.group(1)
        key, _, value = line.partition("=")
        return ConfigError(
            f"{line}: several values are a sweep, which needs -m; for a list write "
            f"{key}=[{value}], for a text with commas {key}='{value}'",
            key,
        )
    found = HydraText.SWEEP_WITHOUT_M.match(message)
    if found:
        return ConfigError(f"{found.group(1)}: a sweep needs -m (--multirun)")
    found = HydraText.GROUP_TWICE.match(message)
    if found:
        group, option = found.groups()
        return ConfigError(
            f"+{group}={option}: {group} is chosen already (without +: {group}={option})", group
        )
    text = _flat(message) or _flat(str(cause or "")) or type(exc).__name__
    if cause is not None and _flat(str(cause)) not in text:
        text = f"{text}: {_flat(str(cause))}"
    return ConfigError(text)


# --------------------------------------------------------------------------- the cases
def _unknown_key(cause: OmegaConfBaseException, line: str | None, config_name: str) -> ConfigError:
    """A key the config does not have: the valid ones, and whether ``+key=`` is."""
    key = str(cause.full_key)
    parent = cause.parent_node
    parent_key = key.rpartition(".")[0]
    hidden = ("hydra",) if not parent_key else ()  # Hydra's own node: not the command's keys
    names = [str(k) for k in parent] if isinstance(parent, DictConfig) else []
    added = f"+{line}" if line else f"+{key}=..."
    found = _addable(key, parent, config_name)
    if found.ok:
        why = f" ({found.why})" if found.why else ""
        return ConfigError(f"{key} is not in the config: add it with {added}{why}", key)
    valid = [k for k in names if not k.startswith("_") and k not in hidden]
    valid += [k for k in found.declared if k not in valid]
    more = f"any parameter of {found.target}" if found.target else ""
    text = unknown_key(key, valid, more, found.params)
    return ConfigError(f"{text}; {added} would not be valid either: {found.why}", key)


class _Addable(NamedTuple):
    """Whether ``+key=`` would be valid (``ok``), why or why not; the keys the node's schema
    declares; for a node Hydra instantiates, its ``_target_`` and the parameters it takes."""

    ok: bool
    why: str = ""
    declared: Sequence[str] = ()
    target: str = ""
    params: Sequence[str] = ()


def _addable(key: str, parent: Any, config_name: str) -> _Addable:
    path = key.split(".")
    closed = f"{'.'.join(path[:-1]) or 'the config'} takes only these keys"
    if path[0] == "hydra":
        return _Addable(False, closed)  # Hydra's own config is typed: it takes no new key
    schema = schema_of(config_name)
    if schema is None or path[0] in ("paths",):
        return _Addable(True)
    data = _root_data(parent)
    parent_tp = field_type(schema, data, path[:-1]) if len(path) > 1 else schema
    node = node_type(parent_tp, _at(data, path[:-1])) if parent_tp is not None else Any
    declared = declared_keys(node)
    if isinstance(node, type) and issubclass(node, TargetNode):
        target = str(parent.get("_target_") or "") if isinstance(parent, DictConfig) else ""
        params = target_parameters(target) if target else None
        if params is None or path[-1] in params:
            return _Addable(True, f"a parameter of {target}" if target else "")
        return _Addable(False, f"{target} takes no parameter {path[-1]}", declared, target, params)
    if path[-1] in declared:
        return _Addable(True)  # declared by the schema, left out of this config
    if declared and not (isinstance(node, type) and issubclass(node, OpenNode)):
        return _Addable(False, closed, declared)
    return _Addable(True)  # a mapping of any keys (tags), or a node that takes more


def _merge_error(line: str, cause: OmegaConfBaseException, config_name: str) -> ConfigError:
    """A value Hydra cannot merge into the config (a mapping where a list is)."""
    key = str(getattr(cause, "full_key", "") or line.partition("=")[0].lstrip("+~"))
    reason = _flat(str(cause).split("\n")[0])
    found = HydraText.MERGE_KINDS.fullmatch(reason)
    if found:
        given, there = (_kind(k) for k in found.groups())
        reason = f"{given} cannot replace {there}"
    schema = schema_of(config_name)
    data = _root_data(getattr(cause, "parent_node", None))
    tp = field_type(schema, data, key.split(".")) if schema is not None else None
    expected = f"; expected {describe(tp)}" if tp is not None else ""
    return ConfigError(f"{line} is not valid: {reason}{expected}", key)


def _missing_option(message: str) -> ConfigError:
    """An option (``group/option``) no file holds, with the group's options."""
    found = HydraText.MISSING_OPTION.search(message)
    what = found.group(1) if found else "a config"
    options = HydraText.OPTION_LINE.findall(message.split(HydraText.SEARCH_PATH)[0])
    group, _, option = what.rpartition("/")
    if not group:
        return ConfigError(f"no config named {what!r}")
    valid = ", ".join(options) if options else "none"
    return ConfigError(f"{group}={option!r} is not valid; choose one of: {valid}", group)


# --------------------------------------------------------------------------- helpers
def _omegaconf_cause(exc: BaseException) -> OmegaConfBaseException | None:
    """The first OmegaConf error among ``exc``'s causes."""
    seen = exc.__cause__ or exc.__context__
    while seen is not None and not isinstance(seen, OmegaConfBaseException):
        seen = seen.__cause__ or seen.__context__
    return seen


def _root_data(node: Any) -> Any:
    """The whole config ``node`` is part of, as plain Python ({} if that cannot be had)."""
    try:
        root = config_root(node)
        return plain(root) if isinstance(root, DictConfig) else {}
    except Exception:  # a node without its config, or values that cannot be resolved
        return {}


def _at(data: Any, path: list[str]) -> Any:
    for name in path:
        data = data.get(name) if isinstance(data, dict) else None
    return data


def _kind(name: str) -> str:
    return {"Dict": "a mapping", "List": "a list"}.get(name, name)


def _flat(text: str) -> str:
    """``text`` on one line, without Hydra's pointers to its docs."""
    text = HydraText.DOCS_POINTER.sub("", text)
    return " ".join(text.split())
