"""``python -m steerlab.drive`` and training with ``closed_loop.enabled``, as a user runs them
(slow: a smoke training first); the drive command's refusals (in process, a tiny checkpoint);
the baselines kept per road set; the same report whatever ``closed_loop.workers`` is."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers.commands import one_error_line, run_command

from steerlab.display.video import mp4_frame_count

SCHEMA_KEYS = {
    "autonomy_ci95",
    "interventions_per_km_ci95",
    "km",
    "interventions",
    "interventions_per_km",
    "autonomy",
    "mean_abs_lateral_m",
    "max_abs_lateral_m",
    "collisions",
}


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path]:
    """A smoke model trained on the mixed world and driven right after training."""
    root = tmp_path_factory.mktemp("drive")
    proc = run_command(
        "train",
        root,
        "debug=smoke",
        "dataset.sim.scenario=mixed",
        "closed_loop.enabled=true",
        "logger=mlflow",
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Closed loop" in proc.stdout and "expert: overall" in proc.stdout
    (folder,) = root.glob("outputs/runs/*/checkpoints")
    assert sorted(p.name for p in folder.iterdir()) == ["best.ckpt", "last.ckpt"]
    return root, folder / "best.ckpt"  # the weights the run was tested and driven with


def _store(root: Path):
    from mlflow.tracking import MlflowClient

    return MlflowClient(f"sqlite:///{root}/outputs/mlflow.db")


@pytest.mark.slow
def test_training_with_closed_loop_logs_drive_metrics(trained):
    root, ckpt = trained
    client = _store(root)
    run = client.search_runs([client.get_experiment_by_name("train").experiment_id])[0]
    m = run.data.metrics
    for key in (
        "drive/overall/autonomy",
        "drive/rural/interventions_per_km",
        "drive/expert/overall/autonomy",
        "drive/zero/overall/interventions",
    ):
        assert key in m, sorted(m)
    assert m["drive/expert/overall/interventions"] == 0
    arts = {a.path for a in client.list_artifacts(run.info.run_id, "drive")}
    assert {"drive/report.json", "drive/drive_obstacles.mp4", "drive/episodes.csv"} <= arts


@pytest.mark.slow
def test_drive_json_report_video_and_mlflow_run(trained, tmp_path):
    root, ckpt = trained
    proc = run_command(
        "drive",
        tmp_path,
        f"ckpt={ckpt}",
        "debug=smoke",
        "closed_loop.episodes=2",  # 2 roads per scenario: an interval over roads
        "output=json",
        root=root,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1  # exactly one JSON object on stdout
    report = json.loads(lines[0])
    assert set(report["scenarios"]) == {"rural", "obstacles"}
    for block in (
        *report["scenarios"].values(),
        report["overall"],
        report["baselines"]["expert"],
        report["baselines"]["zero"],
    ):
        assert set(block) >= SCHEMA_KEYS
        for metric in ("autonomy", "interventions_per_km"):  # 95 %, bootstrapped over roads
            lo, hi = block[f"{metric}_ci95"]
            assert lo <= block[metric] <= hi
    assert report["baselines"]["expert"]["interventions"] == 0
    assert report["overall"]["km"] == pytest.approx(0.48, abs=0.02)
    out = next(root.glob("outputs/drive/*/"))
    video = out / "drive_obstacles.mp4"
    assert video.read_bytes()[4:8] == b"ftyp"
    assert mp4_frame_count(video) == 40  # closed_loop.video_max_frames in debug=smoke
    assert (out / "trajectory_obstacles.png").stat().st_size > 0
    client = _store(root)
    drive_runs = client.search_runs([client.get_experiment_by_name("drive").experiment_id])
    assert len(drive_runs) == 1
    run = drive_runs[0]
    assert run.data.tags["command"] == "drive" and run.data.tags.get("train_run_id")
    assert run.info.run_name == f"drive-{ckpt.parent.parent.name}"
    assert run.info.status == "FINISHED"
    train = client.get_run(run.data.tags["train_run_id"])
    assert train.data.tags["best_checkpoint"] == str(ckpt)
    assert run.data.tags["loss"] == train.data.tags["loss"]
    assert run.data.metrics["drive/overall/km"] == pytest.approx(report["overall"]["km"])
    lo, hi = report["scenarios"]["rural"]["autonomy_ci95"]
    assert run.data.metrics["drive/rural/autonomy_ci95_lo"] == pytest.approx(lo)
    assert run.data.metrics["drive/rural/autonomy_ci95_hi"] == pytest.approx(hi)
    assert "drive/overall/interventions_per_km_ci95_hi" in run.data.metrics


@pytest.mark.parametrize(
    "args, expected",
    [
        (["closed_loop.scenarios=[moon]"], "closed_loop.scenarios"),
        (["closed_loop.video=urban"], "closed_loop.video"),
        (["closed_loop.distance_m=0"], "closed_loop.distance_m"),
        (["closed_loop.workers=0"], "closed_loop.workers"),
        (["closed_loop.workers=abc"], "closed_loop.workers"),
    ],
)
def test_bad_drive_options_get_one_clear_message(tiny_checkpoints, cli, args, expected):
    ckpt, _ = tiny_checkpoints.get("none")
    proc = cli("drive", f"ckpt={ckpt}", "debug=smoke", "mlflow=false", *args)
    one_error_line(proc, expected)


def test_missing_checkpoint(tmp_path, cli):
    proc = cli("drive", f"ckpt={tmp_path}/none.ckpt", "mlflow=false")
    one_error_line(proc, f"ckpt={tmp_path}/none.ckpt")


# --------------------------------------------------------------------------- baselines kept
def _drive(tiny_checkpoints, out: Path, cache: Path | None, **options) -> tuple[dict, str]:
    """A short drive of a tiny checkpoint (2 roads of 40 m per scenario): the printed report
    and ``episodes.csv``."""
    from steerlab.evaluation.drive_options import ClosedLoopOptions
    from steerlab.evaluation.drive_report import REPORT_KEYS
    from steerlab.evaluation.driving import run_closed_loop
    from steerlab.runs.checkpoints import load_steering_checkpoint

    net, contract = load_steering_checkpoint(tiny_checkpoints.get("none")[0])
    given = {
        "scenarios": ("rural", "obstacles"),
        "episodes": 2,
        "distance_m": 40.0,
        "video": None,
        "baseline_cache": None if cache is None else str(cache),
    }
    opts = ClosedLoopOptions(**{**given, **options})
    report = run_closed_loop(net, contract, opts, out)
    return {k: report[k] for k in REPORT_KEYS}, (out / "episodes.csv").read_text()


def test_the_baselines_are_driven_once_per_road_set_and_read_back_the_same(
    tiny_checkpoints, tmp_path, monkeypatch
):
    from steerlab.evaluation import driving

    driven: list[str] = []
    real = driving.drive_episode

    def counting(world, policy, *args, **kwargs):
        driven.append(policy.name)
        return real(world, policy, *args, **kwargs)

    monkeypatch.setattr(driving, "drive_episode", counting)
    cache = tmp_path / "cache"
    first = _drive(tiny_checkpoints, tmp_path / "a", cache)
    assert sorted(driven) == sorted(["model", "expert", "zero"] * 4)
    assert len(list(cache.glob("*.json"))) == 2  # one road set per scenario
    assert not list(cache.glob("*.tmp"))  # written atomically: nothing half-written left
    driven.clear()
    second = _drive(tiny_checkpoints, tmp_path / "b", cache)
    assert driven == ["model"] * 4  # the expert and zero steering read from the cache
    # the same report and episodes, to the last bit (as text: an empty bucket is NaN)
    assert _same(second, first)
    driven.clear()
    assert _same(_drive(tiny_checkpoints, tmp_path / "c", None), first)  # as driving them
    assert len(driven) == 12
    overall = first[0]["overall"]
    for metric in ("autonomy", "interventions_per_km"):
        lo, hi = overall[f"{metric}_ci95"]
        assert lo <= overall[metric] <= hi
    driven.clear()  # another road set (3 roads) is driven, not read
    _drive(tiny_checkpoints, tmp_path / "d", cache, scenarios=["rural"], episodes=3)
    assert driven.count("expert") == 3 and len(list(cache.glob("*.json"))) == 3


# --------------------------------------------------------------------------- workers
@pytest.mark.slow  # about 30 s on 2 cores: the worker processes import torch and steerlab
def test_the_report_is_the_same_whatever_the_number_of_workers(
    tiny_checkpoints, tmp_path, monkeypatch
):
    """Two roads per scenario driven in this process and by two worker processes: the same
    report.json and episodes.csv to the byte, and the same files (the video and the plots are
    written by the worker that drives their road)."""
    from steerlab.evaluation import driving

    driven: list[str] = []
    real = driving.drive_episode

    def counting(world, policy, *args, **kwargs):
        driven.append(policy.name)
        return real(world, policy, *args, **kwargs)

    monkeypatch.setattr(driving, "drive_episode", counting)  # seen in this process only
    options = {"distance_m": 30.0, "video": "obstacles", "video_max_frames": 10}
    _drive(tiny_checkpoints, tmp_path / "one", None, workers=1, **options)
    assert len(driven) == 12  # 2 scenarios x 2 roads x 3 policies, here
    driven.clear()
    _drive(tiny_checkpoints, tmp_path / "two", None, workers=2, **options)
    assert driven == []  # every road driven by a worker
    files = [
        "drive_obstacles.mp4",
        "episodes.csv",
        "report.json",
        "trajectory_obstacles.png",
        "trajectory_rural.png",
    ]
    for folder in ("one", "two"):
        assert sorted(p.name for p in (tmp_path / folder).iterdir()) == files
    for name in ("report.json", "episodes.csv"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()


def _same(a, b) -> bool:
    """Equal reports, NaN (an empty on-policy bucket) equal to NaN."""
    return json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str)
