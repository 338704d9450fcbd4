"""The run folder of a command, checked before Hydra creates it.

Hydra makes ``hydra.run.dir`` (``<paths.outputs_dir>/runs/<date_time>``, or a sweep's
``hydra.sweep.dir``) before any steerlab code runs, and a folder it cannot make ends in a
traceback. ``steerlab.cli.hydra_callbacks.CheckRunFolder`` (a Hydra callback in
``conf/hydra/default.yaml``, so in every command that writes a run folder: train, drive,
export, predict) makes it first with the functions here and turns a
failure (a file in the way, a read-only or full disk, no permission) into one
``steerlab: error:`` line naming the folder and the options that place it, exit code 2.

Run folders are named to the second, so two runs started in the same second (a shell loop of
``... &``) would share one and overwrite each other's checkpoints. A single run therefore
claims its folder atomically (``mkdir`` that fails if it exists) and, if another run holds it,
takes ``<name>_2``, ``<name>_3``, ... A folder given explicitly (``hydra.run.dir=...``, as
Lightning does for the processes of a DDP run) is used as it is.
"""

from __future__ import annotations

from pathlib import Path

from steerlab.errors import describe_os_error


def check_run_folder(folder: str | Path, option: str, outputs_dir: str | None = None) -> str | None:
    """Make ``folder`` (and its parents) and write in it; the error message if that fails,
    else None."""
    try:
        _write_marker(Path(folder).expanduser(), ".steerlab-write-check", exclusive=False).unlink()
    except OSError as exc:
        return run_folder_message(folder, option, outputs_dir, exc)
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


def run_folder_message(folder, option: str, outputs_dir: str | None, exc: OSError) -> str:
    where = f" (under paths.outputs_dir={outputs_dir})" if outputs_dir else ""
    return (
        f"{option}={folder}{where}: cannot write the run folder: {describe_os_error(exc)}; "
        "set paths.root_dir (or $STEERLAB_ROOT) to a writable folder"
    )
