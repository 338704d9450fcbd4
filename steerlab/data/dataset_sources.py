"""Data set sources: where sequences come from (the ``dataset=`` config group).

A source turns its configuration into a ``DatasetScan`` (sequences by split plus the problems
its reader found) and says what identifies its data for the frame cache. Each reader-backed
source takes exactly its reader function's keyword options (so ``dataset.<option>`` is checked
against them), plus ``root`` and ``on_bad_frame``. The simulator's source is
``steerlab.sim.sim_source.SimSource``; the catalog of sources by ``dataset.name`` is
``steerlab.catalog.datasets``.
"""

from __future__ import annotations

import hashlib
import inspect
from collections.abc import Callable
from pathlib import Path

from steerlab.data.camera import Crop
from steerlab.data.frame_contract import parse_crop
from steerlab.data.problems import DatasetScan, check_bad_frame_policy
from steerlab.data.readers.folder import (
    read_folder_dataset,
)
from steerlab.data.readers.livi import read_livi
from steerlab.data.readers.pandora import read_pandora
from steerlab.data.readers.udacity import read_udacity
from steerlab.data.readers.udacity_sim import read_udacity_sim
from steerlab.errors import ConfigError, DataError, check_keys
from steerlab.files import MANIFEST_FILE, ManifestMismatch, check_manifest

#: bump when a reader's output for the same files changes (invalidates frame caches)
READER_VERSION = 2


def fingerprint(scan: DatasetScan) -> str:
    """Hash of (path, size, mtime) of every label/calibration file and image of the scan."""
    h = hashlib.sha256()
    for path in [*scan.files, *(p for s in scan.sequences for p in s.image_paths)]:
        try:
            st = Path(path).stat()
            h.update(f"{path}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
        except OSError:
            h.update(f"{path}\0missing\n".encode())
    return h.hexdigest()


class DatasetSource:
    """Base class: ``prepare()`` (may write), ``scan()``, ``identity(scan)`` (the cache key)."""

    name = "dataset"
    progress = True  # show progress bars while generating / caching
    #: the version of the generator of a data set steerlab generates (None: read from disk); a
    #: new version makes other data from the same config (``runs.fingerprints``)
    generator_version: int | None = None

    def __init__(self, root: str | Path | None, on_bad_frame: str = "error") -> None:
        if root is None or str(root) in ("", "???"):
            raise ConfigError(f"root is not set: the {self.name} data set needs root=PATH", "root")
        self.root = Path(root).expanduser().resolve()
        check_bad_frame_policy(on_bad_frame)
        self.on_bad_frame = on_bad_frame

    def prepare(self) -> None:
        """Make the data exist (no-op for data that is already on disk)."""

    def scan(self) -> DatasetScan:
        raise NotImplementedError

    def options(self) -> dict:
        """What besides the files decides the frames (crop, splits, camera choices)."""
        return {}

    def assumed_intrinsics(self) -> str | None:
        """Why this source's camera model is an assumption rather than a calibration (None:
        its sequences carry their calibrations): ``camera=canonical`` refuses such a source."""
        return None

    def identity(self, scan: DatasetScan) -> dict:
        return {
            "reader": self.name,
            "reader_version": READER_VERSION,
            "root": str(self.root),
            "options": self.options(),
            "files": fingerprint(scan),
        }


class ReaderSource(DatasetSource):
    """A source backed by a reader function ``reader(root, **options) -> DatasetScan``."""

    reader: Callable[..., DatasetScan]

    def __init__(self, root: str | Path | None, on_bad_frame: str = "error", **options) -> None:
        super().__init__(root, on_bad_frame)
        valid = [p for p in inspect.signature(type(self).reader).parameters if p != "root"]
        check_keys("options", options, ["root", "on_bad_frame", *valid])
        if "crop" in options:
            options["crop"] = parse_crop(options["crop"]) or Crop()
        for key in ("split_ratios", "cameras"):
            if isinstance(options.get(key), list):
                options[key] = tuple(options[key])
        self._options = options

    def scan(self) -> DatasetScan:
        return type(self).reader(self.root, **self._options)

    def options(self) -> dict:
        return {k: (v.__dict__ if isinstance(v, Crop) else v) for k, v in self._options.items()}

    def assumed_intrinsics(self) -> str | None:
        """A reader with an ``hfov_deg`` assumption and no ``calibration`` file given."""
        parameters = inspect.signature(type(self).reader).parameters
        if "hfov_deg" not in parameters or self._options.get("calibration"):
            return None
        hfov = self._options.get("hfov_deg", parameters["hfov_deg"].default)
        return (
            f"dataset={self.name} ships no calibration: its intrinsics are the "
            f"{hfov:g}-degree field-of-view assumption (dataset.hfov_deg)"
        )


class FolderSource(ReaderSource):
    """steerlab's folder format (see ``steerlab.data.readers.folder``). A folder steerlab wrote
    (``steerlab.sim.generate_dataset``) has a ``manifest.json``: it is checked first, and a
    file changed since is named in one line (the user's data is never rewritten)."""

    name = "folder"
    reader = staticmethod(read_folder_dataset)

    #: whether ``scan`` checks the manifest (a source that checked it while preparing does not)
    verify_manifest_on_scan = True

    def scan(self) -> DatasetScan:
        root_manifest = self.root is not None and (Path(self.root) / MANIFEST_FILE).is_file()
        if self.verify_manifest_on_scan and root_manifest:
            try:
                check_manifest(self.root)
            except ManifestMismatch as why:
                raise DataError(
                    f"dataset.root={self.root}: the data set changed since steerlab wrote it "
                    f"({why}); write it again, or delete its {MANIFEST_FILE} to use it as it is"
                ) from None
        return super().scan()


class LiviSource(ReaderSource):
    """LiVi-Set prepared data (see ``steerlab.data.readers.livi``)."""

    name = "livi"
    reader = staticmethod(read_livi)


class PandoraSource(ReaderSource):
    """PandoraDriving (see ``steerlab.data.readers.pandora``)."""

    name = "pandora"
    reader = staticmethod(read_pandora)


class UdacitySource(ReaderSource):
    """Udacity challenge 2 exports (see ``steerlab.data.readers.udacity``)."""

    name = "udacity"
    reader = staticmethod(read_udacity)


class UdacitySimSource(ReaderSource):
    """Udacity simulator recordings (see ``steerlab.data.readers.udacity_sim``)."""

    name = "udacity_sim"
    reader = staticmethod(read_udacity_sim)
