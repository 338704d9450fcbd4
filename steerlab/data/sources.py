"""Data set sources: where sequences come from (the ``dataset=`` config group).

A source turns its configuration into a ``DatasetScan`` (sequences by split plus the problems
its reader found) and says what identifies its data for the frame cache. Each reader-backed
source takes exactly its reader function's keyword options (so ``dataset.<option>`` is checked
against them), plus ``root`` and ``on_bad_frame``. ``SimSource`` generates the built-in
simulator's data once into a folder keyed by its configuration and reads it as a folder.
"""

from __future__ import annotations

import hashlib
import inspect
import json
from collections.abc import Callable
from pathlib import Path

from steerlab.data.camera import Crop
from steerlab.data.problems import DatasetScan, check_bad_frame_policy
from steerlab.data.readers.folder import (
    CALIBRATION_FILE,
    FRAMES_FILE,
    read_folder_dataset,
    read_sequence,
    sequence_dirs,
)
from steerlab.data.readers.livi import read_livi
from steerlab.data.readers.pandora import read_pandora
from steerlab.data.readers.udacity import read_udacity
from steerlab.data.readers.udacity_sim import read_udacity_sim
from steerlab.errors import ConfigError, DataError, check_choice, check_keys, key_scope
from steerlab.sim import generate_dataset
from steerlab.sim.config import DEFAULT_CROP, SIM_VERSION, SimConfig

#: bump when a reader's output for the same files changes (invalidates frame caches)
READER_VERSION = 2


def _crop(crop: dict | Crop | None) -> Crop:
    if crop is None:
        return Crop()
    if isinstance(crop, Crop):
        return crop
    check_keys("crop", crop, ("top", "bottom", "left", "right"))
    try:
        return Crop(**{k: (None if v is None else int(v)) for k, v in crop.items()})
    except (TypeError, ValueError):
        raise ConfigError(f"crop={crop}: values must be integers or null", "crop") from None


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
            options["crop"] = _crop(options["crop"])
        for key in ("split_ratios", "cameras"):
            if isinstance(options.get(key), list):
                options[key] = tuple(options[key])
        self._options = options

    def scan(self) -> DatasetScan:
        return type(self).reader(self.root, **self._options)

    def options(self) -> dict:
        return {k: (v.__dict__ if isinstance(v, Crop) else v) for k, v in self._options.items()}


class FolderSource(ReaderSource):
    """steerlab's folder format (see ``steerlab.data.readers.folder``)."""

    name = "folder"
    reader = staticmethod(read_folder_dataset)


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


class SimSource(FolderSource):
    """The built-in driving simulator, generated once into ``<root>/<config hash>/``.

    ``sim`` holds ``steerlab.sim.SimConfig`` fields; ``crop`` defaults to the simulator's
    ``DEFAULT_CROP`` (for its default 320x160 raw images). ``extra_train``: folders of further
    training sequences in the folder format (``<folder>/<sequence>/frames.csv``), added to the
    generated train split (DAgger's aggregated drives, ``steerlab.imitation``); they are part
    of the frame cache's key.
    """

    name = "sim"

    def __init__(
        self,
        root: str | Path,
        crop: dict | Crop | None = None,
        sim: dict | None = None,
        on_bad_frame: str = "error",
        extra_train: list | tuple | None = None,
    ) -> None:
        if extra_train is not None and not isinstance(extra_train, (list, tuple)):
            raise ConfigError(
                f"extra_train={extra_train!r}: expected a list of folders", "extra_train"
            )
        self.extra_train = [Path(str(f)).expanduser().resolve() for f in extra_train or ()]
        try:
            self.config = SimConfig.from_dict(dict(sim or {}))
        except ConfigError as exc:
            raise ConfigError(f"sim: {exc}", "sim") from None
        identity = self.config.to_dict()
        identity.pop("workers")  # how many processes generate it does not change the data
        identity["sim_version"] = SIM_VERSION  # a new generator makes new data
        blob = json.dumps(identity, sort_keys=True).encode()
        self.base = Path(root).expanduser().resolve()
        super().__init__(
            self.base / hashlib.sha256(blob).hexdigest()[:12],
            on_bad_frame,
            crop=DEFAULT_CROP if crop is None else crop,
        )

    def prepare(self) -> None:
        if (self.root / "dataset.yaml").is_file():
            return
        try:
            self.base.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"root={self.base}: cannot create it ({exc})", "root") from None
        try:
            generate_dataset(self.config, self.root, progress=self.progress)
        except (OSError, DataError):
            if not (self.root / "dataset.yaml").is_file():  # not a concurrent job that won
                raise

    def scan(self) -> DatasetScan:
        scan = super().scan()
        for folder in self.extra_train:
            if not folder.is_dir():
                raise ConfigError(f"extra_train: {folder} is not a folder", "extra_train")
            for d in sequence_dirs(folder, scan.problems, f"{folder.name}/"):
                scan.files += [d / FRAMES_FILE, d / CALIBRATION_FILE]
                name = f"extra/{folder.name}/{d.name}"
                seq = read_sequence(d, "train", name, self._options["crop"], scan.problems)
                if seq is not None:
                    scan.splits["train"].append(seq)
        return scan

    def options(self) -> dict:
        extra = {"extra_train": [str(f) for f in self.extra_train]} if self.extra_train else {}
        return {**super().options(), **extra}


#: ``dataset.name`` -> source class
SOURCES: dict[str, type[DatasetSource]] = {
    "sim": SimSource,
    "folder": FolderSource,
    "livi": LiviSource,
    "pandora": PandoraSource,
    "udacity": UdacitySource,
    "udacity_sim": UdacitySimSource,
}


def source_from_config(dataset: dict) -> DatasetSource:
    """The source a ``dataset:`` config block describes (its ``name`` picks the reader;
    ``progress`` switches progress bars). A ``ConfigError`` names the entry of ``dataset``
    (``dataset.root``, ``dataset.sim: ...``; a reader's unknown options: ``dataset=NAME``)."""
    params = dict(dataset)
    name = params.pop("name", None)
    progress = bool(params.pop("progress", True))
    with key_scope({"": "dataset", "options": f"dataset={name}"}):
        check_choice("name", name, SOURCES)
        try:
            source = SOURCES[name](**params)
        except TypeError as exc:
            raise ConfigError(f"dataset={name}: {exc}") from None
    source.progress = progress
    return source
