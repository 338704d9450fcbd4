"""Faults a real run hits: a full disk (a checkpoint or a cache that cannot be written), an
unwritable output folder; and the data set's root is never written to."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import mlflow
import numpy as np
import pytest
from helpers.commands import one_error_line, run_command
from helpers.configs import compose_config
from helpers.folder_data import make_folder_dataset

from steerlab.errors import OutputWriteError, exit_on_user_error, write_error

MB = 1 << 20


def _runs(root: Path) -> list:
    client = mlflow.MlflowClient(f"sqlite:///{root}/outputs/mlflow.db")
    exp = client.get_experiment_by_name("train")
    return client.search_runs([exp.experiment_id]) if exp else []


def _one_error_line(stderr: str) -> str:
    assert "Traceback" not in stderr, stderr[-3000:]
    (line,) = [x for x in stderr.splitlines() if x.startswith("steerlab: error:")]
    return line


def test_write_error_names_the_file_the_reason_and_the_promise():
    exc = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    msg = str(write_error(exc, "/runs/x/checkpoints/last.ckpt", "the checkpoint"))
    assert msg.startswith("could not write the checkpoint /runs/x/checkpoints/last.ckpt: ")
    assert "the disk is full (No space left on device)" in msg
    assert "nothing half-written was kept" in msg
    msg = str(write_error(exc, "/c", "the frame cache under paths.cache_dir="))
    assert msg.startswith("could not write the frame cache under paths.cache_dir=/c: ")


def test_a_failed_write_in_a_command_is_one_line(capsys):
    with pytest.raises(SystemExit) as stop, exit_on_user_error():
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), "/data/out.csv")
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("steerlab: error: could not write /data/out.csv: the file system is")
    with pytest.raises(FileNotFoundError), exit_on_user_error():  # not a write: a bug, raised
        raise FileNotFoundError(errno.ENOENT, "gone", "/x")


def test_full_disk_while_building_the_cache_keeps_no_half_written_cache(tmp_path, monkeypatch):
    from steerlab.data import cache as cache_module
    from steerlab.data.dataset_sources import FolderSource

    root = make_folder_dataset(tmp_path / "rec", {"train": [6], "val": [4], "test": [4]})
    source = FolderSource(root)
    scan = source.scan()

    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(cache_module.os, "posix_fallocate", full)
    with pytest.raises(OutputWriteError) as err:
        cache_module.build_frame_cache(
            scan, source.identity(scan), tmp_path / "cache", progress=False
        )
    assert "paths.cache_dir=" in str(err.value) and "the disk is full" in str(err.value)
    assert list((tmp_path / "cache").iterdir()) == []  # no temporary or final folder left
    monkeypatch.undo()
    cache = cache_module.build_frame_cache(scan, source.identity(scan), tmp_path / "cache")
    assert cache.frames.shape[0] == 14


@pytest.mark.slow
def test_checkpoint_that_does_not_fit_stops_the_run_and_leaves_no_partial_file(tmp_path, sim_root):
    # 16 MiB: the data, cache (8 MB) and MLflow store fit, a checkpoint (~30 MB) does not
    run = run_command(
        "train",
        tmp_path,
        "debug=smoke",
        f"dataset.root={sim_root}",
        timeout=600,
        max_file_bytes=16 * MB,
    )
    assert run.returncode == 2
    line = _one_error_line(run.stderr)
    assert "could not write the checkpoint " in line and "the file size limit is reached" in line
    assert "nothing half-written was kept" in line and "resume=true" in line
    (folder,) = (tmp_path / "outputs" / "runs").iterdir()
    assert list((folder / "checkpoints").iterdir()) == []  # no partial or temporary file
    (r,) = _runs(tmp_path)
    assert r.info.status == "FAILED"
    assert '"status": "failed"' in (folder / "run_state.json").read_text()


@pytest.mark.slow
def test_cache_that_does_not_fit_is_not_kept_and_the_next_run_builds_it_whole(tmp_path, sim_root):
    cache_dir = tmp_path / "cache"
    args = ("debug=smoke", f"dataset.root={sim_root}", f"paths.cache_dir={cache_dir}")
    run = run_command("train", tmp_path, *args, timeout=600, max_file_bytes=2 * MB)
    assert run.returncode == 2
    line = _one_error_line(run.stderr)
    assert f"could not write the frame cache under paths.cache_dir={cache_dir}" in line
    assert list(cache_dir.iterdir()) == []
    assert _runs(tmp_path) == []  # stopped with the data, before any MLflow run

    again = run_command("train", tmp_path, *args, timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    (built,) = cache_dir.iterdir()
    frames = np.load(built / "frames.npy", mmap_mode="r")
    assert frames.shape[1:] == (3, 66, 200) and frames[-1].any()  # complete to the last frame


@pytest.mark.parametrize("multirun", [False, True])
def test_unwritable_output_folder_is_one_message(tmp_path, cli, multirun):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    extra = ["-m"] if multirun else []
    run = cli("train", *extra, "debug=smoke", f"paths.root_dir={blocker}")
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    line = one_error_line(run, key, "paths.root_dir")
    assert line.startswith(f"steerlab: error: {key}={blocker}/outputs/")
    assert "a part of the path is a file, not a folder" in line


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    return {
        str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(root.rglob("*"))
    }


@pytest.mark.slow
def test_training_never_writes_into_the_dataset_root(tmp_path):
    root = make_folder_dataset(
        tmp_path / "recording", {"train": [30, 25], "val": [20], "test": [18]}
    )
    before = _tree(root)
    run = run_command(
        "train",
        tmp_path,
        "debug=smoke",
        "dataset=folder",
        f"dataset.root={root}",
        f"paths.root_dir={tmp_path / 'work'}",
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert _tree(root) == before
    caches = list((tmp_path / "work" / "outputs" / "cache").iterdir())
    assert len(caches) == 1 and (caches[0] / "frames.npy").is_file()


@pytest.mark.parametrize("command", ["export", "drive"])
def test_a_required_option_left_out_is_named(cli, command):
    line = one_error_line(cli(command), "ckpt")
    assert line == "steerlab: error: ckpt is required: pass ckpt=VALUE"


def test_two_runs_started_in_the_same_second_get_their_own_folders(tmp_path):
    from steerlab.cli.hydra_callbacks import CheckRunFolder

    folders = []
    for _ in range(3):  # the same ${now:...} second: the same configured folder each time
        overrides = [f"paths.root_dir={tmp_path}", "hydra.run.dir=${paths.outputs_dir}/r"]
        cfg = compose_config("train", overrides)
        cfg.hydra.overrides.hydra = []  # as if the folder came from the default pattern
        CheckRunFolder()._claim(cfg, "hydra.run.dir")
        folders.append(Path(cfg.hydra.run.dir).name)
    assert folders == ["r", "r_2", "r_3"]
