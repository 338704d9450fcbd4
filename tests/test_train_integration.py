"""The real training entry point on tiny data: every option of every config group composes and
runs; MLflow receives params, metrics and artifacts."""

from __future__ import annotations

import re
from pathlib import Path

import mlflow
import pytest
import torch
from helpers.configs import as_run, compose_config, composed_config
from omegaconf import open_dict

from steerlab import CONF_DIR
from steerlab.cli.training_plan import plan_training
from steerlab.errors import ConfigError
from steerlab.training.compute import resolve_precision
from steerlab.training.run import train

GROUP_OPTIONS = {
    group: sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
    for group in (
        "camera",
        "dataset",
        "fusion",
        "loss",
        "model",
        "trainer",
        "logger",
        "callbacks",
        "paths",
        "debug",
    )
}


def compose_cfg(tmp_path: Path, overrides: list[str]):
    """The smoke training config with ``overrides``, as the run's config, all under ``tmp_path``."""
    cfg = as_run(compose_config("train", ["debug=smoke", *overrides]), tmp_path / "run")
    with open_dict(cfg):
        cfg.paths.root_dir = str(tmp_path)
        cfg.paths.mlflow_uri = f"sqlite:///{tmp_path}/mlflow.db"
    return cfg


@pytest.mark.parametrize("group", sorted(GROUP_OPTIONS))
def test_every_option_composes(group):
    for option in GROUP_OPTIONS[group]:
        extra = ["dataset.root=/data"] if group == "dataset" and option != "sim" else []
        # (the configs test_config_schema checks: composed once for both)
        cfg = composed_config("train", [f"{group}={option}", *extra])
        assert cfg.seed == 0 and cfg.fusion.at and cfg.loss.name


def test_group_options_are_the_documented_ones():
    assert GROUP_OPTIONS["camera"] == ["canonical", "native"]
    assert GROUP_OPTIONS["fusion"] == ["conv1", "conv2", "conv3", "conv4", "conv5", "input", "none"]
    assert GROUP_OPTIONS["loss"] == ["mae", "mse", "steeringloss", "steeringloss2"]
    assert GROUP_OPTIONS["trainer"] == ["cpu", "ddp", "default", "gpu"]
    assert GROUP_OPTIONS["logger"] == ["csv", "mlflow", "none"]
    assert GROUP_OPTIONS["dataset"] == [
        "folder",
        "livi",
        "pandora",
        "sim",
        "udacity",
        "udacity_sim",
    ]


# Each run covers one option of several groups at once; together they cover every runnable one.
RUNS = [
    ["fusion=none", "loss=mae", "logger=mlflow", "trainer.precision=bf16-mixed"],
    ["fusion=input", "loss=mse", "logger=csv", "trainer.precision=32-true", "camera=canonical"],
    ["fusion=conv1", "loss=steeringloss", "logger=none", "camera=native"],
    ["fusion=conv2", "loss=steeringloss2", "model=released"],
    ["fusion=conv3", "loss=steeringloss2", "trainer=ddp"],
    ["fusion=conv4", "loss=mae", "data.eval_context=null", "compute.channels_last=false"],
    ["fusion=conv5", "loss=steeringloss", "fusion.norm=minmax"],
]


@pytest.mark.slow
@pytest.mark.parametrize("overrides", RUNS, ids=lambda o: ",".join(o))
def test_smoke_training_runs(sim_root, tmp_path, overrides):
    cfg = compose_cfg(tmp_path, [*overrides, f"dataset.root={sim_root}"])
    metrics = train(plan_training(cfg))
    for key in ("val/acc@5", "test/acc@5", "test/sd", "test/mae", "baseline_zero/test/acc@5"):
        assert 0 <= metrics[key] < float("inf"), key
    out = Path(cfg.paths.output_dir)
    assert (out / "predictions_test.csv").is_file()
    assert (out / "plot_test_trace.png").is_file()
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["best.ckpt", "last.ckpt"]


