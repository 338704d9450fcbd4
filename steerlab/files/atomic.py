"""A file or folder appears whole under its final name, or not at all.

``atomic_path(final)`` yields a temporary path beside ``final`` (same folder, so the rename
cannot cross file systems; same suffix, so writers that choose the format by extension, OpenCV
and matplotlib, still do), renames it over ``final`` when the block ends normally, and removes
it when the block raises. A failed write (disk full, quota, read-only: ``errors.WRITE_ERRNOS``)
leaves as one ``OutputWriteError`` naming ``final``. Temporary names start with ``.`` and carry
``.tmp-<pid>-``; ``remove_stale_temporaries`` deletes those a killed process left.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from steerlab.errors import is_write_error, write_error

#: the part of every temporary name that marks it as one
#: (``.best.ckpt.tmp-<pid>-<host>-<random>.ckpt``)
TEMPORARY_MARK = ".tmp-"
#: this machine in a temporary name: a pid means nothing on another host sharing the folder
HOST_TAG = hashlib.sha1(socket.gethostname().encode()).hexdigest()[:6]
#: a temporary of another host is stale only past this age (its writer cannot be asked)
FOREIGN_MAX_AGE_S = 24 * 3600.0


def temporary_name(final: Path) -> Path:
    """A fresh temporary path beside ``final``: hidden, marked with the writer's pid and host,
    with ``final``'s suffix."""
    final = Path(final)
    tag = f"{os.getpid()}-{HOST_TAG}-{uuid.uuid4().hex[:8]}"
    return final.parent / f".{final.name}{TEMPORARY_MARK}{tag}{final.suffix}"


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


@contextmanager
def _removed_on_error(tmp: Path, final: Path, what: str, hint: str) -> Iterator[None]:
    """Remove ``tmp`` when the block raises; a failed write leaves as ``OutputWriteError``."""
    try:
        yield
    except BaseException as exc:
        _remove(tmp)
        if is_write_error(exc):
            raise write_error(exc, final, what, hint) from None
        raise


@contextmanager
def atomic_path(final: str | Path, what: str = "", hint: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``final`` to write; renamed to ``final`` when the block
    ends, removed when it raises. ``what`` (``"the checkpoint"``) and ``hint`` (what to do)
    go into the ``OutputWriteError`` of a failed write."""
    final = Path(final)
    tmp = temporary_name(final)
    with _removed_on_error(tmp, final, what, hint):
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{tmp}: the writer wrote nothing")
        os.replace(tmp, final)


@contextmanager
def atomic_dir(final: str | Path, what: str = "", hint: str = "") -> Iterator[Path]:
    """``atomic_path`` for a folder: the block fills a fresh temporary folder beside ``final``,
    which then replaces ``final`` (an older ``final`` is removed once the new one is in place)."""
    final = Path(final)
    tmp = temporary_name(final)
    with _removed_on_error(tmp, final, what, hint):
        tmp.mkdir(parents=True)
        yield tmp
        if final.exists():
            old = temporary_name(final)
            os.replace(final, old)
            os.replace(tmp, final)
            _remove(old)
        else:
            os.replace(tmp, final)


def find_write_error(exc: BaseException | None) -> OSError | None:
    """The failed write (``errors.WRITE_ERRNOS``) behind ``exc``: itself, or an exception it
    was raised from or during (libraries wrap a full disk in their own errors)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if is_write_error(exc):
            return exc  # type: ignore[return-value]
        exc = exc.__cause__ or exc.__context__
    return None


def write_bytes(final: str | Path, data: bytes, what: str = "", hint: str = "") -> Path:
    """Write ``data`` to ``final`` whole or not at all (flushed to disk before the rename)."""
    with atomic_path(final, what, hint) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    return Path(final)


def write_text(final: str | Path, text: str, what: str = "", hint: str = "") -> Path:
    return write_bytes(final, text.encode("utf-8"), what, hint)


def write_json(final: str | Path, obj: Any, what: str = "", hint: str = "") -> Path:
    """``obj`` as indented JSON; a NaN or infinity is refused (``allow_nan=False``): JSON has no
    such number, and a reader would take ``NaN`` for one."""
    text = json.dumps(obj, indent=2, sort_keys=True, default=str, allow_nan=False) + "\n"
    return write_text(final, text, what, hint)


def _writer_alive(name: str, age_s: float) -> bool:
    """Whether the writer of a temporary name may still run: its pid runs on this host, or the
    name is another host's and younger than ``FOREIGN_MAX_AGE_S``."""
    try:
        pid_text, host, *_ = name.split(TEMPORARY_MARK, 1)[1].split("-")
        pid = int(pid_text)
    except (IndexError, ValueError):
        return False
    if host != HOST_TAG:
        return age_s < FOREIGN_MAX_AGE_S
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(folder: str | Path, older_than_s: float = 0.0) -> list[Path]:
    """Remove the temporary files and folders in ``folder`` that a killed writer left: marked
    names of this host whose process is gone, of another host (a shared file system) older than
    ``FOREIGN_MAX_AGE_S``, or any older than ``older_than_s`` seconds when that is > 0 (a pid
    reused since). Returns what was removed."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    now = time.time()
    for path in folder.iterdir():
        if not path.name.startswith(".") or TEMPORARY_MARK not in path.name:
            continue
        try:
            age = now - path.lstat().st_mtime
        except OSError:
            continue
        if not _writer_alive(path.name, age) or (older_than_s > 0 and age > older_than_s):
            _remove(path)
            removed.append(path)
    return removed
