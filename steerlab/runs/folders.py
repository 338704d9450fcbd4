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

from steerlab.errors import describe_os_error


def check_run_folder(folder: str | Path, option: str, outputs_dir: str | None = None) -> str | None:
    """Make ``folder`` (and its parents) and write in it; the error message if that fails,
    else None."""
    try:
        _write_marker(Path(folder).expanduser(), ".steerlab-write-check", exclusive=False).unlink()
    except OSError as exc:
        return _message(folder, option, outputs_dir, exc)
    return None


def claim_run_folder(base: Path) -> Path:
    """``base``, or the first ``<name>_N`` (N = 2, 3, ...) that no other run holds: a run
    holds a folder by creating its ``.steerlab-run`` marker, which only one process can."""
    for n in range(1, 1000):
        folder = base if n == 1 else base.with_name(f"{base.name}_{n}")
        try:
            _write_marker(folder, ".steerlab-run")
        except FileExistsError:
            continue
        return folder
    raise FileExistsError(f"{base}: 999 runs hold this folder name")


def _write_marker(folder: Path, name: str, exclusive: bool = True) -> Path:
    """Make ``folder`` and an empty file ``name`` in it; ``exclusive``: FileExistsError if
    another process made that file first."""
    folder.mkdir(parents=True, exist_ok=True)
    marker = folder / name
    marker.open("x" if exclusive else "w").close()
    return marker


def _message(folder, option: str, outputs_dir: str | None, exc: OSError) -> str:
    where = f" (under paths.outputs_dir={outputs_dir})" if outputs_dir else ""
    return (
        f"{option}={folder}{where}: cannot write the run folder: {describe_os_error(exc)}; "
        "set paths.root_dir (or $STEERLAB_ROOT) to a writable folder"
    )


class CheckRunFolder(Callback):
    """Hydra callback: make the run (or sweep) folder before Hydra does; exit 2 with one message
    if it cannot be written."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        overrides = OmegaConf.select(config, "hydra.overrides.hydra", default=[]) or []
        explicit = any(str(o).startswith("hydra.run.dir=") for o in overrides)
        if explicit or "LOCAL_RANK" in os.environ:  # a DDP process: its parent's folder
            self._check(config, "hydra.run.dir")
        else:
            self._claim(config, "hydra.run.dir")

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._check(config, "hydra.sweep.dir")

    @staticmethod
    def _claim(config: DictConfig, key: str) -> None:
        """Make this run's folder new (``claim_run_folder``); the config then names it."""
        base = _folder(config, key)
        if base is None:
            return
        try:
            folder = claim_run_folder(base)
        except OSError as exc:
            _exit(_message(base, key, _outputs(config), exc))
        if folder != base:
            with read_write(config.hydra), open_dict(config.hydra):
                OmegaConf.update(config, key, str(folder))

    @staticmethod
    def _check(config: DictConfig, key: str) -> None:
        folder = _folder(config, key)
        message = None if folder is None else check_run_folder(folder, key, _outputs(config))
        if message:
            _exit(message)


def _folder(config: DictConfig, key: str) -> Path | None:
    folder = OmegaConf.select(config, key)
    return None if folder is None or str(folder) in ("", ".") else Path(str(folder))


def _outputs(config: DictConfig) -> str | None:
    return OmegaConf.select(config, "paths.outputs_dir", default=None)


def _exit(message: str) -> None:
    print(f"steerlab: error: {message}", file=sys.stderr)
    sys.exit(2)
