"""A full disk, on a real small file system (a tmpfs; skipped where it cannot be mounted):
every file steerlab writes appears whole or not at all, and the run says it failed and why.

Lightning's own checkpoint saving writes through ``$TMPDIR`` (another file system) and moves
the file across, so a file-size limit (``RLIMIT_FSIZE``, ``tests/test_faults.py``) does not see
what a full destination disk leaves; these tests fill the destination itself."""

from __future__ import annotations

import json

import cv2
import mlflow
import numpy as np
import pytest
import torch
from helpers.commands import one_error_line, run_command
from helpers.small_disk import files_under, small_disk

from steerlab.errors import OutputWriteError
from steerlab.files import atomic_path, write_bytes
from steerlab.files.atomic import TEMPORARY_MARK
from steerlab.inference.frame_sources import open_source
from steerlab.inference.predictor import Predictor, predict_to_folder


def test_a_write_that_does_not_fit_leaves_nothing_and_names_the_file(tmp_path):
    with small_disk(tmp_path / "disk", "256k") as disk:
        with pytest.raises(
            OutputWriteError, match=r"could not write the blob .*big\.bin: the disk is full"
        ):
            write_bytes(disk / "big.bin", b"x" * (1 << 20), "the blob")
        assert files_under(disk) == []
        write_bytes(disk / "small.bin", b"y" * 1000)  # the space was given back
        assert files_under(disk) == ["small.bin"]


def test_atomic_path_keeps_the_old_file_when_the_new_one_fails(tmp_path):
    final = tmp_path / "state.json"
    final.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(final) as tmp:
        tmp.write_text("half")
        raise RuntimeError("the writer died")
    assert final.read_text() == "old" and files_under(tmp_path) == ["state.json"]


@pytest.mark.slow
def test_training_on_a_full_disk_keeps_no_truncated_checkpoint_and_marks_the_run_failed(tmp_path):
    # 20 MB: the smoke data, its cache and the MLflow store fit; a 31.5 MB checkpoint does not
    with small_disk(tmp_path / "disk", "20m") as disk:
        run_dir = disk / "run"
        run = run_command(
            "train", tmp_path, "debug=smoke", f"hydra.run.dir={run_dir}", root=disk, timeout=600
        )
        assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr[-3000:]
        (line,) = [x for x in run.stderr.splitlines() if x.startswith("steerlab: error:")]
        assert "could not write the checkpoint" in line and "checkpoints/" in line
        assert "the disk is full" in line and "nothing half-written was kept" in line
        left = files_under(run_dir)
        assert not [f for f in left if TEMPORARY_MARK in f], left
        for ckpt in (run_dir / "checkpoints").glob("*.ckpt"):  # whatever is there loads
            torch.load(ckpt, weights_only=True)
        state = json.loads((run_dir / "run_state.json").read_text())
        assert state["status"] == "failed" and "the disk is full" in state["error"]
        client = mlflow.MlflowClient(f"sqlite:///{disk}/outputs/mlflow.db")
        (r,) = client.search_runs([client.get_experiment_by_name("train").experiment_id])
        assert r.info.status == "FAILED" and "the disk is full" in r.data.tags["error"]


def test_export_on_a_full_disk_is_one_line_and_leaves_no_file(tmp_path, tiny_checkpoints):
    ckpt, _ = tiny_checkpoints.get("none")
    with small_disk(tmp_path / "disk", "1m") as disk:
        out = disk / "export"
        run = run_command(
            "export", tmp_path, f"ckpt={ckpt}", f"hydra.run.dir={out}", "formats=[torchscript]"
        )
        line = one_error_line(run, str(out))
        assert "the disk is full" in line and "nothing was exported" in line
        assert [f for f in files_under(out) if not f.startswith(".hydra")] == []


def _video(path, frames: int = 12, size=(320, 160)):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, size)
    rng = np.random.default_rng(0)
    for _ in range(frames):
        writer.write(rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
    writer.release()
    return path


def test_predict_on_a_full_disk_leaves_no_empty_plot_or_truncated_video(tmp_path, tiny_checkpoints):
    ckpt, _ = tiny_checkpoints.get("none")
    video = _video(tmp_path / "drive.mp4", frames=40)
    predictor = Predictor.from_checkpoint(ckpt)
    with small_disk(tmp_path / "disk", "64k") as disk:
        with pytest.raises(OutputWriteError, match="the disk is full"):
            predict_to_folder(predictor, open_source(video), disk / "out")
        for name in files_under(disk):  # each file there is whole: the CSV has every frame
            assert name == "out/predictions.csv", files_under(disk)
            assert len((disk / name).read_text().splitlines()) == 41
