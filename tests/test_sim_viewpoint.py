"""Viewpoint augmentation of the simulator's train data (steerlab.sim.viewpoint)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
import yaml

from steerlab.errors import ConfigError
from steerlab.sim import (
    Pose,
    SimConfig,
    draw_viewpoint,
    generate_dataset,
    sequence_seed,
    shifted_pose,
    simulate_sequence,
    viewpoint_frames,
)
from steerlab.sim.viewpoint import POSE_COLUMNS, VIEWPOINT_COLUMNS

TINY = {"n_train": 2, "n_val": 1, "n_test": 1, "frames_per_sequence": 12}


@pytest.fixture(scope="module")
def driven():
    cfg = SimConfig.smoke(seed=7)
    seed = sequence_seed(7, "train", 0)
    world, cols, poses = simulate_sequence(cfg, seed)
    return world, cols, poses


def _copy(driven, shift_m: float, yaw_deg: float):
    world, cols, poses = driven
    n = len(poses)
    return viewpoint_frames(world, cols, poses, [shift_m] * n, [yaw_deg] * n)


def _label_change(driven, shift_m: float, yaw_deg: float) -> list[float]:
    cols = driven[1]
    copy, _ = _copy(driven, shift_m, yaw_deg)
    return [a - b for a, b in zip(copy["steering_deg"], cols["steering_deg"], strict=True)]


# --------------------------------------------------------------------------- pose and label
def test_shifted_pose_signs():
    # heading 0 = east; the world's y points south, which is the right of an east-facing car
    q = shifted_pose(Pose(10.0, 5.0, 0.0), 1.5, 4.0)
    assert q.x_m == pytest.approx(10.0) and q.y_m == pytest.approx(6.5)
    assert q.heading_rad == pytest.approx(math.radians(4.0))
    q = shifted_pose(Pose(0.0, 0.0, math.pi / 2), -2.0, 0.0)  # facing south: right is west
    assert q.x_m == pytest.approx(2.0) and q.y_m == pytest.approx(0.0, abs=1e-12)


def test_left_shift_labels_right_and_right_shift_left(driven):
    assert min(_label_change(driven, -0.5, 0.0)) > 1.0
    assert max(_label_change(driven, 0.5, 0.0)) < -1.0
    copy, _ = _copy(driven, -0.5, 0.0)
    offsets = zip(copy["lateral_offset_m"], driven[1]["lateral_offset_m"], strict=True)
    assert all(a - b == pytest.approx(-0.5, abs=0.01) for a, b in offsets)


def test_right_yaw_gives_a_left_correction(driven):
    assert max(_label_change(driven, 0.0, 3.0)) < -1.0
    assert min(_label_change(driven, 0.0, -3.0)) > 1.0
    copy, _ = _copy(driven, 0.0, 3.0)
    herr = zip(copy["heading_error_deg"], driven[1]["heading_error_deg"], strict=True)
    assert all(a - b == pytest.approx(3.0, abs=1e-6) for a, b in herr)


def test_zero_shift_and_yaw_reproduce_the_frames_exactly(driven):
    world, cols, poses = driven
    copy, copy_poses = _copy(driven, 0.0, 0.0)
    assert copy_poses == poses
    assert copy["steering_deg"] == cols["steering_deg"]
    for k in cols:
        assert copy[k] == pytest.approx(cols[k], abs=1e-9), k
    assert copy["viewpoint_shift_m"] == [0.0] * len(poses)


def test_draws_are_seeded_bounded_and_smooth():
    a = draw_viewpoint(11, 1, 30, (0.2, 1.0), (0.0, 5.0))
    assert a == draw_viewpoint(11, 1, 30, (0.2, 1.0), (0.0, 5.0))
    assert a != draw_viewpoint(11, 2, 30, (0.2, 1.0), (0.0, 5.0))
    shifts, yaws = a
    for ends in (shifts[0], shifts[-1]):
        assert 0.2 <= abs(ends) <= 1.0
    assert all(abs(y) <= 5.0 for y in yaws)
    lo, hi = sorted((shifts[0], shifts[-1]))
    assert all(lo - 1e-12 <= s <= hi + 1e-12 for s in shifts)  # between the two ends
    steps = [b - c for b, c in zip(shifts[1:], shifts[:-1], strict=True)]
    assert all(x * steps[0] >= 0 for x in steps)  # monotonic
    zero = draw_viewpoint(11, 1, 5, (0.0, 0.0), (0.0, 0.0))
    assert zero == ([0.0] * 5, [0.0] * 5)
    assert all(math.copysign(1.0, v) == 1.0 for v in zero[0] + zero[1])  # no -0.0


# --------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    ("kwargs", "option"),
    [
        ({"viewpoint_copies": 11}, "viewpoint_copies"),
        ({"viewpoint_copies": -1}, "viewpoint_copies"),
        ({"viewpoint_copies": 1.5}, "viewpoint_copies"),
        ({"viewpoint_shift_m_range": (1.0, 0.2)}, "viewpoint_shift_m_range"),
        ({"viewpoint_shift_m_range": (0.0, 5.0)}, "viewpoint_shift_m_range"),
        ({"viewpoint_shift_m_range": (-0.5, 0.5)}, "viewpoint_shift_m_range"),
        ({"viewpoint_yaw_deg_range": (0.0, 30.0)}, "viewpoint_yaw_deg_range"),
        ({"viewpoint_yaw_deg_range": (1.0,)}, "viewpoint_yaw_deg_range"),
    ],
)
def test_bad_viewpoint_options_are_one_line_errors(kwargs, option):
    with pytest.raises(ConfigError, match=option) as info:
        SimConfig(**kwargs)
    assert "\n" not in str(info.value)


def test_config_identity_is_unchanged_while_off():
    keys = set(SimConfig().to_dict())
    assert not {k for k in keys if k.startswith("viewpoint")}
    on = SimConfig(viewpoint_copies=2, viewpoint_yaw_deg_range=(1.0, 2.0))
    assert on.to_dict()["viewpoint_copies"] == 2
    assert SimConfig.from_dict(on.to_dict()) == on
    odd = SimConfig(viewpoint_shift_m_range=(0.1, 0.3))  # off, but not the defaults
    assert SimConfig.from_dict(odd.to_dict()) == odd


# --------------------------------------------------------------------------- data sets
def _files(root: Path) -> dict[str, bytes]:
    files = sorted(p for p in root.rglob("*") if p.is_file())
    return {str(p.relative_to(root)): p.read_bytes() for p in files}


def _is_copy(relative_path: str) -> bool:
    parts = relative_path.split("/")
    return len(parts) > 1 and "_v" in parts[1]


def _header(seq: Path) -> list[str]:
    with open(seq / "frames.csv", newline="") as fh:
        return next(csv.reader(fh))


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("viewpoint")
    out = {}
    for name, extra in (
        ("off", {}),
        ("on", {"viewpoint_copies": 2}),
        ("on_2_workers", {"viewpoint_copies": 2, "workers": 2}),
    ):
        cfg = SimConfig.smoke(seed=5, **TINY, **extra)
        out[name] = generate_dataset(cfg, tmp / name, progress=False)
    return out


def test_copies_only_in_train_with_the_documented_columns(datasets):
    root = datasets["on"]
    names = {s: sorted(p.name for p in (root / s).iterdir()) for s in ("train", "val", "test")}
    assert names["train"] == [
        "seq_0000",
        "seq_0000_v1",
        "seq_0000_v2",
        "seq_0001",
        "seq_0001_v1",
        "seq_0001_v2",
    ]
    assert names["val"] == ["seq_0000"] and names["test"] == ["seq_0000"]
    base = _header(root / "train" / "seq_0000")
    assert not set(VIEWPOINT_COLUMNS) & set(base)
    assert set(POSE_COLUMNS) <= set(base)
    assert _header(root / "train" / "seq_0000_v2") == [*base, *VIEWPOINT_COLUMNS]
    cal = yaml.safe_load((root / "train" / "seq_0001_v2" / "calibration.yaml").read_text())
    assert cal["sim"]["viewpoint_copy"] == 2
    cal = yaml.safe_load((root / "train" / "seq_0001" / "calibration.yaml").read_text())
    assert "viewpoint_copy" not in cal["sim"]
    info = yaml.safe_load((root / "dataset.yaml").read_text())
    assert info["splits"] == {"train": 6, "val": 1, "test": 1}
    assert info["viewpoint_copies"] == {"copies_per_train_sequence": 2, "driven_train_sequences": 2}
    assert info["config"]["viewpoint_copies"] == 2 and "viewpoint copies" in info["label"]
    # the copy's label is the driven label plus the expert's change: not the same numbers
    with open(root / "train" / "seq_0000_v1" / "frames.csv", newline="") as fh:
        copy = list(csv.DictReader(fh))
    with open(root / "train" / "seq_0000" / "frames.csv", newline="") as fh:
        orig = list(csv.DictReader(fh))
    assert [r["applied_steering_deg"] for r in copy] == [r["applied_steering_deg"] for r in orig]
    assert [r["steering_deg"] for r in copy] != [r["steering_deg"] for r in orig]
    assert all(0.2 <= abs(float(copy[i]["viewpoint_shift_m"])) <= 1.0 for i in (0, -1))


def test_originals_are_byte_identical_with_copies_on(datasets):
    off, on = _files(datasets["off"]), _files(datasets["on"])
    copies = {k for k in on if _is_copy(k)}
    assert copies and not {k for k in off if _is_copy(k)}
    listings = ("dataset.yaml", "manifest.json")  # they describe the copies too
    assert {k: on[k] for k in on if k not in copies and k not in listings} == {
        k: v for k, v in off.items() if k not in listings
    }
    assert b"viewpoint" not in off["dataset.yaml"]  # off: the file is what it always was
    assert any(k.endswith(".jpg") for k in copies)


def test_copies_do_not_depend_on_workers(datasets):
    assert _files(datasets["on"]) == _files(datasets["on_2_workers"])
