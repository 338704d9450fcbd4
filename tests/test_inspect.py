"""The data set inspector (``steerlab.inspect``) on tiny folder-format recordings."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from helpers.commands import one_error_line, run_command
from helpers.folder_data import LENGTHS

from steerlab.data.camera import Crop
from steerlab.data.dataset_sources import FolderSource
from steerlab.data.frame_checks import check_images
from steerlab.data.inspection import (
    format_json,
    format_text,
    inspect_source,
    summarise,
    write_histogram,
)
from steerlab.data.readers.folder import read_folder_dataset
from steerlab.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def ramp_std(n: int, a: float = 30.0) -> float:
    """Population std of ``linspace(-a, a, n)``: sum_k (a (2k/(n-1) - 1))^2 / n."""
    return a * math.sqrt((n + 1) / (3 * (n - 1)))


def drop_column(frames_csv: Path, column: str) -> None:
    with open(frames_csv, newline="") as fh:
        rows = list(csv.reader(fh))
    j = rows[0].index(column)
    with open(frames_csv, "w", newline="") as fh:
        csv.writer(fh).writerows([r[:j] + r[j + 1 :] for r in rows])


def set_value(frames_csv: Path, line: int, column: str, text: str) -> None:
    """Overwrite ``column`` on (1-based) ``line`` of a frames.csv."""
    with open(frames_csv, newline="") as fh:
        rows = list(csv.reader(fh))
    rows[line - 1][rows[0].index(column)] = text
    with open(frames_csv, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)


@pytest.fixture
def rec(folder_dataset: Path) -> Path:
    """A recording of ``LENGTHS`` frames (the shared ``folder_dataset``)."""
    return folder_dataset


@pytest.fixture
def broken(rec: Path) -> tuple[Path, str, str]:
    """``rec`` with one steering value "abc" and one JPEG of garbage; the two messages."""
    frames = rec / "train" / "seq_00" / "frames.csv"
    set_value(frames, 5, "steering_deg", "abc")  # line 5 = frame 3
    jpeg = rec / "val" / "seq_00" / "images" / "000004.jpg"
    jpeg.write_bytes(b"\x00\x01 not a JPEG at all \xfe" * 10)
    val_frames = rec / "val" / "seq_00" / "frames.csv"
    return (
        rec,
        f"{frames}:5: steering_deg 'abc' is not a number",
        f"{jpeg}: cannot decode image (listed at {val_frames}:6)",
    )


# --------------------------------------------------------------------------- the library
def test_summarise_matches_hand_computed_values(rec):
    scan = read_folder_dataset(rec)
    s = summarise(scan, height=20, width=40, image_problems=check_images(scan), dataset="folder")
    train, val, test = (s["splits"][k] for k in ("train", "val", "test"))
    assert (train["sequences"], train["frames"]) == (2, 55)
    assert (val["sequences"], val["frames"]) == (1, 20)
    assert (test["sequences"], test["frames"]) == (1, 18)
    assert train["labelled"] and val["labelled"] and test["labelled"]

    # train: -linspace(-30, 30, 30) and +linspace(-30, 30, 25), both symmetric about 0
    st = train["steering_deg"]
    assert st["min"] == pytest.approx(-30) and st["max"] == pytest.approx(30)
    assert st["mean"] == pytest.approx(0, abs=1e-5)
    sum_sq = 30 * ramp_std(30) ** 2 + 25 * ramp_std(25) ** 2
    assert st["std"] == pytest.approx(math.sqrt(sum_sq / 55), rel=1e-5)
    assert st["std"] == pytest.approx(17.9624, abs=1e-3)
    assert val["steering_deg"]["std"] == pytest.approx(ramp_std(20), rel=1e-5)
    assert test["steering_deg"]["std"] == pytest.approx(ramp_std(18), rel=1e-5)
    # |steering| < 5: +-1.03, +-3.10 of the 30-frame ramp; 0, +-2.5 of the 25 (5.0 is not < 5)
    assert train["small_share"] == pytest.approx(7 / 55)

    # train/seq_00: fx=fy=60, cx=39.5, cy=19.5 at 80x40; resized by 0.5 to 40x20
    cx, cy = (39.5 + 0.5) * 0.5 - 0.5, (19.5 + 0.5) * 0.5 - 0.5  # 19.5, 9.5
    assert s["intrinsics"] == pytest.approx(
        {"fx": 30.0, "fy": 30.0, "cx": cx, "cy": cy, "width": 40, "height": 20}
    )
    assert s["cameras"] == 2  # fx 60 (seq_00 of every split) and fx 65 (train/seq_01)
    assert s["problems"] == []
    assert s["dataset"] == "folder" and s["root"] == str(rec)


def test_intrinsics_follow_the_crop_before_the_resize(rec):
    scan = read_folder_dataset(rec, crop=Crop(top=10, left=20))  # 60x30 kept
    intr = summarise(scan, height=15, width=30)["intrinsics"]
    # cx 39.5 - 20 = 19.5, cy 19.5 - 10 = 9.5, then both scales are 0.5
    assert intr == pytest.approx(
        {"fx": 30.0, "fy": 30.0, "cx": 9.5, "cy": 4.5, "width": 30, "height": 15}
    )


def test_unlabelled_and_partly_labelled_splits(rec):
    drop_column(rec / "test" / "seq_00" / "frames.csv", "steering_deg")
    drop_column(rec / "train" / "seq_01" / "frames.csv", "steering_deg")
    s = inspect_source(FolderSource(rec), height=20, width=40)
    test, train = s["splits"]["test"], s["splits"]["train"]
    assert test["labelled"] is False and test["steering_deg"] is None
    assert test["frames"] == 18
    # partly labelled: not "labelled", statistics over the labelled sequence's 30 frames
    assert train["labelled"] is False
    assert train["steering_frames"] == 30
    assert train["steering_deg"]["std"] == pytest.approx(ramp_std(30), rel=1e-5)
    # a train sequence without labels is a problem (never left out without a word); an
    # unlabelled test split is not
    frames = rec / "train" / "seq_01" / "frames.csv"
    assert [p.split(" (found")[0] for p in s["problems"]] == [
        f"{frames}:1: header lacks steering_deg, which a train sequence needs"
    ]
    text = format_text(s)
    assert "test: 1 sequence, 18 frames, unlabelled" in text
    assert "train: 2 sequences, 55 frames, partly labelled (1 of 2 sequences)" in text
    assert "(of 30 labelled frames)" in text


def test_problems_are_listed_with_file_and_line(broken):
    rec, bad_value, bad_jpeg = broken
    (rec / "test" / "seq_00").rename(rec.parent / "moved")  # the test split is now empty
    scan = read_folder_dataset(rec)
    s = summarise(scan, image_problems=check_images(scan))
    assert bad_value in s["problems"] and bad_jpeg in s["problems"]
    assert f"{rec / 'test'}: the test split is empty (no sequences)" in s["problems"]
    assert len(s["problems"]) == 3
    # the NaN is left out of the statistics
    train = s["splits"]["train"]
    assert train["frames"] == 55 and train["steering_frames"] == 54
    assert math.isfinite(train["steering_deg"]["std"])
    assert s["splits"]["test"] == {
        **s["splits"]["test"],
        "sequences": 0,
        "frames": 0,
        "labelled": False,
        "steering_deg": None,
    }
    # the reader's checks only: the undecodable JPEG is not found
    assert bad_jpeg not in summarise(scan)["problems"]
    json.loads(format_json(s))  # finite numbers only


def test_an_unreadable_label_file_is_a_problem_not_a_crash(rec):
    path = rec / "train" / "seq_00" / "frames.csv"
    path.write_bytes(bytes(range(128, 256)))  # not text at all
    s = inspect_source(FolderSource(rec), images=False)
    (problem,) = s["problems"]
    assert problem.startswith(f"{path}:1: header lacks image, timestamp_s")
    assert s["splits"]["train"]["sequences"] == 1  # the other sequence is still read


def test_no_sequences_and_bad_sizes(tmp_path):
    s = summarise(read_folder_dataset(tmp_path / "nowhere"))
    assert s["intrinsics"] is None and s["cameras"] == 0
    assert s["problems"] == [
        f"{tmp_path / 'nowhere'}: dataset root does not exist or is not a folder"
    ]
    assert "no sequences" in format_text(s)
    with pytest.raises(ConfigError, match="^width=0 is not valid"):
        summarise(read_folder_dataset(tmp_path / "nowhere"), height=66, width=0)


def test_histogram_is_skipped_without_labels(rec, tmp_path):
    for split, ns in LENGTHS.items():
        for j in range(len(ns)):
            drop_column(rec / split / f"seq_{j:02d}" / "frames.csv", "steering_deg")
    out = tmp_path / "h" / "hist.png"
    assert write_histogram(read_folder_dataset(rec), out) is None
    assert not out.exists()


# --------------------------------------------------------------------------- command line
def test_cli_json_is_one_object_and_the_histogram_is_written(tmp_path, broken):
    """The real command line, in a subprocess."""
    rec, bad_value, bad_jpeg = broken
    proc = run_command("inspect", tmp_path, "dataset=folder", f"dataset.root={rec}", "output=json")
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout)  # the whole of stdout is one JSON object
    assert set(out) == {"dataset", "splits", "intrinsics", "problems"}
    assert out["dataset"] == "folder"
    assert list(out["splits"]) == ["train", "val", "test"]
    for split in out["splits"].values():
        assert set(split) == {"sequences", "frames", "labelled", "steering_deg"}
        assert set(split["steering_deg"]) == {"min", "max", "mean", "std"}
    assert out["splits"]["train"]["frames"] == 55 and out["splits"]["val"]["sequences"] == 1
    assert out["splits"]["test"]["steering_deg"]["std"] == pytest.approx(ramp_std(18), rel=1e-5)
    # network size 200x66 from 80x40: fx 60 * 2.5, cx (39.5 + 0.5) * 2.5 - 0.5
    assert out["intrinsics"] == pytest.approx(
        {"fx": 150.0, "fy": 99.0, "cx": 99.5, "cy": 32.5, "width": 200, "height": 66}
    )
    assert bad_value in out["problems"] and bad_jpeg in out["problems"]
    (png,) = (tmp_path / "outputs" / "inspect").glob("*/steering_histogram.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"histogram: {png}" in proc.stderr
    assert not any((tmp_path / "cwd").iterdir())  # nothing in the user's folder


# the command's main() in this process (``cli``) from here on
def test_cli_text_lists_splits_and_problems(tmp_path, broken, cli):
    rec, bad_value, bad_jpeg = broken
    hist = tmp_path / "figs" / "dist.png"
    proc = cli(
        "inspect",
        "dataset=folder",
        f"dataset.root={rec}",
        f"histogram={hist}",
        "data.width=40",
        "data.height=20",
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = proc.stdout
    for line in (
        "dataset: folder",
        f"root: {rec}",
        "train: 2 sequences, 55 frames, labelled; steering (deg) min -30.00, max 30.00",
        "val: 1 sequence, 20 frames, labelled",
        "test: 1 sequence, 18 frames, labelled",
        "fx=30.000 fy=30.000 cx=19.500 cy=9.500 (px); 2 distinct cameras",
        "2 problems:",
        f"  {bad_value}",
        f"  {bad_jpeg}",
        f"histogram: {hist}",
    ):
        assert line in text
    assert hist.is_file()


def test_cli_unknown_dataset_and_bad_option_are_one_line_errors(cli):
    proc = cli("inspect", "dataset=nosuch")
    line = one_error_line(proc, "dataset='nosuch'")
    assert proc.stdout == ""
    assert line.startswith("steerlab: error: dataset='nosuch' is not valid; choose one of: ")
    assert {"folder", "sim"} <= set(line.split("choose one of: ")[1].split(", "))
    proc = cli("inspect", "dataset=folder", "dataset.root=x", "output=xml")
    assert one_error_line(proc, "output") == (
        "steerlab: error: output='xml' is not valid; choose one of: text, json"
    )
    assert proc.stdout == ""


def test_a_split_of_nan_labels_has_no_statistics(rec):
    scan = read_folder_dataset(rec)
    scan.splits["val"][0].steering_deg = np.full(20, np.nan, dtype=np.float32)
    val = summarise(scan)["splits"]["val"]
    assert val["labelled"] is True and val["steering_deg"] is None


def test_a_crop_that_leaves_nothing_is_a_problem(rec):
    scan = read_folder_dataset(rec, crop=Crop(top=40))  # the images are 40 rows high
    s = summarise(scan)
    assert s["intrinsics"] is None and s["cameras"] == 0
    assert len(s["problems"]) == 4
    assert s["problems"][0].startswith(f"{rec / 'train' / 'seq_00' / 'images'}: dataset.crop")
