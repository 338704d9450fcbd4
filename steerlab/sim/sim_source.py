"""The built-in simulator as a data set source (``dataset=sim``): generated once into a folder
keyed by its configuration, then read as a folder in steerlab's format."""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

from steerlab.data.camera import Crop
from steerlab.data.dataset_sources import FolderSource
from steerlab.data.problems import DatasetScan
from steerlab.data.readers.folder import CALIBRATION_FILE, FRAMES_FILE, read_sequence, sequence_dirs
from steerlab.errors import ConfigError, DataError, is_write_error, write_error
from steerlab.files import ManifestMismatch, check_manifest
from steerlab.sim.config import DEFAULT_CROP, SIM_VERSION, SimConfig
from steerlab.sim.generate import generate_dataset

log = logging.getLogger("steerlab.data")


class SimSource(FolderSource):
    """The built-in driving simulator, generated once into ``<root>/<config hash>/``.

    ``sim`` holds ``steerlab.sim.SimConfig`` fields; ``crop`` defaults to the simulator's
    ``DEFAULT_CROP`` (for its default 320x160 raw images). ``extra_train``: folders of further
    training sequences in the folder format (``<folder>/<sequence>/frames.csv``), added to the
    generated train split (DAgger's aggregated drives, ``steerlab.imitation``); they are part
    of the frame cache's key.
    """

    generator_version = SIM_VERSION
    verify_manifest_on_scan = False  # prepare() checked it, or generated the data set again

    name = "sim"

    def __init__(
        self,
        root: str | Path,
        crop: dict | Crop | None = None,
        sim: dict | None = None,
        on_bad_frame: str = "error",
        extra_train: list | tuple | None = (),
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
        identity["sim_version"] = self.generator_version  # a new generator makes new data
        blob = json.dumps(identity, sort_keys=True).encode()
        self.base = Path(root).expanduser().resolve()
        super().__init__(
            self.base / hashlib.sha256(blob).hexdigest()[:12],
            on_bad_frame,
            crop=DEFAULT_CROP if crop is None else crop,
        )

    def prepare(self) -> None:
        damaged = False
        if (self.root / "dataset.yaml").is_file():
            try:
                check_manifest(self.root)
                return
            except ManifestMismatch as why:  # damaged since, or from an older steerlab
                log.warning(
                    "the generated data set does not match its manifest (%s): generating it again",
                    why,
                )
                damaged = True
        try:
            self.base.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"root={self.base}: cannot create it ({exc})", "root") from None
        try:
            generate_dataset(self.config, self.root, progress=self.progress, overwrite=damaged)
        except (OSError, DataError) as exc:
            if (self.root / "dataset.yaml").is_file():  # a concurrent job that won
                return
            if is_write_error(exc):
                raise write_error(
                    exc,
                    self.root,
                    "the simulated data set",
                    "; make room or choose another paths.data_dir",
                ) from None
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
