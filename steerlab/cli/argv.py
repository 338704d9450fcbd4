"""The command line, checked before Hydra composes it (``scaffold.command``): Hydra's flags, and
the option chosen for every config group, the optional ones included, against the files there
are. Hydra skips an ``optional`` default whose file is missing without a word (``optional
budget: null``, ``optional experiment: null``: ``budget=decisiv`` would run the default
budget), so each ``group=option`` (a sweep ``group=a,b`` or ``choice(a,b)``: each option) of
the command line must name a ``<group>/<option>.yaml`` of the command's config folder::

    steerlab: error: budget='decisiv' is not valid; choose one of: decisive, paper, smoke, standard

A group the command's config does not have (``loss=mae`` for ``drive``) is named with the
groups it has. Hydra's own groups (``hydra/launcher=...``: their options are plugins too) are
Hydra's to check; its message is made one line too (``steerlab.cli.composition``).
"""

from __future__ import annotations

import argparse
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, ValueType
from hydra.errors import HydraException

from steerlab import group_options
from steerlab.compat.internals import hydra_args_parser
from steerlab.errors import ConfigError, check_choice


@dataclass(frozen=True)
class Default:
    """A config group of a command's defaults list: its default ``option`` (None: none) and
    whether it is ``optional`` (a missing file is skipped)."""

    option: str | None
    optional: bool


def parse_command_line(argv: Sequence[str], command: str) -> argparse.Namespace:
    """``argv`` as Hydra's own argument parser reads it; a bad flag is a ``ConfigError`` (one
    line, where argparse prints its usage and exits)."""
    parser = hydra_args_parser()

    def refuse(message: str) -> None:
        raise ConfigError(
            f"{message}; usage: python -m steerlab.{command} [-m] [--cfg job|hydra|all] "
            "[group=option ...] [key=value ...] (--help: the options)"
        )

    parser.error = refuse  # type: ignore[method-assign]
    return parser.parse_args(list(argv))


def quote_plain_values(argv: Sequence[str]) -> list[str]:
    """Each ``key=value`` override Hydra's grammar cannot read whose value is a path (a ``/``
    in it) or has letters beyond ASCII (``source=/data/vidéo (1).mp4``: brackets, quotes) as
    the quoted string it means, ``key='...'``, so such paths are taken as they are; anything
    else is left as it is (Hydra's message, made one line, says what it cannot read)."""
    parser = OverridesParser.create()
    out = []
    for arg in argv:
        key, eq, value = arg.partition("=")
        path_like = "/" in value or not value.isascii()
        if arg.startswith("-") or not eq or not key or value[:1] in ("'", '"') or not path_like:
            out.append(arg)
            continue
        try:
            parser.parse_override(arg)
            out.append(arg)
            continue
        except HydraException:
            pass
        escaped = value.replace("'", "\\'")  # Hydra: a backslash escapes only a quote
        quoted = f"{key}='{escaped}'"
        try:
            parser.parse_override(quoted)
        except HydraException:
            quoted = arg  # not a plain value: Hydra's own message (made one line) says why
        out.append(quoted)
    return out


def check_command_line(argv: Sequence[str], command: str, config_dir: Path) -> None:
    """Raise ``ConfigError`` for a bad Hydra flag or a group option ``argv`` names that
    ``config_dir`` does not have (see the module docstring)."""
    args = parse_command_line(argv, command)
    if args.config_path or args.config_dir:  # other config folders: Hydra's to check
        return
    defaults = command_defaults(config_dir, args.config_name or command)
    parser = OverridesParser.create()
    for text in args.overrides:
        try:
            override = parser.parse_override(text)
        except HydraException:  # bad syntax: the composition's message names it
            continue
        check_group_override(override, defaults, config_dir, args.config_name or command)


def check_group_override(
    override: Override, defaults: dict[str, Default], config_dir: Path, command: str
) -> None:
    """Raise ``ConfigError`` unless each option ``override`` gives a config group exists."""
    group = override.key_or_group
    if "." in group or group.split("/")[0] == "hydra" or override.is_delete():
        return
    options = group_options(group, config_dir)
    if not options:
        return  # not a config group: a key
    if group not in defaults and not (override.is_add() or override.is_force_add()):
        groups = ", ".join(sorted(g for g in defaults if g.split("/")[0] != "hydra"))
        raise ConfigError(
            f"{override.input_line}: {command} has no config group {group}; its groups: {groups}"
        )
    default = defaults.get(group, Default(None, True))
    for value in _chosen(override):
        if value is None and (default.optional or default.option is None):
            continue
        check_choice(group, value, options)


def _chosen(override: Override) -> list[Any]:
    """The options an override chooses: one, or each of a sweep's (none for ``glob``)."""
    kind = override.value_type
    if kind == ValueType.ELEMENT:
        value = override.value()
        return [value if value is None else str(value)]
    if kind in (ValueType.SIMPLE_CHOICE_SWEEP, ValueType.CHOICE_SWEEP, ValueType.RANGE_SWEEP):
        return list(override.sweep_string_iterator())
    return []


@functools.cache
def command_defaults(config_dir: Path, config_name: str) -> dict[str, Default]:
    """The config groups of ``config_dir/<config_name>.yaml``'s defaults list (and of the
    configs it extends, ``dagger.yaml``'s ``- train``): group -> ``Default``."""
    out: dict[str, Default] = {}
    path = config_dir / f"{config_name}.yaml"
    if not path.is_file():
        return out
    entries = (yaml.safe_load(path.read_text()) or {}).get("defaults") or []
    for entry in entries:
        if isinstance(entry, str):
            if entry != "_self_":
                out.update(command_defaults(config_dir, entry))
            continue
        if not isinstance(entry, dict) or len(entry) != 1:
            continue
        ((head, option),) = entry.items()
        words = str(head).split()
        group = words[-1].split("@")[0].lstrip("/")
        before = out.get(group)
        optional = "optional" in words or (before is not None and before.optional)
        out[group] = Default(None if option is None else str(option), optional)
    return out
