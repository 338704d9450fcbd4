"""Closed-loop evaluation of a trained network: drive it, and the expert and zero steering on
the same held-out roads, write the artifacts, and report (``steerlab.drive``, and
``steerlab.train`` with ``closed_loop.enabled=true``).

``run_closed_loop`` drives ``closed_loop.episodes`` held-out roads of each scenario in
``closed_loop.scenarios`` for ``closed_loop.distance_m`` each (``steerlab.evaluation
.closed_loop``: streaming LSTM, interventions, metrics) and writes into its folder
``report.json``, ``episodes.csv`` (one row per episode and policy), ``drive_<scenario>.mp4``
(camera view with predicted vs expert steering and the interventions) and
``trajectory_<scenario>.png`` (top-down). The report::

    {"scenarios": {name: {"km", "interventions", "interventions_per_km", "autonomy",
                          "mean_abs_lateral_m", "max_abs_lateral_m", "collisions", ...,
                          "autonomy_ci95": [lo, hi], "interventions_per_km_ci95": [lo, hi]}},
     "overall": {...}, "baselines": {"expert": {...}, "zero": {...}},
     "baseline_scenarios": {"expert": {name: {...}}, "zero": {name: {...}}}}

Every block has the 95 % intervals bootstrapped over its roads (``drive_intervals``). The
expert's and zero steering's drives are kept per road set (``baseline_cache``,
``closed_loop.baseline_cache``) and read back on the same roads. ``closed_loop.workers`` > 1
drives the roads (each with all its policies, its video and plot) in that many processes
(``drive_pool``); the report is the same for any number.

``drive_report.drive_metrics`` flattens it into the metric names of ``steerlab.runs.contract
.drive_metric_name`` (``drive/<scenario>/<metric>``, ``drive/overall/<metric>``,
``drive/expert/...``, ``drive/zero/...``; an interval's bounds ``<metric>_ci95_lo`` and
``_hi``, ``drive_interval_names``); ``log_drive_run`` logs them, with the artifacts, as
the MLflow run of ``steerlab.drive``.
"""

from __future__ import annotations

import csv
import functools
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

from steerlab.data.camera import Crop
from steerlab.data.frame_contract import FrameContract
from steerlab.display.plots import plot_trajectory
from steerlab.display.video import DriveVideo
from steerlab.errors import ConfigError
from steerlab.evaluation.baseline_cache import load, road_set_key, save
from steerlab.evaluation.closed_loop import (
    METRIC_KEYS,
    EpisodeResult,
    ExpertPolicy,
    ModelPolicy,
    ZeroPolicy,
    drive_episode,
    drive_seed,
    drive_world,
    summarise,
)
from steerlab.evaluation.drive_intervals import road_intervals
from steerlab.evaluation.drive_options import ClosedLoopOptions
from steerlab.evaluation.drive_pool import drive_roads
from steerlab.evaluation.drive_report import json_ready
from steerlab.files import atomic_path, write_text
from steerlab.runs.contract import (
    DRIVE_OVERALL,
)
from steerlab.sim.config import SimConfig
from steerlab.sim.generate import recommended_crop

log = logging.getLogger("steerlab.drive")


def drive_config(contract: FrameContract, overrides: dict | None = None) -> SimConfig:
    """The simulator config to drive in: the training data's (``contract.sim``, if it was the
    simulator), with ``overrides`` (``closed_loop.sim``) on top."""
    base = dict(contract.sim or {})
    base.update(overrides or {})
    base["workers"] = 1
    try:
        return SimConfig.from_dict(base)
    except ConfigError as e:
        raise ConfigError(f"closed_loop.sim: {e}") from None


def drive_contract(contract: FrameContract, config: SimConfig) -> FrameContract:
    """The frame contract for the camera of ``config`` (its frames of ``config.width`` x
    ``config.height``): the training crop for simulator-trained models, else the simulator's
    recommended crop (a ``camera=canonical`` contract has no crop: each drive's camera is
    warped). A new contract; ``contract`` itself is unchanged."""
    size = (config.width, config.height)
    try:
        if contract.dataset == "sim" or contract.canonical is not None:
            return contract.with_raw_size(size)
        return contract.with_crop(Crop(**recommended_crop(config)), size)
    except ConfigError as exc:
        raise ConfigError(
            f"closed_loop.sim: the drive's {size[0]}x{size[1]} frames: {exc}"
        ) from None


