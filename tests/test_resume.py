"""Resuming a killed run (``resume=true`` / ``resume=PATH``): finding the run, the RNG state, and a
real SIGKILL mid-epoch followed by a resume that ends at an uninterrupted run's metrics."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import mlflow
import numpy as np
import pytest
import torch

from steerlab.errors import ConfigError
from steerlab.runs.contract import BEST_CHECKPOINT
from steerlab.runs.fingerprints import fingerprint_hash
from steerlab.runs.resume import (
    LAST_CHECKPOINT,
    RNGState,
    RunAlreadyFinished,
    find_resume_point,
    write_run_state,
)

CONFIG = {"seed": 0, "loss": {"name": "mae"}, "trainer": {"max_epochs": 3}}


def _run_folder(outputs: Path, name: str, config: dict, status: str, ckpt: bool = True) -> Path:
    folder = outputs / "runs" / name
    (folder / "checkpoints").mkdir(parents=True)
    if ckpt:
        # what resume reads of a Lightning checkpoint: its state and loops
        torch.save({"state_dict": {}, "loops": {}}, folder / LAST_CHECKPOINT)
    write_run_state(
        folder,
        status=status,
        fingerprint=fingerprint_hash(config),
        config=config,
        mlflow_run_id="abc",
    )
    return folder


def test_fresh_run_without_resume(tmp_path):
    assert find_resume_point(False, tmp_path, CONFIG) is None


def _age(folder: Path, seconds: int) -> None:
    os.utime(folder / "run_state.json", (seconds, seconds))


def test_resume_true_continues_the_newest_run_of_the_same_config(tmp_path):
    older = _run_folder(tmp_path, "a", CONFIG, "running")
    _run_folder(tmp_path, "b", {**CONFIG, "seed": 1}, "running")  # another config, newest
    newer = _run_folder(tmp_path, "c", CONFIG, "failed")
    _age(older, 100)
    _age(newer, 200)
    point = find_resume_point(True, tmp_path, CONFIG)
    assert point.output_dir == newer
    assert point.checkpoint == newer / LAST_CHECKPOINT
    assert point.mlflow_run_id == "abc"


def test_resume_true_with_nothing_to_resume_is_named(tmp_path):
    with pytest.raises(ConfigError, match="none with this configuration"):
        find_resume_point(True, tmp_path, CONFIG)
    assert find_resume_point(True, tmp_path, CONFIG, sweep=True) is None  # a sweep job: fresh
    _run_folder(tmp_path, "a", CONFIG, "running", ckpt=False)  # killed in its first epoch
    with pytest.raises(ConfigError, match="stopped before its first checkpoint"):
        find_resume_point(True, tmp_path, CONFIG)
    assert find_resume_point(True, tmp_path, CONFIG, sweep=True) is None


def test_resume_true_after_the_run_finished(tmp_path):
    killed = _run_folder(tmp_path, "a", CONFIG, "running")
    done = _run_folder(tmp_path, "b", CONFIG, "finished")  # rerun afresh to the end since
    _age(killed, 100)
    _age(done, 200)
    with pytest.raises(ConfigError, match="has finished; nothing to resume"):
        find_resume_point(True, tmp_path, CONFIG)
    with pytest.raises(RunAlreadyFinished) as skipped:  # a sweep job: skipped, not failed
        find_resume_point(True, tmp_path, CONFIG, sweep=True)
    assert skipped.value.folder == done


def test_resume_path_of_another_config_names_the_differences(tmp_path):
    folder = _run_folder(tmp_path, "a", CONFIG, "running")
    mine = {**CONFIG, "loss": {"name": "mse"}}
    with pytest.raises(ConfigError) as err:
        find_resume_point(str(folder), tmp_path, mine)
    assert "loss.name: 'mse' here, 'mae' in the run" in str(err.value)
    assert "overrides.yaml" in str(err.value)
    point = find_resume_point(str(folder / LAST_CHECKPOINT), tmp_path, CONFIG)
    assert point.output_dir == folder
    with pytest.raises(ConfigError, match="not a steerlab training run folder"):
        find_resume_point(str(tmp_path), tmp_path, CONFIG)


def test_rng_state_round_trips_through_a_weights_only_checkpoint(tmp_path):
    cb = RNGState()
    random.seed(3)
    np.random.seed(4)
    torch.manual_seed(5)
    torch.save({"rng": cb.state_dict()}, tmp_path / "c.ckpt")
    expected = (random.random(), np.random.rand(), torch.rand(()).item())
    random.seed(0)
    np.random.seed(0)
    torch.manual_seed(0)
    cb.load_state_dict(torch.load(tmp_path / "c.ckpt", weights_only=True)["rng"])
    assert (random.random(), np.random.rand(), torch.rand(()).item()) == expected


# ------------------------------------------------------------------------- the real kill
ARGS = (
    "debug=smoke",
    "trainer.max_epochs=3",
    "trainer.deterministic=true",
    "data.batch_size=1",
    "dataset.sim.frames_per_sequence=120",
    # the epoch index as the monitored metric, minimised: epoch 0 stays the best, so the
    # run is killed after an epoch that did not improve (the best and last checkpoints differ)
    "callbacks.model_checkpoint.monitor=epoch",
    "callbacks.model_checkpoint.mode=min",
)


def _train(root: Path, sim: Path, *extra: str) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    env["STEERLAB_ROOT"] = str(root)
    root.mkdir(parents=True, exist_ok=True)
    return subprocess.Popen(
        [sys.executable, "-m", "steerlab.train", *ARGS, f"dataset.root={sim}", *extra],
        cwd=root,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _finish(proc: subprocess.Popen, timeout: int = 600) -> str:
    out, _ = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, out[-3000:]
    return out


def _runs(root: Path) -> list:
    client = mlflow.MlflowClient(f"sqlite:///{root}/outputs/mlflow.db")
    return client.search_runs([client.get_experiment_by_name("train").experiment_id])


def _final_metrics(run) -> dict[str, float]:
    keys = ("val/acc_at_5", "val/sd", "val/mae", "test/acc_at_5", "test/sd", "test/mae")
    # the last epoch's training loss: the weights trained after the resume, not only the best
    keys += ("train/loss_epoch",)
    return {k: run.data.metrics[k] for k in keys}


def _weights(ckpt: Path) -> dict[str, torch.Tensor]:
    state = torch.load(ckpt, weights_only=True)["state_dict"]
    return {k: v for k, v in state.items() if k.startswith("net.")}


@pytest.mark.slow
def test_sigkill_mid_epoch_then_resume_ends_at_the_uninterrupted_metrics(tmp_path):
    sim = tmp_path / "sim"
    whole = _finish(_train(tmp_path / "whole", sim))
    assert "epoch 3/3:" in whole
    (reference,) = _runs(tmp_path / "whole")
    (whole_folder,) = (tmp_path / "whole" / "outputs" / "runs").iterdir()

    proc = _train(tmp_path / "killed", sim)
    seen = []
    for line in proc.stdout:  # the log line of an epoch comes after its checkpoints are written
        seen.append(line)
        if "epoch 2/3:" in line:  # epoch 2 did not improve on epoch 1 (the best)
            time.sleep(0.5)  # well inside epoch 3 (about 2 s of training steps)
            proc.send_signal(signal.SIGKILL)
            break
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "".join(seen)[-3000:]
    (folder,) = (tmp_path / "killed" / "outputs" / "runs").iterdir()
    state = json.loads((folder / "run_state.json").read_text())
    assert state["status"] == "running"  # killed: it never got to say otherwise
    assert torch.load(folder / LAST_CHECKPOINT, weights_only=True)["epoch"] == 1  # epoch 2
    assert torch.load(folder / BEST_CHECKPOINT, weights_only=True)["epoch"] == 0  # epoch 1
    (killed,) = _runs(tmp_path / "killed")
    assert killed.info.status == "RUNNING"

    resumed = _finish(_train(tmp_path / "killed", sim, "resume=true"))
    assert f"resuming {folder} from {folder / LAST_CHECKPOINT}" in resumed
    # only the interrupted epoch is redone (one log line per epoch: "epoch N/3: ...")
    assert "epoch 1/3:" not in resumed and "epoch 2/3:" not in resumed
    assert "epoch 3/3:" in resumed
    assert "best checkpoint (epoch 1 of 3, epoch=0.0000)" in resumed
    (run,) = _runs(tmp_path / "killed")  # the same MLflow run, no duplicate
    assert run.info.run_id == killed.info.run_id
    assert run.info.status == "FINISHED"
    assert run.data.tags["best_checkpoint"] == str(folder / BEST_CHECKPOINT)
    assert run.data.tags["best_epoch"] == "0"  # known from the checkpoint resumed from
    assert json.loads((folder / "run_state.json").read_text())["status"] == "finished"
    assert json.loads((folder / "run_state.json").read_text())["resumed"] == 1
    for k, v in _final_metrics(reference).items():
        print(f"{k}: uninterrupted {v!r}, killed and resumed {_final_metrics(run)[k]!r}")
    assert _final_metrics(run) == pytest.approx(_final_metrics(reference), abs=1e-6)
    mine, theirs = _weights(folder / LAST_CHECKPOINT), _weights(whole_folder / LAST_CHECKPOINT)
    assert all(torch.allclose(mine[k], theirs[k], atol=1e-6) for k in theirs)

    again = _train(tmp_path / "killed", sim, "resume=true")
    out, _ = again.communicate(timeout=300)
    assert again.returncode == 2
    assert "has finished; nothing to resume" in out


def test_the_resume_fingerprint_places_the_run_folder_and_leaves_the_config_as_it_is():
    from omegaconf import OmegaConf

    from steerlab.cli.training_plan import run_fingerprint
    from steerlab.runs.fingerprints import RUN_FOLDER

    cfg = OmegaConf.create(
        {
            "resume": True,
            "paths": {"output_dir": "/runs/today"},
            "callbacks": {"dirpath": "${paths.output_dir}/checkpoints"},
            "hydra": {"job": {"name": "train"}},
        }
    )
    before = OmegaConf.to_container(cfg)
    fingerprint = run_fingerprint(cfg)
    assert fingerprint == {
        "paths": {"output_dir": RUN_FOLDER},
        "callbacks": {"dirpath": f"{RUN_FOLDER}/checkpoints"},
    }
    assert OmegaConf.to_container(cfg) == before