@pytest.mark.slow
def test_last_checkpoint_holds_the_last_epoch_and_best_the_best_one(sim_root, tmp_path, capsys):
    # the epoch index as the monitored metric, minimised: epoch 0 stays the best, and the two
    # epochs after it never improve on it
    cfg = compose_cfg(
        tmp_path,
        [
            f"dataset.root={sim_root}",
            "trainer.max_epochs=3",
            "callbacks.model_checkpoint.monitor=epoch",
            "callbacks.model_checkpoint.mode=min",
        ],
    )
    train(plan_training(cfg))
    folder = Path(cfg.paths.output_dir) / "checkpoints"
    assert sorted(p.name for p in folder.iterdir()) == ["best.ckpt", "last.ckpt"]
    last = torch.load(folder / "last.ckpt", weights_only=True)
    best = torch.load(folder / "best.ckpt", weights_only=True)
    assert (last["epoch"], best["epoch"]) == (2, 0)
    weights = [k for k in best["state_dict"] if k.startswith("net.")]
    assert any(not torch.equal(last["state_dict"][k], best["state_dict"][k]) for k in weights)
    # what a resumed run restores: the best checkpoint's file and epoch
    (state,) = [v for k, v in last["callbacks"].items() if k.startswith("BestCheckpoint")]
    assert state["best_model_path"] == str(folder / "best.ckpt") and state["best_epoch"] == 0
    # the run is evaluated with the best weights, and says which they are
    assert f"best checkpoint (epoch 1 of 3, epoch=0.0000): {folder / 'best.ckpt'}" in (
        capsys.readouterr().out
    )
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    (run,) = client.search_runs([client.get_experiment_by_name("train").experiment_id])
    tags = run.data.tags
    assert tags["best_checkpoint"] == str(folder / "best.ckpt")
    assert (tags["best_epoch"], tags["best_monitor"], tags["best_score"]) == ("0", "epoch", "0.0")


@pytest.mark.slow
def test_mlflow_run_records_params_metrics_and_artifacts(sim_root, tmp_path, capsys):
    cfg = compose_cfg(tmp_path, ["fusion=conv3", "loss=steeringloss2", f"dataset.root={sim_root}"])
    train(plan_training(cfg))
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("train")
    (run,) = client.search_runs([exp.experiment_id])
    assert run.info.run_name == "sim-steeringloss2-conv3-s0"
    assert run.info.status == "FINISHED"
    p = run.data.params
    assert (p["dataset/name"], p["loss/name"], p["fusion/at"], p["loss/unit"]) == (
        "sim",
        "steeringloss2",
        "conv3",
        "rad",
    )
    # trainer.precision: auto is logged as what it resolved to, never as "auto"
    assert p["trainer/precision"] == resolve_precision("auto", "cpu")
    assert run.data.tags["precision"] == p["trainer/precision"]
    assert p["compute/channels_last"] == "True"
    for key in (
        "val/acc_at_5",
        "test/acc_at_5",
        "test/sd",
        "test/rmse",
        "test/acc_at_5_y0-5",
        "baseline_zero/test/acc_at_5",
        # the simulator writes the expert's noise-free command: the ceiling and the gap
        "baseline_ceiling/test/acc_at_5",
        "baseline_ceiling/test/mae",
        "gap_closed/test/acc_at_5",
        "gap_closed/test/mae",
    ):
        assert key in run.data.metrics, key
    assert 0 <= run.data.metrics["baseline_ceiling/test/acc_at_5"] <= 1
    out = capsys.readouterr().out
    assert re.search(r"^expert ceiling +\d+\.\d%", out, re.MULTILINE), out
    assert "share of the gap from the all-zeros baseline to the expert ceiling closed" in out
    per_sequence = (Path(cfg.paths.output_dir) / "per_sequence_test.csv").read_text()
    assert per_sequence.splitlines()[0].endswith(",scenario")
    assert per_sequence.splitlines()[1].endswith(",rural")  # dataset.sim.scenario's default
    history = client.get_metric_history(run.info.run_id, "val/acc_at_5")
    assert len(history) >= 1
    arts = {
        a.path
        for d in ("", "plots", "predictions", "config")
        for a in client.list_artifacts(run.info.run_id, d or None)
    }
    assert {
        "plots/plot_test_trace.png",
        "plots/plot_steering_distribution.png",
        "predictions/predictions_test.csv",
        "predictions/predictions_val.csv",
        "config/config.yaml",
    } <= arts
    csv = (Path(cfg.paths.output_dir) / "predictions_test.csv").read_text().splitlines()
    assert csv[0] == "sequence,frame,target_deg,prediction_deg"


