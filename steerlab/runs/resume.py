"""Resuming a killed training run: where it was, from which checkpoint, into which MLflow run.

Every training run writes ``run_state.json`` into its output folder when it starts: a
fingerprint of its resolved configuration (everything but ``resume`` and the run folder
itself), its MLflow run id and store, and its status (``running`` until the run ends,
then ``finished`` or ``failed``). A run killed by SIGKILL, an out-of-memory killer or a lost
node stays ``running``.

``resume=true`` on the same command finds the newest run folder with the same fingerprint
under ``paths.outputs_dir`` (single runs and sweep jobs); if it is unfinished, the run
continues there: Lightning restores the model, the optimiser, the learning-rate schedule, the
loops and the callbacks from ``checkpoints/last.ckpt`` (the last finished epoch, written at the
end of every epoch; never the best one, ``checkpoints/best.ckpt``),
the random number generators are restored from the same checkpoint (``RNGState``), and the
metrics go on into the same MLflow run. ``resume=PATH`` names the run folder (or a checkpoint in it)
instead; its configuration must still be this command's. A resumed run redoes the epoch
that was interrupted, and with ``trainer.deterministic=true`` ends at the metrics an
uninterrupted run would have.
"""

from __future__ import annotations

import json
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch

from steerlab.errors import ConfigError
from steerlab.files import write_text
from steerlab.runs.checkpoints import read_checkpoint_file
from steerlab.runs.contract import LAST_CHECKPOINT
from steerlab.runs.fingerprints import fingerprint_hash

RUN_STATE = "run_state.json"


@dataclass(frozen=True)
class ResumePoint:
    """Where a resumed run continues: its folder, its checkpoint, its MLflow run."""

    output_dir: Path
    checkpoint: Path
    mlflow_run_id: str | None


def read_run_state(folder: Path) -> dict | None:
    try:
        return json.loads((Path(folder) / RUN_STATE).read_text())
    except (OSError, ValueError):
        return None


def write_run_state(folder: Path, **fields: Any) -> None:
    """Update ``run_state.json`` in ``folder`` (whole or not at all: ``steerlab.files``)."""
    folder = Path(folder)
    state = read_run_state(folder) or {}
    state.update(fields)
    text = json.dumps(state, indent=2, sort_keys=True, default=str) + "\n"
    write_text(folder / RUN_STATE, text, "the run state")


def start_run_state(
    folder: Path,
    fingerprint: dict,
    mlflow_run_id: str | None,
    tracking_uri: str | None,
    resumed: bool,
) -> None:
    """Mark the run in ``folder`` running: its fingerprint (hash and config), its MLflow run,
    and how often it has been resumed (one more when ``resumed``)."""
    count = int((read_run_state(folder) or {}).get("resumed", 0)) + bool(resumed)
    write_run_state(
        folder,
        status="running",
        fingerprint=fingerprint_hash(fingerprint),
        config=fingerprint,
        mlflow_run_id=mlflow_run_id,
        tracking_uri=tracking_uri,
        resumed=count,
    )


def _run_folders(outputs_dir: Path) -> list[Path]:
    found = [p.parent for p in Path(outputs_dir).glob(f"runs/*/{RUN_STATE}")]
    found += [p.parent for p in Path(outputs_dir).glob(f"multiruns/*/*/{RUN_STATE}")]
    return sorted(found, key=lambda p: (p / RUN_STATE).stat().st_mtime, reverse=True)


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b)):
            key = f"{prefix}.{k}" if prefix else str(k)
            if k not in a or k not in b:
                out.append(f"{key} (only in {'the run' if k in b else 'this command'})")
            else:
                out += _differences(a[k], b[k], key)
        return out
    return [] if a == b else [f"{prefix}: {a!r} here, {b!r} in the run"]


class RunAlreadyFinished(Exception):
    """``resume=true`` in a sweep: this job's configuration already finished (in ``folder``)."""

    def __init__(self, folder: Path):
        super().__init__(f"already finished in {folder}")
        self.folder = folder


