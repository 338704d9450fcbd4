"""A folder's manifest: what a complete write put there, written last, checked on opening.

``write_manifest(folder)`` records every file under ``folder`` (its path, size and a BLAKE2b
digest of its bytes) in ``folder/manifest.json``, written last (atomically), so a folder with a
manifest was complete when it was written. ``check_manifest(folder)`` compares the folder with
it: every listed file present with its size, and the digest of every file up to
``digest_limit`` bytes (the CSV, YAML and JSON files, the labels; a large image array or a
JPEG is checked by size, so opening a data set of a million frames reads no image). A mismatch
is a ``ManifestMismatch`` naming the first file that differs and how.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

from steerlab.files.atomic import TEMPORARY_MARK, write_json

MANIFEST_FILE = "manifest.json"
MANIFEST_VERSION = 1
#: files up to this size have their digest checked on opening, larger ones their size
DIGEST_LIMIT = 4 * 1024 * 1024


class ManifestMismatch(Exception):
    """A folder differs from its manifest (or has none); the message names the file."""


@dataclass(frozen=True)
class Manifest:
    files: dict[str, tuple[int, str]]  # relative path -> (size, digest)

    @property
    def total_bytes(self) -> int:
        return sum(size for size, _ in self.files.values())


def file_digest(path: Path) -> str:
    h = hashlib.blake2b(digest_size=16)
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _listed(folder: Path) -> list[Path]:
    out = []
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = sorted(d for d in dirnames if TEMPORARY_MARK not in d)
        for name in sorted(filenames):
            if name != MANIFEST_FILE and TEMPORARY_MARK not in name:
                out.append(Path(dirpath) / name)
    return out


def write_manifest(folder: str | Path) -> Manifest:
    """Record every file under ``folder`` in its ``manifest.json`` (written last)."""
    folder = Path(folder)
    files = {
        p.relative_to(folder).as_posix(): (p.stat().st_size, file_digest(p))
        for p in _listed(folder)
    }
    write_json(
        folder / MANIFEST_FILE,
        {"version": MANIFEST_VERSION, "files": {k: list(v) for k, v in files.items()}},
    )
    return Manifest(files)


def read_manifest(folder: str | Path) -> Manifest:
    path = Path(folder) / MANIFEST_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        files = {str(k): (int(v[0]), str(v[1])) for k, v in data["files"].items()}
    except FileNotFoundError:
        raise ManifestMismatch(f"{path}: missing (the write never finished)") from None
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise ManifestMismatch(f"{path}: unreadable ({type(exc).__name__})") from None
    return Manifest(files)


def check_manifest(folder: str | Path, digest_limit: int = DIGEST_LIMIT) -> Manifest:
    """The folder's manifest, once every file it lists is there with its size (and its digest,
    for files up to ``digest_limit`` bytes); else ``ManifestMismatch`` naming the file."""
    folder = Path(folder)
    manifest = read_manifest(folder)
    for rel, (size, digest) in manifest.files.items():
        path = folder / rel
        try:
            found = path.stat().st_size
        except OSError:
            raise ManifestMismatch(f"{path}: missing (the manifest lists {size} bytes)") from None
        if found != size:
            raise ManifestMismatch(f"{path}: {found} bytes, the manifest says {size}")
        if size <= digest_limit and file_digest(path) != digest:
            raise ManifestMismatch(f"{path}: its content differs from the manifest's digest")
    return manifest
