"""The expert's and zero steering's drives, kept: they depend on the roads only, so a road set
is driven by them once and read back after (``closed_loop.baseline_cache``, by default
``outputs/cache/drive_baselines``).

A road set is one scenario's episodes: the simulator config of the scenario, the drive seeds
(``closed_loop.seed`` and the episode count), ``distance_m``, the intervention rule, and a
fingerprint of the simulator's and the loop's source files (a changed simulator drives
again). Its file is ``<cache>/<sha256 of that key>.json``: the key and every episode's
per-frame record (``EpisodeResult``) of each baseline policy. JSON floats round-trip exactly,
so a read drive is the driven one. Written atomically (a temporary file renamed into place);
a file that cannot be read, or holds another key, is driven again and replaced.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import tempfile
from pathlib import Path

import numpy as np

import steerlab.sim
from steerlab.evaluation import closed_loop
from steerlab.evaluation.closed_loop import EpisodeResult, InterventionRule
from steerlab.sim.config import SimConfig

log = logging.getLogger("steerlab.drive")
#: the layout of a cache file; a new one drives again
FORMAT = 1
_ARRAYS = (
    "time_s",
    "s_m",
    "x_m",
    "y_m",
    "path_error_m",
    "command_deg",
    "expert_deg",
    "applied_deg",
)


@functools.cache
def code_fingerprint() -> str:
    """sha256 of the simulator's source files and the closed loop's (what a baseline drive
    runs)."""
    files = sorted(Path(steerlab.sim.__file__).parent.glob("*.py"))
    files.append(Path(closed_loop.__file__))
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def road_set_key(
    config: SimConfig, seeds: list[int], distance_m: float, rule: InterventionRule
) -> dict:
    """What a baseline drive of one scenario's roads depends on (module docstring)."""
    return {
        "format": FORMAT,
        "sim": config.to_dict(),
        "seeds": [int(s) for s in seeds],
        "distance_m": float(distance_m),
        "max_path_error_m": float(rule.max_path_error_m),
        "takeover_s": float(rule.takeover_s),
        "code": code_fingerprint(),
    }


def cache_path(folder: str | Path, key: dict) -> Path:
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()
    return Path(folder) / f"{digest[:32]}.json"


def episode_to_dict(r: EpisodeResult) -> dict:
    out = {"policy": r.policy, "scenario": r.scenario, "seed": int(r.seed), "dt_s": r.dt_s}
    out.update({k: getattr(r, k).tolist() for k in _ARRAYS})
    out["in_control"] = r.in_control.tolist()
    out["events"] = [[int(f), str(kind)] for f, kind in r.events]
    return out


def episode_from_dict(d: dict) -> EpisodeResult:
    return EpisodeResult(
        policy=d["policy"],
        scenario=d["scenario"],
        seed=int(d["seed"]),
        dt_s=float(d["dt_s"]),
        **{k: np.asarray(d[k], dtype=float) for k in _ARRAYS},
        in_control=np.asarray(d["in_control"], dtype=bool),
        events=[(int(f), str(kind)) for f, kind in d["events"]],
    )


def load(folder: str | Path, key: dict, policies: list[str]) -> dict[str, list] | None:
    """The cached episodes of each of ``policies`` for the road set ``key``, or None."""
    path = cache_path(folder, key)
    try:
        data = json.loads(path.read_text())
        if data["key"] != json.loads(json.dumps(key)):
            return None
        return {p: [episode_from_dict(d) for d in data["episodes"][p]] for p in policies}
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.warning("baseline cache %s unreadable (%s): driving the baselines again", path, exc)
        return None


def save(folder: str | Path, key: dict, episodes: dict[str, list[EpisodeResult]]) -> Path:
    """Write the road set's baseline ``episodes`` (policy -> episodes) atomically."""
    path = cache_path(folder, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    body = {
        "key": key,
        "episodes": {p: [episode_to_dict(r) for r in eps] for p, eps in episodes.items()},
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(body, f, allow_nan=True)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
