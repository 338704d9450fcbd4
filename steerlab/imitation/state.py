"""A DAgger run's folder and its ``dagger_state.json``: which iterations are complete, so a
killed run continues from the last complete one (``resume=true``).

Layout of a DAgger run folder (``outputs/dagger/<date_time>/``)::

    dagger_state.json          fingerprint, parent MLflow run, the complete iterations
    data/iter_<i>/             iteration i's recorded drives (folder format; i >= 1)
    runs/iter_<i>/             iteration i's training run folder (checkpoints, drive/, ...)
    learning_curve.png         autonomy and interventions/km per iteration

An iteration works in ``data/iter_<i>.tmp`` and ``runs/iter_<i>.tmp`` and renames them only
when it is complete, and only then is it added to the state file (written to a temporary file
and renamed): a folder without ``.tmp`` is always a complete iteration's.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from steerlab.errors import ConfigError
from steerlab.runs.fingerprints import fingerprint_hash

STATE_FILE = "dagger_state.json"
TMP = ".tmp"


@dataclass
class Iteration:
    """One complete iteration: its data, its training run and how its model drove."""

    iteration: int
    train_frames: int  # frames of the training split it trained on (expert + aggregated)
    collected_frames: int  # frames its own drives added (0 for iteration 0)
    beta: float  # the expert's share of its drives (1 for iteration 0)
    autonomy: float  # its model on the held-out closed-loop roads (drive/overall/autonomy)
    interventions_per_km: float
    mlflow_run_id: str
    run_dir: str
    data_dir: str | None
    seconds: float
    metrics: dict[str, float] = field(default_factory=dict)  # open-loop and closed-loop

    def summary(self) -> dict[str, Any]:
        """What ``run_dagger`` returns of it: iteration, data size, how it drove, its run."""
        return {
            "iteration": self.iteration,
            "train_frames": self.train_frames,
            "autonomy": self.autonomy,
            "interventions_per_km": self.interventions_per_km,
            "mlflow_run_id": self.mlflow_run_id,
        }


@dataclass
class DaggerState:
    folder: Path
    fingerprint: str
    config: dict
    parent_run_id: str | None = None
    status: str = "running"  # running | finished
    iterations: list[Iteration] = field(default_factory=list)

    # ------------------------------------------------------------------ paths
    def data_dir(self, i: int, tmp: bool = False) -> Path:
        return self.folder / "data" / f"iter_{i}{TMP if tmp else ''}"

    def run_dir(self, i: int, tmp: bool = False) -> Path:
        return self.folder / "runs" / f"iter_{i}{TMP if tmp else ''}"

    @property
    def done(self) -> set[int]:
        return {it.iteration for it in self.iterations}

    def clear_partial(self) -> list[Path]:
        """Remove what an interrupted iteration left (its ``.tmp`` folders); what was removed."""
        gone = []
        for parent in (self.folder / "data", self.folder / "runs"):
            for d in sorted(parent.glob(f"*{TMP}")) if parent.is_dir() else []:
                shutil.rmtree(d, ignore_errors=True)
                gone.append(d)
        return gone

    # ------------------------------------------------------------------ the file
    def save(self) -> None:
        data = {
            "fingerprint": self.fingerprint,
            "config": self.config,
            "parent_run_id": self.parent_run_id,
            "status": self.status,
            "iterations": [asdict(it) for it in self.iterations],
        }
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / f".{STATE_FILE}.tmp-{os.getpid()}"
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")
        os.replace(tmp, self.folder / STATE_FILE)

    @classmethod
    def load(cls, folder: Path) -> DaggerState | None:
        try:
            data = json.loads((Path(folder) / STATE_FILE).read_text())
        except (OSError, ValueError):
            return None
        return cls(
            folder=Path(folder),
            fingerprint=data.get("fingerprint", ""),
            config=data.get("config") or {},
            parent_run_id=data.get("parent_run_id"),
            status=data.get("status", "running"),
            iterations=[Iteration(**it) for it in data.get("iterations", [])],
        )


def new_state(folder: Path, fingerprint: dict) -> DaggerState:
    return DaggerState(Path(folder), fingerprint_hash(fingerprint), fingerprint)


def find_resumable(resume: Any, dagger_dir: Path, fingerprint: dict) -> DaggerState | None:
    """The DAgger run ``resume`` continues (``true``: the newest unfinished one of this
    configuration under ``dagger_dir``; a folder: that run), or None for ``false``. A
    ``ConfigError`` says why there is nothing to resume."""
    if resume in (None, False, "false", "False"):
        return None
    digest = fingerprint_hash(fingerprint)
    if resume in (True, "true", "True"):
        folders = sorted(
            (d for d in Path(dagger_dir).glob("*") if (d / STATE_FILE).is_file()),
            key=lambda d: (d / STATE_FILE).stat().st_mtime,
            reverse=True,
        )
        mine = [s for s in map(DaggerState.load, folders) if s and s.fingerprint == digest]
        if not mine:
            raise ConfigError(
                f"resume=true: no DAgger run of this configuration under {dagger_dir} "
                f"({len(folders)} DAgger runs looked at); rerun without resume=true, or give a "
                "DAgger run folder as resume=PATH"
            )
        state = mine[0]
    else:
        folder = Path(str(resume)).expanduser().resolve()
        state = DaggerState.load(folder)
        if state is None:
            raise ConfigError(f"resume={resume}: not a DAgger run folder (no {STATE_FILE})")
        if state.fingerprint != digest:
            raise ConfigError(
                f"resume={resume}: that DAgger run has another configuration; rerun its own "
                f"command (its overrides are in {folder / '.hydra' / 'overrides.yaml'})"
            )
    if state.status == "finished":
        raise ConfigError(
            f"resume: the DAgger run in {state.folder} has finished; nothing to resume"
        )
    return state
