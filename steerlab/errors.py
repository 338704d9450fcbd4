"""Errors a user can cause and fix: bad configuration values and bad data.

The command-line entry points catch ``SteerlabError`` and print its message on one line
(no traceback), so every message must name the option, file or line at fault and, where
there is a fixed set, the valid choices.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager


class SteerlabError(Exception):
    """Base class of errors that a user can act on."""


class ConfigError(SteerlabError, ValueError):
    """A configuration value is invalid."""


class DataError(SteerlabError, ValueError):
    """Data on disk (or passed in) is missing, malformed or inconsistent."""


class TrainingDivergedError(SteerlabError, FloatingPointError):
    """The training loss became NaN or infinite: the run stops, its checkpoints are kept."""


def check_keys(option: str, keys: Iterable[str], valid: Iterable[str]) -> None:
    """Raise ``ConfigError`` naming ``option``'s unknown keys and the valid ones."""
    valid = list(valid)
    unknown = sorted(set(keys) - set(valid))
    if unknown:
        raise ConfigError(f"{option} has unknown keys {unknown}; valid: {', '.join(valid)}")


def check_choice(option: str, value: object, choices: Iterable[object]) -> None:
    """Raise ``ConfigError`` naming ``option`` and the valid ``choices`` unless ``value`` is one."""
    choices = list(choices)
    if value not in choices:
        valid = ", ".join(str(c) for c in choices)
        raise ConfigError(f"{option}={value!r} is not valid; choose one of: {valid}")


@contextmanager
def exit_on_user_error(*also: type[BaseException]) -> Iterator[None]:
    """For command-line entry points: a ``SteerlabError`` (or one of ``also``) is printed as one
    ``steerlab: error: ...`` message on stderr and exits with code 2, without a traceback."""
    try:
        yield
    except (SteerlabError, *also) as exc:
        print(f"steerlab: error: {exc}", file=sys.stderr)
        sys.exit(2)