def run_closed_loop(
    net, contract: FrameContract, opts: ClosedLoopOptions, out_dir: Path, name: str = "model"
) -> dict:
    """Drive ``net`` (its frame ``contract``, the checkpoint's) as ``opts`` say (the
    ``closed_loop`` options); write the artifacts into ``out_dir``; return the report
    (module docstring) with ``artifacts``. ``closed_loop.workers`` > 1 drives the roads in
    that many processes (``drive_pool``: from a script, call this under
    ``if __name__ == "__main__":``)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    opts.check_video_driven()
    base = drive_config(contract, opts.sim)
    model = ModelPolicy(
        net,
        drive_contract(contract, base),
        name=name,
        device=str(opts.device),
        context=opts.context,
    )
    policies = [model]
    if opts.baselines:
        policies += [ExpertPolicy(), ZeroPolicy()]
    baselines = [p.name for p in policies[1:]]
    results: dict[str, dict[str, list[EpisodeResult]]] = {p.name: {} for p in policies}
    artifacts: list[Path] = []
    t0 = time.perf_counter()
    frames = 0
    roads, unkept = _roads(opts, base, baselines)
    work = functools.partial(_drive_road, opts, out_dir)
    for road, driven in zip(roads, drive_roads(work, roads, policies, opts.workers), strict=True):
        frames += driven.frames
        for p, res in driven.on_road.items():
            results[p].setdefault(road.sc, []).append(res)
        artifacts += driven.artifacts
        log.info(
            "%s episode %d: %s",
            road.sc,
            road.ep,
            ", ".join(f"{p}: {len(r.events)} interventions" for p, r in driven.on_road.items()),
        )
        key = unkept.get(road.sc)
        if key is not None and road.ep == opts.episodes - 1:  # the scenario's last road
            save(opts.baseline_cache, key, {p: results[p][road.sc] for p in baselines})
    elapsed = time.perf_counter() - t0
    report = _report(results, model.name, baselines, opts.scenarios)
    report_path = out_dir / "report.json"
    write_text(report_path, json.dumps(json_ready(report), indent=2, allow_nan=False) + "\n")
    artifacts.append(report_path)
    artifacts.append(_episodes_csv(results, out_dir / "episodes.csv"))
    report["artifacts"] = [str(p) for p in artifacts]
    report["model_frames_per_s"] = frames / elapsed if elapsed > 0 else float("nan")
    return report


@dataclass(frozen=True)
class _Road:
    """Episode ``ep`` of scenario ``sc``: its seed and config, and the baselines' episodes of
    this road when the cache has them (None: drive them)."""

    sc: str
    ep: int
    seed: int
    config: SimConfig
    kept: dict[str, EpisodeResult] | None


@dataclass(frozen=True)
class _Driven:
    """A road's drives (policy name -> episode, in the policies' order), the files written
    (the model's video, the trajectory plot) and the model's frames."""

    on_road: dict[str, EpisodeResult]
    artifacts: list[Path]
    frames: int


def _roads(opts: ClosedLoopOptions, base: SimConfig, baselines: list[str]) -> tuple[list, dict]:
    """Every road to drive, scenario by scenario (``_Road``), and the road-set key of each
    scenario whose baselines are driven and then kept (``closed_loop.baseline_cache``)."""
    roads, unkept = [], {}
    for sc in opts.scenarios:
        config = SimConfig.from_dict({**base.to_dict(), "scenario": sc})
        seeds = [drive_seed(opts.seed, sc, ep) for ep in range(opts.episodes)]
        key = road_set_key(config, seeds, opts.distance_m, opts.rule)
        kept = _kept_baselines(opts, key, baselines)
        if kept is None and opts.baseline_cache and baselines:
            unkept[sc] = key
        for ep, seed in enumerate(seeds):
            mine = None if kept is None else {p: eps[ep] for p, eps in kept.items()}
            roads.append(_Road(sc, ep, seed, config, mine))
    return roads, unkept


def _kept_baselines(opts: ClosedLoopOptions, key: dict, names: list[str]) -> dict | None:
    """The cached baseline episodes of a road set (``baseline_cache``), or None."""
    if not opts.baseline_cache or not names:
        return None
    kept = load(opts.baseline_cache, key, names)
    if kept is not None:
        log.info(
            "%s: the baselines' drives read from %s", key["sim"]["scenario"], opts.baseline_cache
        )
    return kept


def _drive_road(opts: ClosedLoopOptions, out_dir: Path, policies: list, road: _Road) -> _Driven:
    """``road`` driven by each policy (a baseline's episode read from the cache when kept),
    the model's video and the trajectory plot of episode 0 (in this process or a worker of
    ``drive_pool``)."""
    model = policies[0]
    on_road: dict[str, EpisodeResult] = {}
    artifacts: list[Path] = []
    shown = None  # the model's world: the road and scene the plot draws
    for policy in policies:
        if policy is not model and road.kept is not None:
            res = road.kept[policy.name]
        else:
            world = drive_world(road.config, road.seed, opts.distance_m)
            shown = shown or world
            res = _drive_one(
                opts, world, policy, out_dir if policy is model else None, road, artifacts
            )
        on_road[policy.name] = res
    if road.ep == 0:
        path = plot_trajectory(
            shown,
            on_road,
            out_dir / f"trajectory_{road.sc}.png",
            title=f"{road.sc}: episode 0 (x: lane departure, o: collision)",
        )
        artifacts.append(path)
    return _Driven(on_road, artifacts, int(on_road[model.name].time_s.size))


def _drive_one(
    opts: ClosedLoopOptions, world, policy, video_dir: Path | None, road: _Road, artifacts
):
    """One policy's drive of ``world``; the video of the model's first episode of the video
    scenario (``video_dir``: the model's out folder)."""
    video = None
    if video_dir is not None and road.sc == opts.video and road.ep == 0:
        video = _open_video(video_dir / f"drive_{road.sc}.mp4", world)

    def on_frame(i, image, info, video=video, limit=opts.video_max_frames):
        if video is not None and i < limit:
            video.add(image, info)

    res = drive_episode(
        world, policy, opts.distance_m, opts.rule, on_frame=on_frame if video else None
    )
    if video is not None:
        artifacts.append(video.close())
    return res


def _report(results: dict, model: str, baselines: list[str], scenarios: list[str]) -> dict:
    """The report of the module docstring from the episodes' results, each block with its
    intervals bootstrapped over roads (``drive_intervals``)."""
    summaries = {p: _summaries(results[p], scenarios) for p in (model, *baselines)}
    return {
        "scenarios": summaries[model][0],
        "overall": summaries[model][1],
        "baselines": {p: summaries[p][1] for p in baselines},
        "baseline_scenarios": {p: summaries[p][0] for p in baselines},
    }


def _summaries(by_sc: dict, scenarios: list[str]) -> tuple[dict, dict]:
    """One policy's ``summarise`` per scenario and overall, with the intervals."""
    iv = road_intervals({sc: by_sc[sc] for sc in scenarios})
    per_sc = {sc: {**summarise(by_sc[sc]), **iv[sc]} for sc in scenarios}
    overall = {**summarise([r for sc in scenarios for r in by_sc[sc]]), **iv[DRIVE_OVERALL]}
    return per_sc, overall


def _open_video(path: Path, world) -> DriveVideo:
    w, h = world.renderer.size
    return DriveVideo(path, world.config.fps, w, h)


def _episodes_csv(results: dict, path: Path) -> Path:
    with atomic_path(path, "the episodes table") as tmp, tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["policy", "scenario", "episode", "seed", *METRIC_KEYS])
        for policy, by_sc in results.items():
            for sc, eps in by_sc.items():
                for i, r in enumerate(eps):
                    m = r.metrics()
                    w.writerow([policy, sc, i, r.seed, *(_fmt(m[k]) for k in METRIC_KEYS)])
    return path


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.6g}"
