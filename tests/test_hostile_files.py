"""Hostile and damaged files, and numbers that make no sense, where they enter: each is refused
(or, where the issue says so, accepted) with one line naming the file, row or option and what
to do; nothing is dropped without a word."""

from __future__ import annotations

import csv
import json
import os
import sqlite3
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers.commands import one_error_line, run_command
from helpers.folder_data import make_folder_dataset
from helpers.small_disk import files_under, small_disk
from mlflow.exceptions import MlflowException

from steerlab.cli.argv import quote_plain_values
from steerlab.data.cache import build_frame_cache
from steerlab.data.calibration import read_calibration
from steerlab.data.dataset_sources import FolderSource
from steerlab.data.inspection import inspect_source
from steerlab.errors import ConfigError, DataError, OutputWriteError
from steerlab.files import write_manifest
from steerlab.files.atomic import HOST_TAG
from steerlab.files.manifest import ManifestMismatch, check_manifest
from steerlab.inference.export import abs_error, export_checkpoint
from steerlab.inference.pyfunc import MAX_REQUEST_FRAMES, SteeringPythonModel
from steerlab.runs import tracking
from steerlab.runs.checkpoints import load_steering_checkpoint
from steerlab.runs.fingerprints import fingerprint_hash
from steerlab.runs.resume import find_resume_point, write_run_state
from steerlab.sim.sim_source import SimSource

TINY_SIM = {"n_train": 2, "n_val": 1, "n_test": 1, "frames_per_sequence": 12, "workers": 1}


# ---------------------------------------------------------------- checkpoints
@pytest.mark.parametrize(
    "content", [os.urandom(4096), b"a: 1\nb: [1, 2]\n", b"\x00\x00\x00 ftypisom"]
)
def test_a_file_that_is_no_checkpoint_is_named_as_such_not_as_code(tmp_path, content):
    path = tmp_path / "model.ckpt"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match="not a PyTorch checkpoint file") as info:
        load_steering_checkpoint(path)
    assert "run code" not in str(info.value)


def test_a_checkpoint_with_wrong_hyper_parameters_is_one_line(tmp_path):
    path = tmp_path / "odd.ckpt"
    torch.save(
        {"state_dict": {}, "hyper_parameters": {"net": {"no_such": 1}, "preprocess": {}}}, path
    )
    with pytest.raises(ConfigError, match="do not make a SteeringNet"):
        load_steering_checkpoint(path)


def _nan_checkpoint(tiny_checkpoints, tmp_path) -> Path:
    good, _ = tiny_checkpoints.get("none")
    ckpt = torch.load(good, weights_only=True)
    name = next(k for k, v in ckpt["state_dict"].items() if v.is_floating_point())
    ckpt["state_dict"][name] = torch.full_like(ckpt["state_dict"][name], float("nan"))
    torch.save(ckpt, tmp_path / "nan.ckpt")
    return tmp_path / "nan.ckpt"


def test_nan_weights_are_refused_on_load_by_predict_drive_and_export(tmp_path, tiny_checkpoints):
    bad = _nan_checkpoint(tiny_checkpoints, tmp_path)
    with pytest.raises(ConfigError, match=r"holds \d+ NaN or infinite values"):
        load_steering_checkpoint(bad)
    run = run_command("export", tmp_path, f"ckpt={bad}", "formats=[torchscript]")
    one_error_line(run, "NaN or infinite", str(bad))


def test_the_export_check_does_not_read_a_nan_as_exact():
    ref = torch.zeros(3)
    assert abs_error(torch.tensor([0.0, float("nan"), 0.0]), ref) == float("inf")
    assert abs_error(torch.tensor([0.0, 0.5, 0.0]), ref) == 0.5


def test_resume_over_a_truncated_last_checkpoint_is_one_line(tmp_path, tiny_checkpoints):
    good, _ = tiny_checkpoints.get("none")
    folder = tmp_path / "runs" / "a"
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "checkpoints" / "last.ckpt").write_bytes(good.read_bytes()[:5000])
    config = {"seed": 0}
    write_run_state(folder, status="failed", fingerprint=fingerprint_hash(config), config=config)
    with pytest.raises(ConfigError, match=r"resume=.*last\.ckpt: not a PyTorch checkpoint file"):
        find_resume_point(True, tmp_path, config)


def test_export_without_the_export_extra_names_it(tmp_path, tiny_checkpoints, monkeypatch):
    ckpt, _ = tiny_checkpoints.get("none")
    real = __import__("importlib.util").util.find_spec
    monkeypatch.setattr(
        "importlib.util.find_spec",
        lambda name, *a: None if name == "onnxscript" else real(name, *a),
    )
    with pytest.raises(
        ConfigError, match=r"missing: onnxscript\): pip install 'steerlab\[export\]'"
    ):
        export_checkpoint(ckpt, tmp_path / "out", ["onnx"])
    assert not (tmp_path / "out" / "export.json").exists()


# ---------------------------------------------------------------- labels and calibrations
def _rewrite_cell(frames: Path, row: int, column: str, value: str) -> None:
    rows = list(csv.reader(frames.open()))
    rows[row][rows[0].index(column)] = value
    with frames.open("w", newline="") as f:
        csv.writer(f).writerows(rows)


