"""The test split beside its reference rows (``steerlab.evaluation.split_scores``): the expert
ceiling from a folder data set's ``expert_deg`` column (read by the folder reader, kept by the
``Sequence`` and the frame cache), the share of the zero-to-ceiling gap, per-world scores, and
the training output's lines (``steerlab.training.artifacts.results_text``).

The data: two test sequences of 18 and 10 frames, labels ``linspace(-30, 30, n)`` (2 frames of
each within 5 deg of 0), the expert's command = label + 6 deg on every 4th frame (frame numbers
0, 4, 8, ...) and label + 1 deg elsewhere (5 + 3 of the 28 frames off by 6), the model's
prediction = label + 2 deg on even frames and + 8 deg on odd ones (14 of 28 within 5 deg). By
hand: ceiling acc@5 = 20/28 = 5/7, MAE = (20 * 1 + 8 * 6) / 28 = 17/7 deg; all-zeros acc@5 =
4/28 = 1/7; model acc@5 = 1/2, MAE = 5 deg; share of the acc@5 gap = (1/2 - 1/7) / (5/7 - 1/7)
= 5/8.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from helpers.folder_data import make_folder_dataset

from steerlab.data.datamodule import SteeringDataModule
from steerlab.data.dataset_sources import FolderSource
from steerlab.data.readers.folder import read_folder_dataset
from steerlab.evaluation.predictions import write_per_sequence_csv
from steerlab.evaluation.split_scores import gap_closed, score_split
from steerlab.runs.contract import gap_metric_name, mlflow_metric_name, split_metric_name
from steerlab.training.artifacts import results_text

LENGTHS = {"train": [12], "val": [8], "test": [18, 10]}


def expert_command(split: str, j: int, labels: np.ndarray) -> np.ndarray:
    """The expert's command of the module docstring: label + 6 deg on every 4th frame, + 1
    deg elsewhere."""
    return labels + np.where(np.arange(labels.size) % 4 == 0, 6.0, 1.0)


def datamodule(root: Path, tmp_path: Path, on_bad_frame: str = "error") -> SteeringDataModule:
    dm = SteeringDataModule(
        FolderSource(root, on_bad_frame), tmp_path / "cache", height=20, width=40, progress=False
    )
    dm.prepare_data()
    dm.setup("fit")
    return dm


def module_predictions(dm: SteeringDataModule) -> list:
    """The test predictions as ``SteeringModule.predictions["test"]`` keeps them: (segment,
    frame numbers in the reader's sequence, target, prediction = label + 2 deg on even frames,
    + 8 deg on odd ones)."""
    items = []
    for sid in dm.cache.split("test"):
        e = dm.cache.sequences[sid]
        frames = np.arange(e.length) + e.first_frame
        target = dm.cache.steering_deg[e.start : e.start + e.length].copy()
        items.append((sid, frames, target, target + np.where(frames % 2 == 0, 2.0, 8.0)))
    return items


# --------------------------------------------------------------------------- the formula
def test_gap_closed_against_hand_computed_values():
    # acc@5 (higher is better): halfway from 60 % to 100 %
    assert gap_closed(0.8, 0.6, 1.0) == pytest.approx(0.5)
    assert gap_closed(0.6, 0.6, 1.0) == 0.0  # at the baseline
    assert gap_closed(1.0, 0.6, 1.0) == pytest.approx(1.0)  # at the ceiling
    assert gap_closed(0.5, 0.6, 1.0) == pytest.approx(-0.25)  # below the baseline
    # MAE (lower is better): the same formula is positive when the model's MAE is lower:
    # (2 - 4) / (0.5 - 4) = 4 / 7
    assert gap_closed(2.0, 4.0, 0.5) == pytest.approx(4 / 7)
    assert gap_closed(5.0, 4.0, 0.5) == pytest.approx(-2 / 7)
    # no gap, or no value: undefined
    assert math.isnan(gap_closed(0.7, 0.6, 0.6))
    assert math.isnan(gap_closed(math.nan, 0.6, 1.0))


def test_metric_names_have_one_home():
    assert split_metric_name("acc@5") == "test/acc@5"
    assert split_metric_name("acc@5", world="highway") == "test/highway/acc@5"
    assert split_metric_name("mae", reference="zero") == "baseline_zero/test/mae"
    assert split_metric_name("acc@5", reference="ceiling") == "baseline_ceiling/test/acc@5"
    assert split_metric_name("mae", "test", "rural", "ceiling") == "baseline_ceiling/test/rural/mae"
    assert gap_metric_name("acc@5") == "gap_closed/test/acc@5"
    assert gap_metric_name("mae", world="urban") == "gap_closed/test/urban/mae"
    assert mlflow_metric_name(gap_metric_name("acc@5")) == "gap_closed/test/acc_at_5"


# --------------------------------------------------------------------------- the ceiling
def test_ceiling_from_a_folder_data_set_with_expert_deg(tmp_path):
    root = make_folder_dataset(tmp_path / "rec", LENGTHS, expert=expert_command)
    dm = datamodule(root, tmp_path)
    assert dm.cache.expert_deg is not None and dm.cache.expert_deg.shape == (12 + 8 + 18 + 10,)
    scores = score_split("test", module_predictions(dm), dm.cache)
    s = scores.overall
    assert s.frames == 28 and scores.missing_expert == 0
    assert s.ceiling["acc@5"] == pytest.approx(5 / 7)
    assert s.ceiling["mae"] == pytest.approx(17 / 7, abs=1e-4)
    assert s.zeros["acc@5"] == pytest.approx(1 / 7)
    assert s.model["acc@5"] == pytest.approx(0.5)
    assert s.model["mae"] == pytest.approx(5.0, abs=1e-4)
    assert s.gap["acc@5"] == pytest.approx(5 / 8)
    assert s.gap["mae"] == pytest.approx(
        (5.0 - s.zeros["mae"]) / (17 / 7 - s.zeros["mae"]), abs=1e-4
    )
    logged = scores.metrics()
    assert logged["baseline_ceiling/test/acc@5"] == pytest.approx(5 / 7)
    assert logged["baseline_zero/test/acc@5"] == pytest.approx(1 / 7)
    assert logged["gap_closed/test/acc@5"] == pytest.approx(5 / 8)
    assert "gap_closed/test/mae" in logged
    assert "test/acc@5" not in logged  # the module's own metric, logged by Lightning
    assert not [k for k in logged if k.count("/") > 2]  # one world: no per-world names
    text = results_text("run-a", scores)
    (row,) = [line for line in text.splitlines() if line.startswith("expert ceiling ")]
    assert "71.4%" in row and "2.43" in row  # 5/7, 17/7 deg
    assert "share of the gap from the all-zeros baseline to the expert ceiling closed: " in text
    assert "acc@5 62.5%" in text


def test_ceiling_follows_the_frames_of_a_skipped_segment(tmp_path):
    # a broken image splits a test sequence into segments: the cache still finds each
    # frame's expert command by its frame number in the reader's sequence
    root = make_folder_dataset(tmp_path / "rec", LENGTHS, expert=expert_command)
    (root / "test" / "seq_00" / "images" / "000005.jpg").write_bytes(b"not a jpeg")
    dm = datamodule(root, tmp_path, on_bad_frame="skip")
    segments = [dm.cache.sequences[i] for i in dm.cache.split("test")]
    assert [(e.first_frame, e.length) for e in segments] == [(0, 5), (6, 12), (0, 10)]
    for sid, frames, target, _ in module_predictions(dm):
        offset = dm.cache.expert_of(sid, frames) - target
        np.testing.assert_allclose(offset, np.where(frames % 4 == 0, 6.0, 1.0), atol=1e-4)


def test_no_expert_column_gives_no_ceiling_row(folder_datamodule):
    dm = folder_datamodule()
    assert dm.cache.expert_deg is None
    scores = score_split("test", module_predictions(dm), dm.cache)
    assert scores.overall.ceiling is None and scores.overall.gap == {}
    assert scores.missing_expert == 0 and scores.worlds == {}
    logged = scores.metrics()
    assert sorted(logged) == sorted(
        split_metric_name(k, reference="zero") for k in scores.overall.zeros
    )
    text = results_text("run-a", scores)
    assert "all-zeros baseline" in text
    assert "ceiling" not in text and "gap" not in text and "expert_deg" not in text


def test_expert_deg_on_some_frames_only_gives_no_ceiling_and_says_why(tmp_path):
    # the second test sequence has no column, one frame of the first an empty cell
    def partial(split, j, labels):
        if (split, j) == ("test", 1):
            return None
        column = list(expert_command(split, j, labels))
        if split == "test":
            column[3] = ""
        return column

    root = make_folder_dataset(tmp_path / "rec", LENGTHS, expert=partial)
    scan = read_folder_dataset(root)
    assert scan.problems == []  # an empty cell is a frame without a value, not a problem
    first = next(s for s in scan.splits["test"] if s.name == "test/seq_00")
    assert np.isnan(first.expert_deg[3]) and np.isfinite(np.delete(first.expert_deg, 3)).all()
    dm = datamodule(root, tmp_path)
    scores = score_split("test", module_predictions(dm), dm.cache)
    assert scores.overall.ceiling is None and scores.missing_expert == 11  # 1 + 10 frames
    assert not [k for k in scores.metrics() if "ceiling" in k or "gap" in k]
    text = results_text("run-a", scores)
    assert "no expert ceiling: 11 of 28 labelled test frames have no expert_deg" in text


# --------------------------------------------------------------------------- per world
def test_scores_per_world_when_the_test_split_mixes_worlds(tmp_path):
    worlds = {"train": ["rural"], "val": ["urban"], "test": ["highway", "rural"]}
    root = make_folder_dataset(tmp_path / "rec", LENGTHS, expert=expert_command, worlds=worlds)
    scan = read_folder_dataset(root)
    assert scan.splits["test"][0].metadata == {"sim": {"scenario": "highway"}}
    dm = datamodule(root, tmp_path)
    assert [dm.cache.sequences[i].metadata for i in dm.cache.split("test")] == [
        {"sim": {"scenario": "highway"}},
        {"sim": {"scenario": "rural"}},
    ]
    scores = score_split("test", module_predictions(dm), dm.cache)
    assert sorted(scores.worlds) == ["highway", "rural"]
    highway, rural = scores.worlds["highway"], scores.worlds["rural"]
    assert (highway.frames, rural.frames) == (18, 10)
    # the ceiling: 5 of 18 and 3 of 10 frames off by 6 deg; zeros: 2 frames of each near 0
    assert highway.ceiling["acc@5"] == pytest.approx(13 / 18)
    assert rural.ceiling["acc@5"] == pytest.approx(7 / 10)
    assert rural.zeros["acc@5"] == pytest.approx(2 / 10)
    assert highway.model["acc@5"] == pytest.approx(0.5)
    logged = scores.metrics()
    assert logged["test/highway/acc@5"] == pytest.approx(0.5)
    assert logged["baseline_zero/test/highway/acc@5"] == pytest.approx(2 / 18)
    assert logged["baseline_ceiling/test/rural/acc@5"] == pytest.approx(7 / 10)
    assert logged["gap_closed/test/rural/acc@5"] == pytest.approx((0.5 - 0.2) / (0.7 - 0.2))
    assert "baseline_ceiling/test/highway/mae" in logged and "test/rural/mae" in logged
    text = results_text("run-a", scores)
    assert "Test split by world (2 worlds):" in text
    table = text[text.index("Test split by world") :].splitlines()
    assert table[1].split()[:4] == ["world", "frames", "acc@5", "acc@5"]
    assert [line.split()[:2] for line in table[3:]] == [
        ["highway", "18"],
        ["rural", "10"],
        ["all", "28"],
    ]
    assert table[4].split()[2:6] == ["50.0%", "20.0%", "70.0%", "60.0%"]


def test_per_sequence_csv_names_the_scenario_when_known(tmp_path):
    rows = [("test/seq_00", np.arange(3), np.zeros(3), np.ones(3))]
    plain = write_per_sequence_csv(rows, {}, tmp_path / "plain.csv")
    assert "scenario" not in plain.read_text().splitlines()[0].split(",")
    path = write_per_sequence_csv(
        rows, {}, tmp_path / "worlds.csv", scenarios={"test/seq_00": "urban"}
    )
    lines = list(csv.DictReader(path.read_text().splitlines()))
    assert lines[0]["scenario"] == "urban" and lines[0]["mae_deg"] == "1.000"
