"""Errors a user can cause and fix: bad configuration values and bad data.

The command-line entry points catch ``SteerlabError`` and print its message on one line
(no traceback), so every message must name the option, file or line at fault and, where
there is a fixed set, the valid choices.
"""

from __future__ import annotations

import errno
import re
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager

from omegaconf.errors import MissingMandatoryValue


class SteerlabError(Exception):
    """Base class of errors that a user can act on."""


class ConfigError(SteerlabError, ValueError):
    """A configuration value is invalid.

    ``key``: the parameter (or parameters) the message names, written in the message as the
    library knows it (``lstm_hidden=-1 must be >= 1``). Library code names its own parameters;
    the code that built the object from a config node renames them to config keys with
    ``key_scope`` / ``config_scope``: the message then reads
    ``model.net.lstm_hidden=-1 must be >= 1``.
    """

    def __init__(self, message: str, key: str | Sequence[str] | None = None) -> None:
        super().__init__(message)
        self.keys: tuple[str, ...] = (key,) if isinstance(key, str) else tuple(key or ())

    def renamed(self, rename: Mapping[str, str]) -> ConfigError:
        """This error with each of its keys renamed by ``rename`` (``key_scope``'s rule)."""
        message, keys = str(self), []
        for key in self.keys:
            new = rename_key(key, rename)
            # the key as a word of its own: not a part of a longer name or dotted path
            word = rf"(?<![\w.]){re.escape(key)}(?![\w])"
            message = re.sub(word, lambda _, new=new: new, message)
            keys.append(new)
        return ConfigError(message, tuple(keys))


def rename_key(key: str, rename: Mapping[str, str]) -> str:
    """``key`` by ``rename``: the longest entry that is ``key`` or a dotted prefix of it is
    replaced by its value (``{"net": "model.net"}``: ``net.fc_dim`` -> ``model.net.fc_dim``);
    the entry ``""`` (if any) prefixes every other key (``{"": "data"}``: ``seq_len`` ->
    ``data.seq_len``). A key no entry matches stays as it is."""
    parts = key.split(".")
    for n in range(len(parts), 0, -1):
        head = ".".join(parts[:n])
        if head in rename:
            return ".".join([rename[head], *parts[n:]]).strip(".")
    if "" in rename and rename[""]:
        return f"{rename['']}.{key}"
    return key


@contextmanager
def key_scope(rename: str | Mapping[str, str]) -> Iterator[None]:
    """A ``ConfigError`` with keys raised inside leaves with its keys renamed (``rename_key``):
    a string puts every key under it (``key_scope("augment")``: ``flip_prob`` ->
    ``augment.flip_prob``), as a class does for the parts it builds from its own parameters."""
    mapping = {"": rename} if isinstance(rename, str) else dict(rename)
    try:
        yield
    except ConfigError as exc:
        if not exc.keys:
            raise
        raise exc.renamed(mapping).with_traceback(exc.__traceback__) from exc.__cause__


@contextmanager
def config_scope(
    node: str = "", parts: Mapping[str, str] | None = None, **params: str
) -> Iterator[None]:
    """Where the parameters of objects built inside come from in the config, for their
    ``ConfigError``s: a parameter named in ``params`` (``fusion="fusion.at"``) or ``parts``
    (dotted: ``{"net.fusion": "fusion.at"}``) by its entry (the longest matching one), every
    other one put under ``node``::

        with config_scope("model.net", fusion="fusion.at", input_height="data.height"):
            net = SteeringNet(**cfg.model.net, fusion=cfg.fusion.at, input_height=cfg.data.height)
        # steerlab: error: model.net.lstm_hidden=-1 must be >= 1

    Used where objects are built from config nodes (the commands, ``training.builders``)."""
    with key_scope({"": node, **(parts or {}), **params}):
        yield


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
        return ConfigError(f"{key} is required: pass {key}=VALUE", key)
    if is_write_error(exc):
        return write_error(exc)
    return None


def check_keys(option: str, keys: Iterable[str], valid: Iterable[str]) -> None:
    """Raise ``ConfigError`` naming ``option``'s unknown keys and the valid ones."""
    valid = list(valid)
    unknown = sorted(set(keys) - set(valid))
    if unknown:
        raise ConfigError(f"{option} has unknown keys {unknown}; valid: {', '.join(valid)}", option)


def check_choice(option: str, value: object, choices: Iterable[object]) -> None:
    """Raise ``ConfigError`` naming ``option`` and the valid ``choices`` unless ``value`` is one."""
    choices = list(choices)
    if value not in choices:
        valid = ", ".join(str(c) for c in choices)
        raise ConfigError(f"{option}={value!r} is not valid; choose one of: {valid}", option)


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
