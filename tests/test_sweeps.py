"""Parallel sweeps into one MLflow SQLite store, and the launcher configs (joblib, SLURM)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import mlflow
import pytest
from helpers.configs import compose_config
from helpers.loky_probe import forkserver_pool_in_loky_worker
from helpers.report_store import new_store
from omegaconf import OmegaConf

from steerlab.cli.hydra_callbacks import PrepareMLflowStore
from steerlab.runs.tracking import prepare_store

LOSSES = ["mae", "mse", "steeringloss", "steeringloss2"]


def _experiments(uri: str) -> dict[str, str]:
    return {e.name: e.experiment_id for e in mlflow.MlflowClient(uri).search_experiments()}


def test_prepare_store_creates_schema_and_experiment_once(tmp_path):
    uri = f"sqlite:///{tmp_path}/store/mlflow.db"
    exp_id = prepare_store(uri, "train", tmp_path / "arts")
    assert prepare_store(uri, "train", tmp_path / "arts") == exp_id  # idempotent
    assert _experiments(uri) == {"Default": "0", "train": exp_id}
    exp = mlflow.MlflowClient(uri).get_experiment(exp_id)
    assert exp.artifact_location == (tmp_path / "arts").as_uri()


def test_prepare_store_from_threads_at_once(tmp_path):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    ids, errors = [], []
    barrier = threading.Barrier(4)

    def work() -> None:
        barrier.wait()
        try:
            ids.append(prepare_store(uri, "train"))
        except Exception as exc:  # reported below, not lost in the thread
            errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert errors == [] and len(set(ids)) == 1 and len(ids) == 4
    assert set(_experiments(uri)) == {"Default", "train"}


@pytest.mark.slow  # each process imports Lightning and MLflow (10-30 s on 2 cores)
def test_prepare_store_from_processes_at_once(tmp_path):
    # fresh interpreters (spawn), as parallel sweep jobs are: each creates its own engine
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    with ProcessPoolExecutor(3, mp_context=get_context("spawn")) as pool:
        ids = list(pool.map(prepare_store, [uri] * 3, ["table1"] * 3))
    assert len(set(ids)) == 1
    assert set(_experiments(uri)) == {"Default", "table1"}


def _compose(*overrides: str):
    return compose_config("train", list(overrides))


def test_callback_prepares_the_store_the_jobs_use(tmp_path, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    cfg = _compose(f"paths.root_dir={tmp_path}", "experiment=table1")
    callbacks = [c._target_ for c in cfg.hydra.callbacks.values()]
    assert callbacks[0] == "steerlab.cli.sweep_check.CheckSweep"  # before the store is made
    assert set(callbacks) == {
        "steerlab.cli.sweep_check.CheckSweep",
        "steerlab.cli.hydra_callbacks.PrepareMLflowStore",
        "steerlab.cli.hydra_callbacks.StandardStartMethod",
        "steerlab.cli.hydra_callbacks.SweepSummary",
        "steerlab.cli.hydra_callbacks.CheckRunFolder",
    }
    # the store's tables made already (their creation: the prepare_store tests above)
    uri = new_store(tmp_path / "outputs" / "mlflow.db")
    assert mlflow.MlflowClient(uri).get_experiment_by_name("table1") is None
    PrepareMLflowStore().on_multirun_start(cfg)
    exp = mlflow.MlflowClient(uri).get_experiment_by_name("table1")
    assert exp.artifact_location == (tmp_path / "outputs" / "mlartifacts").as_uri()


def test_callback_follows_mlflow_tracking_uri(tmp_path, monkeypatch, mlflow_store):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", mlflow_store)  # a store elsewhere, tables made
    PrepareMLflowStore().on_multirun_start(_compose(f"paths.root_dir={tmp_path}"))
    assert "train" in _experiments(mlflow_store)
    assert not (tmp_path / "outputs" / "mlflow.db").exists()


@pytest.mark.parametrize("logger", ["none", "csv"])
def test_callback_does_nothing_without_mlflow(tmp_path, monkeypatch, logger):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    PrepareMLflowStore().on_multirun_start(
        _compose(f"paths.root_dir={tmp_path}", f"logger={logger}")
    )
    assert not (tmp_path / "outputs").exists()


def test_jobs_in_loky_workers_can_start_process_pools():
    from joblib import Parallel, delayed

    ((before, result),) = Parallel(n_jobs=2, backend="loky")(
        [delayed(forkserver_pool_in_loky_worker)()]
    )
    assert before in ("loky", None)  # None: a reused worker, already reset
    assert result == [1, 2]


def test_slurm_launcher_config():
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    launcher = _compose("hydra/launcher=slurm").hydra.launcher
    assert launcher._target_ == (
        "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    )
    assert launcher.gpus_per_node == 1 and launcher.tasks_per_node == 1
    assert launcher.partition is None
    assert launcher.timeout_min > 0 and launcher.cpus_per_task >= 1 and launcher.mem_gb >= 1
    # the submitit fields the file does not set keep their defaults
    assert OmegaConf.select(launcher, "additional_parameters") == {}


@pytest.mark.slow
def test_parallel_joblib_sweep_writes_every_run_to_one_store(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    env["STEERLAB_ROOT"] = str(tmp_path)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "steerlab.train",
            "-m",
            "hydra/launcher=joblib",
            "hydra.launcher.n_jobs=2",
            "debug=smoke",
            f"loss={','.join(LOSSES)}",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output[-3000:]
    assert "locked" not in output.lower()
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    runs = client.search_runs([client.get_experiment_by_name("train").experiment_id])
    assert sorted(r.data.tags["loss"] for r in runs) == LOSSES
    assert {r.info.status for r in runs} == {"FINISHED"}
    assert all("test/acc_at_5" in r.data.metrics for r in runs)


@pytest.mark.parametrize(
    ("experiment", "budget", "test_camera"),
    [
        ("closed_loop", "standard", None),
        ("camera_shift", "standard", [0.08, 0.03]),
        ("camera_shift_wide", "smoke", [0.08, 0.03]),
    ],
)
def test_closed_loop_experiments_compose(tmp_path, experiment, budget, test_camera):
    from steerlab.sim import SimConfig

    cfg = _compose(f"paths.root_dir={tmp_path}", f"experiment={experiment}", f"budget={budget}")
    assert cfg.closed_loop.enabled is True
    assert cfg.task_name == experiment
    sim = OmegaConf.to_container(cfg.dataset.sim, resolve=True)
    assert sim["scenario"] == "mixed"
    assert sim["test_principal_shift_frac"] == test_camera
    config = SimConfig.from_dict(sim)  # the simulator accepts the experiment's settings
    assert config.has_test_rig is (test_camera is not None)
    if budget == "smoke":  # a short drive, like the smoke training
        assert cfg.closed_loop.distance_m == 120.0 and cfg.closed_loop.episodes == 1
    else:
        assert sim["n_train"] == 40 and sim["frames_per_sequence"] == 120


@pytest.mark.slow
def test_sweep_with_a_failed_job_records_it_and_the_report_shows_the_gap(tmp_path, sim_root):
    from helpers.commands import run_command
    from helpers.layouts import write_livi

    livi = tmp_path / "data" / "livi"
    write_livi(livi, {"train": {"1": 12}, "val": {"3": 10}, "test": {"4": 8}})
    (livi / "train" / "1" / "dvr_66x200" / "4.jpg").write_bytes(b"")  # bad data: job 1 fails
    (tmp_path / "data").joinpath("sim").symlink_to(sim_root)
    sweep = run_command(
        "train",
        tmp_path,
        "-m",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "experiment=table1",
        "debug=smoke",
        "hydra.sweeper.params.loss=mae",
        "hydra.sweeper.params.seed=0",
        "dataset=sim,livi",
        "dataset.root=${paths.root_dir}/data/${dataset.name}",
        timeout=600,
    )
    err = sweep.stderr
    assert sweep.returncode == 2, err[-3000:]
    assert "steerlab: error: 1 of 2 sweep jobs failed" in err
    assert "  job 1 (" in err and "dataset=livi" in err and "image file is empty" in err
    assert "Traceback" not in err

    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    runs = client.search_runs([client.get_experiment_by_name("table1").experiment_id])
    by_dataset = {r.data.tags["dataset"]: r for r in runs}
    assert sorted(by_dataset) == ["livi", "sim"]
    assert by_dataset["sim"].info.status == "FINISHED"  # the other job's results are kept
    assert "test/acc_at_5" in by_dataset["sim"].data.metrics
    failed = by_dataset["livi"]
    assert failed.info.status == "FAILED"
    assert failed.info.run_name == "livi-mae-none-s0"
    assert "image file is empty" in failed.data.tags["error"]
    assert failed.data.tags["loss"] == "mae" and failed.data.tags["seed"] == "0"
    assert failed.data.params["loss/name"] == "mae"

    report = run_command("report", tmp_path, "experiment=table1", "partial=true")
    assert report.returncode == 0, report.stderr[-3000:]
    text = report.stdout
    assert "sim acc@5 (%)" in text and "[1/3 seeds]" in text
    assert "failed: livi-mae-none-s0 (run " in text
    assert f"FAILED: dataset livi at {livi}: 1 problem" in text


def test_slurm_launcher_composes_with_multi_node_ddp():
    """docs/scaling-out.md's shape of one multi-node DDP job per sweep point: 2 nodes x 4 GPUs."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    cfg = _compose(
        "hydra/launcher=slurm",
        "hydra.launcher.nodes=2",
        "hydra.launcher.tasks_per_node=4",
        "hydra.launcher.gpus_per_node=4",
        "trainer=ddp",
        "trainer.devices=4",
        "trainer.num_nodes=2",
    )
    launcher = cfg.hydra.launcher
    assert (launcher.nodes, launcher.tasks_per_node, launcher.gpus_per_node) == (2, 4, 4)
    assert cfg.trainer.strategy == "ddp" and cfg.trainer.use_distributed_sampler
    assert launcher.nodes * launcher.tasks_per_node == cfg.trainer.num_nodes * cfg.trainer.devices