@pytest.mark.parametrize("value", ["1e6", "1e308"])
def test_an_absurd_label_is_named_with_its_file_line_and_value(tmp_path, value):
    root = make_folder_dataset(tmp_path / "rec", {"train": [10], "val": [6], "test": [6]})
    frames = root / "train" / "seq_00" / "frames.csv"
    _rewrite_cell(frames, 3, "steering_deg", value)
    summary = inspect_source(FolderSource(root), height=20, width=40)
    (problem,) = summary["problems"]
    assert (
        problem.startswith(f"{frames}:4: steering ")
        and "beyond the steering-wheel range" in problem
    )
    assert ("1e+06" if value == "1e6" else "inf") in problem


def test_a_train_sequence_without_labels_is_an_error_or_counted_when_skipped(tmp_path):
    root = make_folder_dataset(tmp_path / "rec", {"train": [10, 8], "val": [6], "test": [6]})
    frames = root / "train" / "seq_01" / "frames.csv"
    rows = list(csv.reader(frames.open()))
    col = rows[0].index("steering_deg")
    with frames.open("w", newline="") as f:
        csv.writer(f).writerows([r[:col] + r[col + 1 :] for r in rows])
    source = FolderSource(root)
    scan = source.scan()
    with pytest.raises(DataError, match="header lacks steering_deg, which a train sequence needs"):
        build_frame_cache(scan, source.identity(scan), tmp_path / "cache", 20, 40, progress=False)
    cache = build_frame_cache(
        scan, source.identity(scan), tmp_path / "cache", 20, 40, on_bad_frame="skip", progress=False
    )
    assert cache.dropped_frames == 8 and len(cache.split("train")) == 1