def test_bad_values_get_clear_errors(tmp_path):
    cfg = compose_cfg(tmp_path, ["fusion.at=conv9"])
    with pytest.raises(ConfigError, match=r"fusion.at='conv9'.*none, input, conv1, conv2"):
        train(plan_training(cfg))
    cfg = compose_cfg(tmp_path, ["loss.unit=radians"])
    with pytest.raises(ConfigError, match=r"loss.unit='radians'.*rad, deg"):
        train(plan_training(cfg))
    for lr in ("0", "-0.001"):
        cfg = compose_cfg(tmp_path, [f"model.optimizer.lr={lr}"])
        with pytest.raises(ConfigError, match=rf"model.optimizer.lr={lr} must be a number > 0"):
            train(plan_training(cfg))
    # the library's own parameter names, placed in the config by the builders
    for override, expected in (
        ("compute.threads=0", "compute.threads=0 must be >= 1"),
        ("data.seq_len=0", "data.seq_len=0 must be >= 1"),
        ("model.net.lstm_hidden=0", "model.net.lstm_hidden=0 must be >= 1"),
        ("model.scheduler.warmup_steps=-1", "model.scheduler.warmup_steps=-1 must be >= 0"),
        ("loss.beta=0", "loss.beta=0 must be > 0"),
    ):
        with pytest.raises(ConfigError, match=f"^{re.escape(expected)}"):
            train(plan_training(compose_cfg(tmp_path, [override])))


def test_sim_dataset_config_uses_the_simulators_crop(train_cfg):
    from steerlab.sim.config import DEFAULT_CROP

    assert dict(train_cfg.dataset.crop) == DEFAULT_CROP


def test_mlflow_store_defaults_to_sqlite_under_outputs_and_env_overrides(
    train_cfg, tmp_path, monkeypatch
):
    cfg = train_cfg  # paths.root_dir=tmp_path, MLFLOW_TRACKING_URI unset
    assert cfg.paths.mlflow_uri == f"sqlite:///{tmp_path}/outputs/mlflow.db"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "sqlite:////srv/mlflow.db")
    assert cfg.paths.mlflow_uri == "sqlite:////srv/mlflow.db"


def test_nan_loss_stops_with_the_step_and_the_kept_checkpoint():
    from types import SimpleNamespace

    import torch

    from steerlab.errors import TrainingDivergedError
    from steerlab.training.module import SteeringModule

    module = SteeringModule(net={"lstm_hidden": 8, "fc_dim": 16})
    ckpt = SimpleNamespace(last_model_path="/runs/x/checkpoints/last.ckpt", best_model_path="")
    module._trainer = SimpleNamespace(
        global_step=7, current_epoch=2, checkpoint_callback=ckpt, world_size=1
    )
    batch = {
        "frames": torch.zeros(1, 4, 3, 66, 200, dtype=torch.uint8),
        "target": torch.full((1, 4), float("nan")),
        "maps": torch.zeros(1, 2, 66, 200),
    }
    with pytest.raises(TrainingDivergedError) as err:
        module.training_step(batch, 0)
    msg = str(err.value)
    assert "training loss is nan at global step 7 (epoch 2)" in msg
    assert "the last good checkpoint is kept: /runs/x/checkpoints/last.ckpt" in msg


@pytest.mark.slow
def test_nan_loss_from_the_command_line_is_one_message_and_a_failed_run(tmp_path):
    from helpers.commands import run_command

    run = run_command("train", tmp_path, "debug=smoke", "model.optimizer.lr=1e30", timeout=600)
    assert run.returncode == 2, run.stderr[-2000:]
    assert "steerlab: error: training loss is nan at global step" in run.stderr
    assert "Traceback" not in run.stderr
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    (r,) = client.search_runs([client.get_experiment_by_name("train").experiment_id])
    assert r.info.status == "FAILED"