def find_resume_point(
    resume: Any, outputs_dir: Path, fingerprint: dict, sweep: bool = False
) -> ResumePoint | None:
    """The run ``resume`` (``true`` / ``false`` / a run folder / a checkpoint path) continues,
    or None for a fresh run. Raises ``ConfigError`` naming what is wrong.

    ``resume=true`` looks at the newest run folder of this configuration: unfinished with a
    checkpoint, it is resumed; finished, or killed before its first checkpoint, there is
    nothing to resume. In a sweep (``sweep=True``) that is not an error: a finished job is
    skipped (``RunAlreadyFinished``) and a job with nothing to resume starts afresh, so
    rerunning an interrupted sweep with ``resume=true`` completes it."""
    if resume in (None, False, "false", "False"):
        return None
    digest = fingerprint_hash(fingerprint)
    if resume in (True, "true", "True"):
        folders = _run_folders(outputs_dir)
        mine = [f for f in folders if (read_run_state(f) or {}).get("fingerprint") == digest]
        if mine and (read_run_state(mine[0]) or {}).get("status") == "finished":
            if sweep:
                raise RunAlreadyFinished(mine[0])
            raise ConfigError(
                f"resume=true: the newest run of this configuration, in {mine[0]}, has "
                "finished; nothing to resume (drop resume=true to train it again)"
            )
        if mine and (mine[0] / LAST_CHECKPOINT).is_file():
            return _point(mine[0])
        if sweep:
            return None
        why = (
            f"the newest, in {mine[0]}, was stopped before its first checkpoint"
            if mine
            else "none with this configuration"
        )
        raise ConfigError(
            f"resume=true: no unfinished run of this configuration under {outputs_dir} "
            f"({len(folders)} run folders looked at; {why}); rerun without resume=true, or "
            "give a run folder as resume=PATH"
        )
    path = Path(str(resume)).expanduser().resolve()
    folder = path.parent.parent if path.suffix == ".ckpt" else path
    if not (folder / RUN_STATE).is_file():
        raise ConfigError(
            f"resume={resume}: not a steerlab training run folder (no {RUN_STATE} in {folder})"
        )
    state = read_run_state(folder) or {}
    if state.get("fingerprint") != digest:
        diffs = _differences(fingerprint, state.get("config") or {})
        shown = "; ".join(diffs[:5]) + (f"; and {len(diffs) - 5} more" if len(diffs) > 5 else "")
        raise ConfigError(
            f"resume={resume}: that run was trained with another configuration ({shown}); "
            f"rerun its own command (its overrides are in {folder / '.hydra' / 'overrides.yaml'})"
        )
    if state.get("status") == "finished":
        raise ConfigError(f"resume={resume}: that run has finished; nothing to resume")
    ckpt = path if path.suffix == ".ckpt" else folder / LAST_CHECKPOINT
    if not ckpt.is_file():
        raise ConfigError(
            f"resume={resume}: no checkpoint {ckpt} (the run ended before its first epoch did)"
        )
    return _point(folder, ckpt)


def _point(folder: Path, ckpt: Path | None = None) -> ResumePoint:
    state = read_run_state(folder) or {}
    ckpt = ckpt or folder / LAST_CHECKPOINT
    content = read_checkpoint_file(ckpt, option="resume")  # truncated, foreign, code: one line
    if not isinstance(content, dict) or not {"state_dict", "loops"} <= set(content):
        raise ConfigError(
            f"resume={ckpt}: not a Lightning training checkpoint (no state_dict and loops), so "
            "training cannot continue from it; rerun without resume=true"
        )
    return ResumePoint(output_dir=folder, checkpoint=ckpt, mlflow_run_id=state.get("mlflow_run_id"))


class RNGState(L.Callback):
    """Saves the random generators (Python, NumPy, torch CPU and CUDA) in every checkpoint and
    restores them on resume, so a resumed run draws the same clips, jitter and dropout as an
    uninterrupted one. Stored as tensors and plain numbers (loadable with ``weights_only``)."""

    def state_dict(self) -> dict[str, Any]:
        version, py_state, gauss = random.getstate()
        kind, keys, pos, has_gauss, cached = np.random.get_state()
        state = {
            "python": {"version": version, "state": torch.tensor(py_state, dtype=torch.int64)},
            "python_gauss": gauss,
            "numpy": {
                "keys": torch.from_numpy(np.asarray(keys, dtype=np.int64)),
                "pos": int(pos),
                "has_gauss": int(has_gauss),
                "cached": float(cached),
            },
            "torch": torch.get_rng_state(),
        }
        if torch.cuda.is_available() and torch.cuda.is_initialized():
            state["cuda"] = torch.cuda.get_rng_state_all()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        py = state["python"]
        random.setstate((py["version"], tuple(int(x) for x in py["state"]), state["python_gauss"]))
        n = state["numpy"]
        np.random.set_state(
            ("MT19937", n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["cached"])
        )
        torch.set_rng_state(state["torch"])
        if "cuda" in state and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda"])
