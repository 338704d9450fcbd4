"""The training command line on tiny data: real runs (``python -m steerlab.train`` in
subprocesses) and its refusals (``main()`` in process, ``cli``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import mlflow
import pytest
from helpers.commands import one_error_line
from helpers.layouts import write_livi

ROOT = Path(__file__).resolve().parents[1]


def run_cli(tmp_path: Path, *args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    return subprocess.run(
        [sys.executable, "-m", "steerlab.train", *args, f"paths.root_dir={tmp_path}"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def runs_in_store(tmp_path: Path) -> list:
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    exp = client.get_experiment_by_name("train")
    return client.search_runs([exp.experiment_id]) if exp else []


@pytest.mark.slow
def test_smoke_run_prints_results_and_writes_mlflow(tmp_path, sim_root):
    proc = run_cli(tmp_path, "debug=smoke", f"dataset.root={sim_root}", "fusion=conv3")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "all-zeros baseline" in proc.stdout
    assert "sim-steeringloss2-conv3-s0" in proc.stdout
    (run,) = runs_in_store(tmp_path)
    assert run.info.status == "FINISHED"
    assert "test/acc_at_5" in run.data.metrics and "test/sd" in run.data.metrics
    assert not (tmp_path / "mlruns").exists()  # never the deprecated file store


@pytest.mark.slow
def test_multirun_sweeps_losses_and_fusions(tmp_path, sim_root):
    proc = run_cli(
        tmp_path,
        "-m",
        "debug=smoke",
        f"dataset.root={sim_root}",
        "loss=mae,steeringloss2",
        "fusion=none,input",
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    names = sorted(r.info.run_name for r in runs_in_store(tmp_path))
    assert names == [
        "sim-mae-input-s0",
        "sim-mae-none-s0",
        "sim-steeringloss2-input-s0",
        "sim-steeringloss2-none-s0",
    ]
    assert len(list((tmp_path / "outputs" / "multiruns").glob("*/*/config.yaml"))) == 4


# --------------------------------------------------------------------------- refusals, in process
def test_unknown_group_option_lists_the_valid_ones(cli):
    line = one_error_line(cli("train", "loss=huber"), "loss='huber'")  # before Hydra composes
    assert line == (
        "steerlab: error: loss='huber' is not valid; choose one of: "
        "mae, mse, steeringloss, steeringloss2"
    )


def test_bad_value_is_one_line_naming_the_option(cli):
    line = one_error_line(cli("train", "debug=smoke", "fusion.at=conv9"), "fusion.at")
    assert line == (
        "steerlab: error: fusion.at='conv9' is not valid; choose one of: "
        "none, input, conv1, conv2, conv3, conv4, conv5"
    )


def test_misspelt_key_is_refused(cli):
    line = one_error_line(cli("train", "loss.alpah=2"), "loss.alpah", "did you mean loss.alpha?")
    assert "+loss.alpah=2 would not be valid either" in line


def test_bad_simulator_value_is_named(cli):
    # a key the schema's SimConfig lacks: refused by the config check, before the run starts
    line = one_error_line(cli("train", "debug=smoke", "+dataset.sim.n_trian=3"))
    assert line.startswith(
        "steerlab: error: dataset.sim.n_trian: no such key (did you mean dataset.sim.n_train?); "
        "valid keys of dataset.sim: scenario, seed, n_train,"
    )


def _bad_livi(root: Path) -> Path:
    write_livi(root, {"train": {"1": 12, "2": 12}, "val": {"3": 10}, "test": {"4": 8}})
    csv = root / "train" / "1" / "behavior.csv"
    lines = csv.read_text().splitlines()
    lines[2] = "NaN,3.0"
    csv.write_text("\n".join(lines) + "\n")
    (root / "train" / "2" / "dvr_66x200" / "4.jpg").write_bytes(b"")
    return csv


def test_bad_data_stops_with_every_problem_and_no_traceback(tmp_path, cli):
    csv = _bad_livi(tmp_path / "dbnet")
    root = f"dataset.root={tmp_path / 'dbnet'}"
    proc = cli("train", "debug=smoke", "dataset=livi", root, "camera=native")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    err = proc.stderr
    assert f"steerlab: error: dataset livi at {tmp_path / 'dbnet'}: 2 problems" in err
    assert f"{csv}:3: angle is 'NaN', not a finite number" in err
    assert f"{tmp_path}/dbnet/train/2/dvr_66x200/4.jpg: image file is empty" in err
    assert "dataset.on_bad_frame=skip" in err
    assert runs_in_store(tmp_path) == []  # the data is checked before any MLflow run starts


@pytest.mark.slow
def test_bad_frames_skipped_on_request(tmp_path):
    _bad_livi(tmp_path / "dbnet")
    proc = run_cli(
        tmp_path,
        "debug=smoke",
        "dataset=livi",
        f"dataset.root={tmp_path / 'dbnet'}",
        "dataset.on_bad_frame=skip",
        "camera=native",  # LiVi-Set has no calibration
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "dropped 2 bad frames" in proc.stderr + proc.stdout
    (run,) = runs_in_store(tmp_path)
    assert run.data.metrics["data/dropped_frames"] == 2
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    arts = {a.path for a in client.list_artifacts(run.info.run_id, "data")}
    assert arts == {"data/data_problems.txt"}


@pytest.mark.slow
def test_multirun_from_a_plain_shell_puts_outputs_in_the_current_folder(tmp_path, sim_root):
    # no paths.root_dir and no STEERLAB_ROOT: the sweep folder must still resolve (it is
    # computed before Hydra has a run, where ${hydra:runtime.cwd} does not exist)
    env = {k: v for k, v in os.environ.items() if k not in ("MLFLOW_TRACKING_URI", "STEERLAB_ROOT")}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "steerlab.train",
            "-m",
            "debug=smoke",
            "loss=mae,mse",
            f"dataset.root={sim_root}",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert len(list((tmp_path / "outputs" / "multiruns").glob("*/[01]"))) == 2
    assert len(runs_in_store(tmp_path)) == 2
