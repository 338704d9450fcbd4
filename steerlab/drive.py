"""``python -m steerlab.drive ckpt=PATH``: let a trained model steer the simulator.

Drives ``closed_loop.episodes`` held-out roads of each scenario in ``closed_loop.scenarios``
for ``closed_loop.distance_m`` each (``steerlab.evaluation.closed_loop``: streaming LSTM,
interventions, metrics), and the expert and zero steering on the same roads. Writes into the
run folder ``report.json``, ``episodes.csv`` (one row per episode and policy),
``drive_<scenario>.mp4`` (camera view with predicted vs expert steering and the interventions) and
``trajectory_<scenario>.png`` (top-down), and logs them with the metrics
(``drive/<scenario>/<metric>``, ``drive/overall/<metric>``, ``drive/expert/...``,
``drive/zero/...``) to an MLflow run. ``output=json`` prints the report as one JSON object::

    {"scenarios": {name: {"km", "interventions", "interventions_per_km", "autonomy",
                          "mean_abs_lateral_m", "max_abs_lateral_m", "collisions", ...}},
     "overall": {...}, "baselines": {"expert": {...}, "zero": {...}},
     "baseline_scenarios": {"expert": {name: {...}}, "zero": {name: {...}}}}
"""

from __future__ import annotations

import contextlib
import csv
import json
import logging
import math
import sys
import time
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from steerlab.cli.conf_dir import CONF_DIR
from steerlab.errors import ConfigError, check_choice, exit_on_user_error
from steerlab.evaluation.closed_loop import (
    METRIC_KEYS,
    EpisodeResult,
    ExpertPolicy,
    InterventionRule,
    ModelPolicy,
    ZeroPolicy,
    drive_episode,
    drive_seed,
    drive_world,
    summarise,
)
from steerlab.sim.config import SimConfig
from steerlab.sim.scenario import SCENARIOS

OUTPUTS = ("text", "json")
log = logging.getLogger("steerlab.drive")


def drive_config(preprocess: dict, overrides: dict | None = None) -> SimConfig:
    """The simulator config to drive in: the training data's (if it was the simulator), with
    ``overrides`` (``closed_loop.sim``) on top."""
    base = dict(preprocess.get("sim") or {})
    base.update(overrides or {})
    base["workers"] = 1
    try:
        return SimConfig.from_dict(base)
    except ConfigError as e:
        raise ConfigError(f"closed_loop.sim: {e}") from None


def drive_crop(preprocess: dict, config: SimConfig) -> dict:
    """The raw-image crop: the training crop for simulator-trained models, else the simulator's
    recommended crop."""
    from steerlab.sim.generate import recommended_crop

    if preprocess.get("dataset") == "sim" and preprocess.get("crop"):
        return dict(preprocess["crop"])
    return recommended_crop(config)