def test_a_bom_is_accepted_and_a_truncated_jpeg_is_named(tmp_path):
    root = make_folder_dataset(tmp_path / "rec", {"train": [10], "val": [6], "test": [6]})
    frames = root / "train" / "seq_00" / "frames.csv"
    frames.write_bytes(b"\xef\xbb\xbf" + frames.read_bytes())
    jpeg = root / "val" / "seq_00" / "images" / "000002.jpg"
    jpeg.write_bytes(jpeg.read_bytes()[: jpeg.stat().st_size // 3])
    summary = inspect_source(FolderSource(root), height=20, width=40)
    (problem,) = summary["problems"]
    assert problem.startswith(f"{jpeg}: truncated image")


def test_a_principal_point_outside_the_image_is_refused(tmp_path):
    path = tmp_path / "cal.yaml"
    path.write_text("fx: 200\nfy: 200\ncx: 640\ncy: 80\nwidth: 320\nheight: 160\n")
    with pytest.raises(
        DataError, match=r"cal\.yaml: the principal point \(cx=640, cy=80\) is outside"
    ):
        read_calibration(path)


# ---------------------------------------------------------------- manifests
def test_a_manifest_names_a_truncated_or_missing_file(tmp_path):
    (tmp_path / "a.csv").write_text("x,y\n1,2\n")
    (tmp_path / "b.bin").write_bytes(b"0" * 100)
    write_manifest(tmp_path)
    check_manifest(tmp_path)
    (tmp_path / "a.csv").write_text("x,y\n1,3\n")  # same size, other bytes
    with pytest.raises(ManifestMismatch, match="a.csv: its content differs"):
        check_manifest(tmp_path)
    (tmp_path / "a.csv").write_text("x,y\n")
    with pytest.raises(ManifestMismatch, match="a.csv: 4 bytes, the manifest says 8"):
        check_manifest(tmp_path)


def test_generated_data_cut_short_is_generated_again(tmp_path):
    source = SimSource(tmp_path / "sim", sim=TINY_SIM)
    source.progress = False
    source.prepare()
    frames = next(source.root.glob("train/*/frames.csv"))
    whole = frames.read_text()
    frames.write_text("".join(whole.splitlines(keepends=True)[:5]))  # cut at a row
    # a killed generation's (pid 999999 runs nowhere here), and another host's (kept: its
    # writer may run there)
    stale = source.base / f".{source.root.name}.tmp-999999-{HOST_TAG}-deadbeef"
    foreign = source.base / f".{source.root.name}.tmp-999999-0ther0-deadbeef"
    foreign.mkdir()
    stale.mkdir()
    source.prepare()
    assert frames.read_text() == whole and not stale.exists() and foreign.exists()


def test_a_truncated_frame_cache_is_rebuilt(tmp_path):
    root = make_folder_dataset(tmp_path / "rec", {"train": [10], "val": [6], "test": [6]})
    source = FolderSource(root)
    scan = source.scan()
    args = (scan, source.identity(scan), tmp_path / "cache", 20, 40)
    first = build_frame_cache(*args, progress=False)
    frames = np.array(first.frames)
    npy = first.path / "frames.npy"
    os.truncate(npy, npy.stat().st_size // 2)
    again = build_frame_cache(*args, progress=False)
    assert np.array_equal(np.array(again.frames), frames)


# ---------------------------------------------------------------- the command line and stores
def test_paths_hydra_cannot_read_are_taken_as_they_are():
    assert quote_plain_values(["source=/data/vidéo (1).mp4", "loss=mae", "fusion=none,input"]) == [
        "source='/data/vidéo (1).mp4'",
        "loss=mae",
        "fusion=none,input",
    ]


def test_a_read_only_root_is_one_line(tmp_path):
    with small_disk(tmp_path / "ro", "1m", read_only=True) as ro:
        run = run_command("inspect", tmp_path, root=ro)
        one_error_line(
            run, f"cannot write the outputs folder {ro}/outputs", "read-only", "STEERLAB_ROOT"
        )


def test_a_damaged_mlflow_store_is_one_line_in_report_and_train(tmp_path):
    (tmp_path / "outputs").mkdir()
    (tmp_path / "outputs" / "mlflow.db").write_bytes(os.urandom(5000))
    report = run_command("report", tmp_path, "experiment=table1")
    one_error_line(report, "not an SQLite database", "mlflow.db aside")
    train = run_command("train", tmp_path, "debug=smoke")
    assert train.returncode == 2 and "Traceback" not in train.stderr
    assert "not an SQLite database" in train.stderr.splitlines()[-1]
    assert not (tmp_path / "outputs" / "data").exists()  # refused before any data


def test_a_locked_mlflow_store_is_one_line(tmp_path, monkeypatch):
    db = tmp_path / "mlflow.db"
    holder = sqlite3.connect(db, check_same_thread=False)
    holder.execute("CREATE TABLE t (x)")
    holder.execute("BEGIN EXCLUSIVE")
    monkeypatch.setattr(tracking, "STORE_LOCK_TIMEOUT_S", 0.2)
    try:
        with pytest.raises(ConfigError, match="locked by another process"):
            tracking.check_sqlite_store(f"sqlite:///{db}")
    finally:
        holder.rollback()
        holder.close()
    tracking.check_sqlite_store(f"sqlite:///{db}")  # free again


def test_the_disk_filling_during_simulation_names_the_data_set(tmp_path):
    with small_disk(tmp_path / "disk", "256k") as disk:
        source = SimSource(disk / "sim", sim=TINY_SIM)
        source.progress = False
        with pytest.raises(
            OutputWriteError, match="could not write the simulated data set .*the disk is full"
        ):
            source.prepare()
        assert files_under(disk) == []


# ---------------------------------------------------------------- serving
def _served(tiny_checkpoints, fusion: str) -> SteeringPythonModel:
    model = SteeringPythonModel()
    model.net, model.contract = load_steering_checkpoint(tiny_checkpoints.get(fusion)[0])
    return model


def test_the_served_model_answers_a_bad_input_with_one_json_message(tiny_checkpoints):
    model = _served(tiny_checkpoints, "input")
    frames = np.zeros((2, 160, 320, 3), np.uint8)
    camera = np.array([np.nan, 200.0, 160.0, 80.0, 320.0, 160.0])
    with pytest.raises(MlflowException) as info:
        model.predict(None, {"frames": frames, "camera": camera})
    assert info.value.get_http_status_code() == 400
    body = json.loads(info.value.serialize_as_json())
    assert "stack_trace" not in body and "Traceback" not in json.dumps(body)
    assert body["error_code"] == "INVALID_PARAMETER_VALUE" and "finite" in body["message"]


def test_the_served_model_refuses_a_batch_over_its_limit_with_413(tiny_checkpoints):
    model = _served(tiny_checkpoints, "none")
    frames = np.zeros((MAX_REQUEST_FRAMES + 1, 160, 320, 3), np.uint8)
    with pytest.raises(MlflowException) as info:
        model.predict(None, {"frames": frames})
    assert info.value.get_http_status_code() == 413
    assert (
        f"the limit is {MAX_REQUEST_FRAMES}"
        in json.loads(info.value.serialize_as_json())["message"]
    )
    ok = model.predict(None, {"frames": frames[:MAX_REQUEST_FRAMES]})
    assert ok.shape == (MAX_REQUEST_FRAMES,) and np.isfinite(ok).all()


def test_a_folder_data_set_steerlab_wrote_and_that_changed_since_is_named(tmp_path):
    source = SimSource(tmp_path / "sim", sim=TINY_SIM)
    source.progress = False
    source.prepare()
    frames = next(source.root.glob("val/*/frames.csv"))
    frames.write_text(frames.read_text()[:200])
    with pytest.raises(DataError, match=r"dataset.root=.*: the data set changed since steerlab"):
        FolderSource(source.root).scan()


def test_an_export_that_fails_half_way_leaves_no_file_under_a_final_name(
    tmp_path, tiny_checkpoints, monkeypatch
):
    ckpt, _ = tiny_checkpoints.get("none")

    def dies(*args, **kwargs):
        raise RuntimeError("killed while checking")

    monkeypatch.setattr("steerlab.inference.export.max_errors", dies)
    with pytest.raises(RuntimeError, match="killed while checking"):
        export_checkpoint(ckpt, tmp_path / "out", ["torchscript"])
    assert files_under(tmp_path / "out") == []
