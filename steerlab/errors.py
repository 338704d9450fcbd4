"""Errors a user can cause and fix: bad configuration values and bad data.

The command-line entry points catch ``SteerlabError`` and print its message on one line
(no traceback), so every message must name the option, file or line at fault and, where
there is a fixed set, the valid choices.
"""

from __future__ import annotations

import errno
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

from omegaconf.errors import MissingMandatoryValue


class SteerlabError(Exception):
    """Base class of errors that a user can act on."""


class ConfigError(SteerlabError, ValueError):
    """A configuration value is invalid."""


class DataError(SteerlabError, ValueError):
    """Data on disk (or passed in) is missing, malformed or inconsistent."""


class TrainingDivergedError(SteerlabError, FloatingPointError):
    """The training loss became NaN or infinite: the run stops, its checkpoints are kept."""


#: errno of a failed write the user can fix -> what it means
WRITE_ERRNOS = {
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is exceeded",
    errno.EFBIG: "the file size limit is reached",
    errno.EROFS: "the file system is read-only",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
}


class OutputWriteError(SteerlabError):
    """A file steerlab writes (checkpoint, cache, artifact) could not be written: disk full,
    quota, read-only or unwritable folder."""


def is_write_error(exc: BaseException) -> bool:
    return isinstance(exc, OSError) and exc.errno in WRITE_ERRNOS


def write_error(
    exc: OSError, path: object = None, what: str = "", hint: str = ""
) -> OutputWriteError:
    """The ``OutputWriteError`` of a failed write of ``what`` at ``path`` (default: the
    exception's file name). Every steerlab writer writes to a temporary name and renames the
    file or folder when complete, so the message can promise that nothing half-written is kept."""
    where = path if path is not None else exc.filename
    if what.endswith("="):  # an option and its value: paths.cache_dir=/x
        target = f"{what}{where}"
    else:
        target = " ".join(str(x) for x in (what, where) if x) or "a file"
    return OutputWriteError(
        f"could not write {target}: {describe_os_error(exc)}; nothing half-written was kept{hint}"
    )


def describe_os_error(exc: OSError) -> str:
    """What a failed file operation means, then the system's words: ``the disk is full (No
    space left on device)``."""
    reason = WRITE_ERRNOS.get(exc.errno, exc.strerror or str(exc))
    return f"{reason} ({exc.strerror or exc})"


def as_user_error(
    exc: BaseException, also: tuple[type[BaseException], ...] = ()
) -> BaseException | None:
    """``exc`` as an error the user can act on (its one-line message is the whole story), or
    None for a bug: a ``SteerlabError`` or one of ``also`` as it is, a ``???`` option left unset
    as a ``ConfigError`` naming it, a failed write (``WRITE_ERRNOS``) as an ``OutputWriteError``."""
    if isinstance(exc, (SteerlabError, *also)):
        return exc
    if isinstance(exc, MissingMandatoryValue):
        key = getattr(exc, "full_key", None) or "an option"
        return ConfigError(f"{key} is required: pass {key}=VALUE")
    if is_write_error(exc):
        return write_error(exc)
    return None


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
    """For command-line entry points: an error the user can act on (``as_user_error``: a
    ``SteerlabError`` or one of ``also``, an unset ``???`` option, a failed write) is printed as
    one ``steerlab: error: ...`` message on stderr and exits with code 2, without a traceback."""
    try:
        yield
    except Exception as exc:
        user_error = as_user_error(exc, also)
        if user_error is None:
            raise
        print(f"steerlab: error: {user_error}", file=sys.stderr)
        sys.exit(2)
