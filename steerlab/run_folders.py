"""The run folder of a command, checked before Hydra creates it.

Hydra makes ``hydra.run.dir`` (``<paths.outputs_dir>/runs/<date_time>``, or a sweep's
``hydra.sweep.dir``) before any steerlab code runs, and a folder it cannot make ends in a
traceback. ``CheckRunFolder`` (a Hydra callback in ``conf/hydra/default.yaml``, so in every
command that writes a run folder: train, drive, export, predict) makes it first and turns a
failure (a file in the way, a read-only or full disk, no permission) into one
``steerlab: error:`` line naming the folder and the options that place it, exit code 2.

Run folders are named to the second, so two runs started in the same second (a shell loop of
``... &``) would share one and overwrite each other's checkpoints. A single run therefore
claims its folder atomically (``mkdir`` that fails if it exists) and, if another run holds it,
takes ``<name>_2``, ``<name>_3``, ... A folder given explicitly (``hydra.run.dir=...``, as
Lightning does for the processes of a DDP run) is used as it is.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from steerlab.errors import WRITE_ERRNOS


def check_run_folder(folder: str | Path, option: str, outputs_dir: str | None = None) -> str | None:
    """Make ``folder`` (and its parents); the error message if that fails, else None."""
    folder = Path(folder).expanduser()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".steerlab-write-check"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        reason = WRITE_ERRNOS.get(exc.errno, exc.strerror or str(exc))
        where = f" (under paths.outputs_dir={outputs_dir})" if outputs_dir else ""
        return (
            f"{option}={folder}{where}: cannot write the run folder: {reason} "
            f"({exc.strerror or exc}); set paths.root_dir (or $STEERLAB_ROOT) to a writable folder"
        )
    return None


class CheckRunFolder(Callback):
    """Hydra callback: make the run (or sweep) folder before Hydra does; exit 2 with one message
    if it cannot be written."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._check(config, "hydra.run.dir")
        overrides = OmegaConf.select(config, "hydra.overrides.hydra", default=[]) or []
        explicit = any(str(o).startswith("hydra.run.dir=") for o in overrides)
        if not explicit and "LOCAL_RANK" not in os.environ:
            self._claim(config, "hydra.run.dir")

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._check(config, "hydra.sweep.dir")

    @staticmethod
    def _claim(config: DictConfig, key: str) -> None:
        """Make this run's folder new: if another run already made it, use the next free
        ``<name>_N``; the config then names that folder."""
        base = Path(str(OmegaConf.select(config, key)))
        if str(base) in ("", "."):
            return
        marker = ".steerlab-run"
        for n in range(1, 1000):
            folder = base if n == 1 else base.with_name(f"{base.name}_{n}")
            folder.mkdir(parents=True, exist_ok=True)
            try:
                (folder / marker).open("x").close()  # atomic: one process wins each name
            except FileExistsError:
                continue
            if folder != base:
                with read_write(config.hydra), open_dict(config.hydra):
                    OmegaConf.update(config, key, str(folder))
            return

    def _check(self, config: DictConfig, key: str) -> None:
        folder = OmegaConf.select(config, key)
        if folder is None or str(folder) in ("", "."):
            return
        outputs = OmegaConf.select(config, "paths.outputs_dir", default=None)
        message = check_run_folder(folder, key, outputs)
        if message:
            print(f"steerlab: error: {message}", file=sys.stderr)
            sys.exit(2)
