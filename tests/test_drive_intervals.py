"""The drive report's 95 % intervals, bootstrapped over roads: the formula against
hand-computed values (all 27 resamples of 3 roads), degenerate and stratified cases, and the
metric names."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from steerlab.evaluation.closed_loop import EpisodeResult, summarise
from steerlab.evaluation.drive_intervals import (
    episode_sums,
    interval,
    resample_counts,
    road_intervals,
)
from steerlab.runs.contract import drive_interval_names, parse_drive_metric_name


def _episode(n_frames: int, interventions: int, metres_per_frame: float = 1.0) -> EpisodeResult:
    s = np.arange(n_frames) * metres_per_frame
    return EpisodeResult(
        policy="model",
        scenario="rural",
        seed=0,
        dt_s=0.1,
        time_s=np.arange(n_frames) * 0.1,
        s_m=s,
        x_m=s,
        y_m=np.zeros(n_frames),
        path_error_m=np.zeros(n_frames),
        command_deg=np.zeros(n_frames),
        expert_deg=np.zeros(n_frames),
        applied_deg=np.zeros(n_frames),
        in_control=np.ones(n_frames, bool),
        events=[(10 * (i + 1), "lane") for i in range(interventions)],
    )


def _all_resamples(k: int) -> np.ndarray:
    """The k**k equally likely ordered draws of k episodes, as counts per episode."""
    draws = itertools.product(range(k), repeat=k)
    return np.array([np.bincount(d, minlength=k) for d in draws])


def test_interval_of_all_27_resamples_by_hand():
    # three roads of 60 s and 500 m with 0, 1 and 2 interventions: a resample's total N is
    # the sum of three draws from {0, 1, 2}: N = 0..6 in 1, 3, 6, 7, 6, 3, 1 of the 27
    sums = np.array([[0, 60.0, 500.0], [1, 60.0, 500.0], [2, 60.0, 500.0]])
    counts = _all_resamples(3)
    assert counts.shape == (27, 3)
    got = interval([sums], [counts])
    # autonomy = 1 - N x 6 / 180 = 1 - N / 30, interventions/km = N / 1.5. numpy's percentile
    # of 27 sorted values: 2.5 % at position 26 x 0.025 = 0.65, 97.5 % at 25.35. The lowest
    # autonomy is N = 6 (position 0), then N = 5 (positions 1-3); the highest N = 0 (26), N = 1
    # (23-25).
    assert got["autonomy_ci95"] == pytest.approx([0.8 + 0.65 / 30, 1 - 0.65 / 30])
    assert got["interventions_per_km_ci95"] == pytest.approx([0.65 / 1.5, (6 - 0.65) / 1.5])


def test_interval_is_a_ratio_of_sums_not_a_mean_of_ratios():
    # one resample: a short road with 1 intervention and a long one with none
    sums = np.array([[1, 20.0, 200.0], [0, 100.0, 1000.0]])
    got = interval([sums], [np.array([[1, 1]])])
    assert got["autonomy_ci95"] == pytest.approx([1 - 6 / 120] * 2)  # not (0.7 + 1) / 2
    assert got["interventions_per_km_ci95"] == pytest.approx([1 / 1.2] * 2)  # not 2.5


def test_equal_episodes_give_a_point_interval():
    eps = [_episode(600, 1) for _ in range(8)]
    full = summarise(eps)
    iv = road_intervals({"rural": eps})
    for where in ("rural", "overall"):  # every replicate is the 8 equal roads: [x, x]
        assert iv[where]["autonomy_ci95"] == [full["autonomy"]] * 2
        assert iv[where]["interventions_per_km_ci95"] == [full["interventions_per_km"]] * 2


def test_autonomy_floor_is_applied_per_replicate():
    # two replicates: road 0 twice (60 s charged per 10 s driven: autonomy 0, not -5), road 1
    # twice (autonomy 1); the percentiles of [0, 1]
    sums = np.array([[10, 10.0, 100.0], [0, 100.0, 1000.0]])
    got = interval([sums], [np.array([[2, 0], [0, 2]])])
    assert got["autonomy_ci95"] == pytest.approx([0.025, 0.975])


def test_episode_sums_are_what_summarise_counts():
    eps = [_episode(600, 2), _episode(300, 0, metres_per_frame=2.0)]
    s = episode_sums(eps)
    full = summarise(eps)
    assert s[:, 0].sum() == full["interventions"]
    assert s[:, 1].sum() == pytest.approx(full["elapsed_s"])
    assert s[:, 2].sum() / 1000 == full["km"]


def test_overall_is_stratified_and_reproducible():
    by_world = {
        "rural": [_episode(600, k) for k in (0, 1, 3, 0)],
        "highway": [_episode(400, k, 2.5) for k in (0, 0, 1)],
    }
    iv = road_intervals(by_world)
    again = road_intervals(by_world)
    assert iv == again  # a fixed seed: the same report every time
    # a world's draws depend on its name only: the same interval driven alone
    assert road_intervals({"rural": by_world["rural"]})["rural"] == iv["rural"]
    rural, overall = (
        summarise(by_world["rural"]),
        summarise([e for v in by_world.values() for e in v]),
    )
    lo, hi = iv["rural"]["autonomy_ci95"]
    assert lo <= rural["autonomy"] <= hi
    lo, hi = iv["overall"]["autonomy_ci95"]
    assert lo <= overall["autonomy"] <= hi < 1.0
    lo, hi = iv["overall"]["interventions_per_km_ci95"]
    assert 0.0 < lo <= overall["interventions_per_km"] <= hi
    # stratified: every replicate holds 4 rural and 3 highway roads, so its km is fixed
    counts = resample_counts("highway", 3, 2000, 0)
    assert counts.shape == (2000, 3) and (counts.sum(axis=1) == 3).all()


def test_interval_metric_names():
    lo, hi = drive_interval_names("autonomy", "rural")
    assert (lo, hi) == ("drive/rural/autonomy_ci95_lo", "drive/rural/autonomy_ci95_hi")
    lo, _ = drive_interval_names("interventions_per_km", "overall", "zero")
    assert lo == "drive/zero/overall/interventions_per_km_ci95_lo"
    assert parse_drive_metric_name(lo).metric == "interventions_per_km_ci95_lo"


def test_one_road_per_world_has_no_interval():
    iv = road_intervals({"rural": [_episode(600, 1)], "highway": [_episode(600, 0)]})
    for where in ("rural", "highway", "overall"):
        assert all(np.isnan(iv[where]["autonomy_ci95"]))
    iv = road_intervals(
        {"rural": [_episode(600, 1)], "highway": [_episode(600, k) for k in (0, 2)]}
    )
    assert all(np.isnan(iv["rural"]["autonomy_ci95"]))
    assert all(np.isfinite(iv["overall"]["autonomy_ci95"]))  # highway's roads vary
