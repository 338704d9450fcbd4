"""DAgger (``steerlab.imitation``, ``python -m steerlab.dagger``): the mixture drives are
recorded with the expert's labels, the recorded frames join the next iteration's training
data, the command's JSON and MLflow runs, and resumption after a kill."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from helpers.tiny_nets import sim_trained_preprocess, tiny_net
from mlflow import MlflowClient

from steerlab.errors import ConfigError
from steerlab.evaluation.closed_loop import InterventionRule, drive_seed
from steerlab.imitation import loop
from steerlab.imitation.collect import DriveSpec, _pieces, beta_at, collect_drives, dagger_seed
from steerlab.imitation.options import DaggerOptions
from steerlab.sim import SimConfig
from steerlab.sim.sim_source import SimSource
from steerlab.sim.world import SimWorld, sequence_seed


def read_frames(seq_dir: Path) -> dict[str, np.ndarray]:
    with open(seq_dir / "frames.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k != "image"}


# --------------------------------------------------------------------------- pieces
def test_beta_decays_geometrically_from_the_expert_data():
    assert [beta_at(i, 0.5) for i in (1, 2, 3)] == [0.5, 0.25, 0.125]
    assert beta_at(2, 0.0) == 0.0 and beta_at(3, 1.0) == 1.0


def test_dagger_roads_are_never_training_or_evaluation_roads():
    ours = {dagger_seed(0, i, "rural", r) for i in range(1, 4) for r in range(8)}
    assert len(ours) == 24
    others = {sequence_seed(0, s, k) for s in ("train", "val", "test") for k in range(200)}
    others |= {drive_seed(0, "rural", e) for e in range(50)}
    assert not ours & others


def test_a_drive_is_cut_at_each_intervention_and_short_pieces_are_dropped():
    assert _pieces(100, [], 16) == [(0, 100)]
    assert _pieces(100, [40, 50], 16) == [(0, 40), (50, 100)]  # 40..50: 10 frames, dropped
    assert _pieces(100, [0, 100, 60], 1) == [(0, 60), (60, 100)]


def test_options_are_checked_with_the_key_named():
    with pytest.raises(
        ConfigError, match=r"dagger.beta_decay=1.5 is not valid: expected a number in \[0, 1\]"
    ):
        DaggerOptions(beta_decay=1.5)
    with pytest.raises(ConfigError, match="dagger.init"):
        DaggerOptions(init="warm")
    with pytest.raises(ConfigError, match="dagger.scenarios"):
        DaggerOptions(scenarios=("moon",))


# --------------------------------------------------------------------------- collection
@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    """Two short DAgger drives of an untrained network (it drifts off the path) with beta 0.3."""
    out = tmp_path_factory.mktemp("dagger") / "iter_1"
    spec = DriveSpec(
        sim=SimConfig(),
        scenarios=("rural",),
        roads=2,
        distance_m=150.0,
        rule=InterventionRule(),
        min_frames=4,
    )
    stats = collect_drives(tiny_net("none"), sim_trained_preprocess(), spec, out, 1, beta=0.3)
    return spec, out, stats


def test_the_recorded_frames_are_the_models_own_drive_labelled_by_the_expert(collected):
    spec, out, stats = collected
    seqs = sorted(out.iterdir())
    assert stats["frames"] == sum(len(read_frames(d)["frame"]) for d in seqs) > 0
    cols = {k: np.concatenate([read_frames(d)[k] for d in seqs]) for k in read_frames(seqs[0])}
    model_driven = cols["expert_applied"] == 0
    # the mixture: the model steered about 70% of the frames, the expert the rest
    assert 0.4 < model_driven.mean() < 0.95
    # where the model steered the car got the model's command, which is not the label
    np.testing.assert_allclose(
        cols["applied_steering_deg"][model_driven], cols["policy_deg"][model_driven], atol=1e-5
    )
    assert np.abs(cols["policy_deg"] - cols["steering_deg"]).max() > 1.0
    # every label is the expert's command for the recorded state
    world = SimWorld(
        SimConfig(scenario="rural"),
        dagger_seed(0, 1, "rural", 0),
        road_length_m=15.0 + 150.0 + 400.0,
        lateral_offset_m=0.0,
        heading_error_deg=0.0,
    )
    first = read_frames(seqs[0])
    for k in range(0, len(first["frame"]), 7):
        expert = world.expert_steering_at(
            first["x_m"][k], first["y_m"][k], np.radians(first["heading_deg"][k]),
            first["speed_mps"][k], s_hint=first["s_m"][k],
        )  # fmt: skip
        assert first["steering_deg"][k] == pytest.approx(expert, abs=2e-3)


def test_the_next_iterations_training_split_holds_the_recorded_drives(collected, tmp_path):
    _, out, stats = collected
    base = SimSource(tmp_path, sim={**SimConfig.smoke().to_dict(), "n_train": 1})
    base.prepare()
    plain = base.scan().splits["train"]
    source = SimSource(
        tmp_path, sim={**SimConfig.smoke().to_dict(), "n_train": 1}, extra_train=[out]
    )
    scan = source.scan()
    extra = [s for s in scan.splits["train"] if s.name.startswith("extra/")]
    assert len(scan.splits["train"]) == len(plain) + len(extra)
    assert sum(len(s) for s in extra) == stats["frames"]
    assert source.identity(scan) != base.identity(base.scan())  # another frame cache
    with pytest.raises(ConfigError, match="extra_train"):
        SimSource(tmp_path, extra_train=[tmp_path / "nowhere"]).scan()


# --------------------------------------------------------------------------- the command
def runs_of(root: Path) -> list:
    client = MlflowClient(f"sqlite:///{root / 'outputs' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("dagger")
    return client.search_runs([exp.experiment_id]) if exp else []


@pytest.mark.slow  # two smoke trainings, each driven (about 80 s)
def test_dagger_smoke_prints_its_json_and_every_run_is_in_mlflow(tmp_path, cli):
    proc = cli("dagger", "debug=smoke", "output=json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)  # stdout is exactly one JSON object
    its = result["iterations"]
    assert [it["iteration"] for it in its] == [0, 1]
    assert set(its[0]) == {"iteration", "train_frames", "autonomy", "interventions_per_km",
                           "mlflow_run_id"}  # fmt: skip
    assert its[1]["train_frames"] > its[0]["train_frames"] == 3 * 40 * 2  # + viewpoint copies
    assert set(result["final"]) == {"scenarios", "overall", "baselines", "baseline_scenarios"}
    runs = {r.info.run_id: r for r in runs_of(tmp_path)}
    parent = runs[result["mlflow_parent_run_id"]]
    assert all(r.info.status == "FINISHED" for r in runs.values()) and len(runs) == 3
    for it in its:
        run = runs[it["mlflow_run_id"]]
        assert run.data.tags["mlflow.parentRunId"] == parent.info.run_id
        assert run.data.tags["dagger_iteration"] == str(it["iteration"])
        assert run.data.metrics["data/train_frames"] == it["train_frames"]
        assert run.data.metrics["drive/overall/autonomy"] == pytest.approx(it["autonomy"])
        assert Path(run.data.tags["best_checkpoint"]).is_file()  # the renamed folder's
        assert 0 < run.data.metrics["time/wall_s"] <= run.data.metrics["time/dagger_wall_s"]
    walls = [runs[it["mlflow_run_id"]].data.metrics["time/dagger_wall_s"] for it in its]
    assert walls[0] < walls[1]  # since the DAgger run began: iteration 0 counts in iteration 1
    curve = MlflowClient(f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}").get_metric_history(
        parent.info.run_id, "dagger/autonomy"
    )
    assert [m.step for m in curve] == [0, 1]


@pytest.mark.slow  # a smoke iteration, a kill, the resumed run's second iteration (about 90 s)
def test_a_killed_dagger_run_resumes_without_redoing_finished_iterations(
    tmp_path, cli, monkeypatch
):
    real = loop.collect_drives

    def killed(net, preprocess, spec, out_dir, iteration, beta):
        Path(out_dir).mkdir(parents=True)
        (Path(out_dir) / "half_written").mkdir()
        raise RuntimeError("killed")

    monkeypatch.setattr(loop, "collect_drives", killed)
    first = cli("dagger", "debug=smoke")
    assert first.returncode != 0 and "killed" in first.stderr
    (folder,) = (tmp_path / "outputs" / "dagger").iterdir()
    state = json.loads((folder / "dagger_state.json").read_text())
    assert [it["iteration"] for it in state["iterations"]] == [0]
    assert (folder / "data" / "iter_1.tmp").is_dir()  # the interrupted iteration's leftovers
    ckpt0 = folder / "runs" / "iter_0" / "checkpoints" / "best.ckpt"
    stamp = ckpt0.stat().st_mtime_ns
    assert {r.info.status for r in runs_of(tmp_path)} == {"FINISHED", "FAILED"}

    monkeypatch.setattr(loop, "collect_drives", real)
    second = cli("dagger", "debug=smoke", "resume=true", "output=json")
    assert second.returncode == 0, second.stderr
    result = json.loads(second.stdout)
    assert [it["iteration"] for it in result["iterations"]] == [0, 1]
    assert result["iterations"][0]["mlflow_run_id"] == state["iterations"][0]["mlflow_run_id"]
    assert result["mlflow_parent_run_id"] == state["parent_run_id"]
    assert ckpt0.stat().st_mtime_ns == stamp  # iteration 0 was not trained again
    assert not (folder / "data" / "iter_1.tmp").exists() and (folder / "data" / "iter_1").is_dir()
    runs = runs_of(tmp_path)
    names = sorted(r.info.run_name for r in runs)  # the recipe's variant: fusion=input
    assert names == sorted(
        ["dagger-sim-steeringloss2-input-s0", "sim-steeringloss2-input-s0-dagger0",
         "sim-steeringloss2-input-s0-dagger1"]
    )  # fmt: skip
    assert {r.info.status for r in runs} == {"FINISHED"}


def test_iteration_0_from_an_existing_run_must_be_a_finished_driven_run(tmp_path):
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "run_state.json").write_text('{"status": "running"}')
    with pytest.raises(ConfigError, match="not a finished steerlab training run folder"):
        loop.adopt_run(tmp_path, "sqlite:///unused.db")
    (tmp_path / "run_state.json").write_text('{"status": "finished"}')
    (tmp_path / "checkpoints" / "best.ckpt").write_bytes(b"")
    with pytest.raises(ConfigError, match="closed_loop.enabled=true"):
        loop.adopt_run(tmp_path / "checkpoints" / "best.ckpt", "sqlite:///unused.db")