def run_closed_loop(net, preprocess: dict, cl: dict, out_dir: Path, name: str = "model") -> dict:
    """Drive ``net`` as configured by ``cl`` (the ``closed_loop`` config node); write the
    artifacts into ``out_dir``; return the report (module docstring) with ``artifacts``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenarios = list(cl.get("scenarios") or [])
    if not scenarios:
        raise ConfigError("closed_loop.scenarios is empty; valid: " + ", ".join(SCENARIOS))
    for sc in scenarios:
        check_choice("closed_loop.scenarios", sc, tuple(SCENARIOS))
    episodes = int(cl.get("episodes", 1))
    distance = float(cl.get("distance_m", 500.0))
    if episodes < 1 or not distance > 0:
        raise ConfigError(
            f"closed_loop.episodes={episodes} must be >= 1 and closed_loop.distance_m={distance} "
            "> 0 (metres)"
        )
    video_sc = cl.get("video")
    if video_sc is not None:
        check_choice("closed_loop.video", video_sc, tuple(scenarios))
    rule = InterventionRule(
        float(cl.get("max_path_error_m", 1.0)), float(cl.get("takeover_s", 3.0))
    )
    base = drive_config(preprocess, cl.get("sim"))
    pre = {**preprocess, "crop": drive_crop(preprocess, base)}
    model = ModelPolicy(
        net, pre, name=name, device=str(cl.get("device", "cpu")), context=cl.get("context")
    )
    policies = [model]
    if cl.get("baselines", True):
        policies += [ExpertPolicy(), ZeroPolicy()]
    results: dict[str, dict[str, list[EpisodeResult]]] = {p.name: {} for p in policies}
    artifacts: list[Path] = []
    t0 = time.perf_counter()
    frames = 0
    for sc in scenarios:
        config = SimConfig.from_dict({**base.to_dict(), "scenario": sc})
        for ep in range(episodes):
            seed = drive_seed(int(cl.get("seed", 0)), sc, ep)
            on_road: dict[str, EpisodeResult] = {}
            for policy in policies:
                world = drive_world(config, seed, distance)
                video = None
                if policy is model and sc == video_sc and ep == 0:
                    video = _open_video(out_dir / f"drive_{sc}.mp4", world)
                limit = int(cl.get("video_max_frames", 600))

                def on_frame(i, image, info, video=video, limit=limit):
                    if video is not None and i < limit:
                        video.add(image, info)

                res = drive_episode(
                    world, policy, distance, rule, on_frame=on_frame if video else None
                )
                if video is not None:
                    artifacts.append(video.close())
                frames += res.time_s.size if policy is model else 0
                results[policy.name].setdefault(sc, []).append(res)
                on_road[policy.name] = res
            if ep == 0:
                from steerlab.evaluation.plots import plot_trajectory

                path = plot_trajectory(
                    world,
                    on_road,
                    out_dir / f"trajectory_{sc}.png",
                    title=f"{sc}: episode 0 (x: lane departure, o: collision)",
                )
                artifacts.append(path)
            log.info(
                "%s episode %d: %s",
                sc,
                ep,
                ", ".join(f"{p}: {len(r.events)} interventions" for p, r in on_road.items()),
            )
    elapsed = time.perf_counter() - t0
    report = {
        "scenarios": {sc: summarise(results[model.name][sc]) for sc in scenarios},
        "overall": summarise([r for sc in scenarios for r in results[model.name][sc]]),
        "baselines": {
            p.name: summarise([r for sc in scenarios for r in results[p.name][sc]])
            for p in policies[1:]
        },
        "baseline_scenarios": {
            p.name: {sc: summarise(results[p.name][sc]) for sc in scenarios} for p in policies[1:]
        },
    }
    report_path = out_dir / "report.json"
    report_path.write_text(json.dumps(_json_ready(report), indent=2, allow_nan=False) + "\n")
    artifacts.append(report_path)
    artifacts.append(_episodes_csv(results, out_dir / "episodes.csv"))
    report["artifacts"] = [str(p) for p in artifacts]
    report["model_frames_per_s"] = frames / elapsed if elapsed > 0 else float("nan")
    return report


def _open_video(path: Path, world):
    from steerlab.evaluation.video import DriveVideo

    w, h = world.renderer.size
    return DriveVideo(path, world.config.fps, w, h)


def _episodes_csv(results: dict, path: Path) -> Path:
    with path.open("w", newline="") as f:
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


def _json_ready(obj):
    if isinstance(obj, dict):
        return {k: _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def drive_metrics(report: dict) -> dict[str, float]:
    """The report as flat MLflow-style metric names under ``drive/``."""
    out = {}
    for sc, m in report["scenarios"].items():
        out.update({f"drive/{sc}/{k}": v for k, v in m.items()})
    out.update({f"drive/overall/{k}": v for k, v in report["overall"].items()})
    for p, m in report["baselines"].items():
        out.update({f"drive/{p}/overall/{k}": v for k, v in m.items()})
    for p, by_sc in report["baseline_scenarios"].items():
        for sc, m in by_sc.items():
            out.update({f"drive/{p}/{sc}/{k}": v for k, v in m.items()})
    return {k: float(v) for k, v in out.items() if math.isfinite(float(v))}


def format_text(report: dict) -> str:
    """The report as a plain-text table (model, then the baselines)."""
    cols = [
        ("km", "km", "{:.2f}"),
        ("interventions", "interv.", "{:.0f}"),
        ("interventions_per_km", "/km", "{:.2f}"),
        ("autonomy", "autonomy", "{:.1%}"),
        ("mean_abs_lateral_m", "mean |lat| m", "{:.3f}"),
        ("max_abs_lateral_m", "max |lat| m", "{:.2f}"),
        ("collisions", "collisions", "{:.0f}"),
        ("whiteness_deg_s", "whiteness deg/s", "{:.1f}"),
    ]
    rows = [(f"model: {sc}", m) for sc, m in report["scenarios"].items()]
    rows.append(("model: overall", report["overall"]))
    for p, m in report["baselines"].items():
        rows.append((f"{p}: overall", m))
    head = ["policy: scenario", *(c[1] for c in cols)]
    body = [
        [name, *(("-" if not math.isfinite(m[k]) else f.format(m[k])) for k, _, f in cols)]
        for name, m in rows
    ]
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(len(head))]
    lines = [
        "  ".join(
            c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in [head, *body]
    ]
    return "\n".join(lines)


def _log_mlflow(cfg: DictConfig, report: dict, ckpt: Path, preprocess: dict) -> str | None:
    import mlflow
    from mlflow.tracking import MlflowClient

    from steerlab.runs.contract import mlflow_metric_name
    from steerlab.runs.tracking import prepare_store

    uri = cfg.paths.mlflow_uri
    prepare_store(uri, cfg.task_name, cfg.paths.mlflow_artifacts)
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name(cfg.task_name)
    tags = {
        "command": "drive",
        "checkpoint": str(ckpt),
        "dataset": str(preprocess.get("dataset")),
        **{k: str(v) for k, v in (cfg.get("tags") or {}).items()},
    }
    train = _training_run(client, ckpt)
    if train is not None:
        tags["train_run_id"] = train.info.run_id
        for k in ("loss", "fusion", "seed", "experiment", "budget"):
            if k in train.data.tags:
                tags[k] = train.data.tags[k]
    run = client.create_run(
        exp.experiment_id, tags=tags, run_name=f"drive-{ckpt.parent.parent.name}"
    )
    rid = run.info.run_id
    metrics = [
        mlflow.entities.Metric(mlflow_metric_name(k), v, int(time.time() * 1000), 0)
        for k, v in drive_metrics(report).items()
    ]
    for i in range(0, len(metrics), 500):
        client.log_batch(rid, metrics=metrics[i : i + 500])
    client.log_param(
        rid, "closed_loop", json.dumps(OmegaConf.to_container(cfg.closed_loop, resolve=True))
    )
    for path in report["artifacts"]:
        client.log_artifact(rid, path, "drive")
    client.set_terminated(rid)
    return rid


def _training_run(client, ckpt: Path):
    """The MLflow run that wrote this checkpoint (tagged with its run folder), if any."""
    folder = str(ckpt.resolve().parent.parent)
    try:
        for exp in client.search_experiments():
            runs = client.search_runs(
                [exp.experiment_id], f"tags.output_dir = '{folder}'", max_results=1
            )
            if runs:
                return runs[0]
    except Exception:  # a store without such runs: nothing to link
        return None
    return None


def drive(cfg: DictConfig) -> dict:
    from steerlab.runs.checkpoints import load_steering_checkpoint

    check_choice("output", cfg.output, OUTPUTS)
    ckpt = Path(str(cfg.ckpt)).expanduser()
    cl = OmegaConf.to_container(cfg.closed_loop, resolve=True)
    net, preprocess = load_steering_checkpoint(ckpt, device=str(cl.get("device", "cpu")))
    out_dir = Path(cfg.paths.output_dir)
    report = run_closed_loop(net, preprocess, cl, out_dir)
    if cfg.get("mlflow", True):
        rid = _log_mlflow(cfg, report, ckpt, preprocess)
        log.info("MLflow: run %s in %s", rid, cfg.paths.mlflow_uri)
    log.info("model drove %.0f frames/s (render + network)", report["model_frames_per_s"])
    log.info("run folder: %s", out_dir)
    return report


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="drive")
def hydra_main(cfg: DictConfig) -> None:
    as_json = cfg.output == "json"
    logging.basicConfig(stream=sys.stderr, level=logging.INFO, format="%(message)s")
    quiet = contextlib.redirect_stdout(sys.stderr) if as_json else contextlib.nullcontext()
    with exit_on_user_error(), quiet:
        report = drive(cfg)
    if as_json:
        keys = ("scenarios", "overall", "baselines", "baseline_scenarios")
        print(json.dumps(_json_ready({k: report[k] for k in keys}), allow_nan=False))
    else:
        print(format_text(report))


def main() -> None:
    hydra_main()


if __name__ == "__main__":
    main()
