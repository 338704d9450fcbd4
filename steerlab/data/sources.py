"""Data set sources: where sequences come from (``dataset=`` config group).

A source turns its configuration into ``{split: [Sequence, ...]}`` and says what identifies
its data for the frame cache. ``SimSource`` generates the built-in simulator's data once into
a folder keyed by its configuration; ``FolderSource`` reads steerlab's folder format.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from steerlab.data.camera import Crop
from steerlab.data.readers.folder import dataset_fingerprint_files, read_folder_dataset
from steerlab.data.sequence import Sequence
from steerlab.errors import ConfigError, DataError, check_keys


def _crop(crop: dict | Crop | None) -> Crop:
    if crop is None:
        return Crop()
    if isinstance(crop, Crop):
        return crop
    check_keys("dataset.crop", crop, ("top", "bottom", "left", "right"))
    return Crop(**{k: (None if v is None else int(v)) for k, v in crop.items()})


class DatasetSource:
    """Base class: ``prepare()`` (may write), ``load()``, ``identity()`` (for the cache key)."""

    name = "dataset"
    progress = True  # show progress bars while generating / caching

    def prepare(self) -> None:
        """Make the data exist (no-op for data that is already on disk)."""

    def load(self) -> dict[str, list[Sequence]]:
        raise NotImplementedError

    def identity(self) -> dict:
        raise NotImplementedError


class FolderSource(DatasetSource):
    """steerlab's folder format (see ``steerlab.data.readers.folder``)."""

    name = "folder"

    def __init__(
        self,
        root: str | Path,
        crop: dict | Crop | None = None,
        split_ratios: tuple[float, float, float] = (0.7, 0.15, 0.15),
        split_seed: int = 0,
    ) -> None:
        if root is None or str(root) in ("", "???"):
            raise ConfigError("dataset.root is not set: pass dataset.root=PATH")
        self.root = Path(root).expanduser().resolve()
        self.crop = _crop(crop)
        self.split_ratios = tuple(float(r) for r in split_ratios)
        if len(self.split_ratios) != 3 or min(self.split_ratios) < 0 or sum(self.split_ratios) <= 0:
            raise ConfigError(
                f"dataset.split_ratios={list(split_ratios)} must be 3 non-negative numbers "
                "(train, val, test)"
            )
        self.split_seed = int(split_seed)

    def load(self) -> dict[str, list[Sequence]]:
        return read_folder_dataset(self.root, self.crop, self.split_ratios, self.split_seed)

    def identity(self) -> dict:
        files = dataset_fingerprint_files(self.root)
        digest = hashlib.sha256(json.dumps(files).encode()).hexdigest()
        return {
            "reader": self.name,
            "root": str(self.root),
            "files": digest,
            "crop": self.crop.__dict__,
            "split": [self.split_ratios, self.split_seed],
        }


class SimSource(FolderSource):
    """The built-in driving simulator, generated once into ``<root>/<config hash>/``.

    ``sim`` holds ``steerlab.sim.SimConfig`` fields; ``crop`` defaults to the simulator's
    ``DEFAULT_CROP`` (for its default 320x160 raw images).
    """

    name = "sim"

    def __init__(
        self,
        root: str | Path,
        crop: dict | Crop | None = None,
        sim: dict | None = None,
    ) -> None:
        from steerlab.sim.config import DEFAULT_CROP, SIM_VERSION, SimConfig

        try:
            self.config = SimConfig.from_dict(dict(sim or {}))
        except ConfigError as exc:
            raise ConfigError(f"dataset.sim: {exc}") from None
        identity = self.config.to_dict()
        identity.pop("workers")  # how many processes generate it does not change the data
        identity["sim_version"] = SIM_VERSION  # a new generator makes new data
        blob = json.dumps(identity, sort_keys=True).encode()
        self.base = Path(root).expanduser().resolve()
        super().__init__(
            self.base / hashlib.sha256(blob).hexdigest()[:12],
            DEFAULT_CROP if crop is None else crop,
        )

    def prepare(self) -> None:
        from steerlab.sim import generate_dataset

        if (self.root / "dataset.yaml").is_file():
            return
        try:
            self.base.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"dataset.root={self.base}: cannot create it ({exc})") from None
        try:
            generate_dataset(self.config, self.root, progress=self.progress)
        except (OSError, DataError):
            if not (self.root / "dataset.yaml").is_file():  # not a concurrent job that won
                raise
