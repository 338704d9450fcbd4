"""The camera leak: per-sequence bias and its correlation with cx and pitch, hand-computed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from steerlab.evaluation.camera_leak import (
    camera_leak,
    correlation,
    leak_line,
    leak_metrics,
    sequence_biases,
)


def _rows(biases):
    """Sequences whose predictions are the labels plus ``bias`` (degrees)."""
    target = np.array([1.0, -2.0, 3.0, 0.0])
    return [(f"s{i}", np.arange(4), target, target + b) for i, b in enumerate(biases)]


def test_bias_is_the_mean_error_of_each_labelled_sequence():
    rows = _rows([1.0, -0.5]) + [("u", np.arange(2), np.array([np.nan, np.nan]), np.zeros(2))]
    assert sequence_biases(rows) == {"s0": pytest.approx(1.0), "s1": pytest.approx(-0.5)}


def test_correlation_by_hand():
    # x = 1, 2, 3; y = 2, 4, 7: means 2 and 13/3; r = 5 / sqrt(2 * 38/3) = 0.99339...
    assert correlation([1, 2, 3], [2, 4, 7]) == pytest.approx(5 / math.sqrt(2 * 38 / 3))
    assert math.isnan(correlation([1, 2], [3, 4]))  # fewer than 3 pairs
    assert math.isnan(correlation([1, 1, 1], [3, 4, 5]))  # no variation
    # one camera for every sequence (a held-out camera's cx): no variation either, though
    # numpy's std of the repeated float is not exactly 0
    one_camera = [185.1] * 7
    assert np.std(one_camera) != 0 and math.isnan(correlation(one_camera, range(7)))


def test_a_bias_that_follows_cx_is_a_correlation_of_one():
    rows = _rows([-3.0, 0.0, 3.0, 6.0])
    cx = {"s0": 150.0, "s1": 155.0, "s2": 160.0, "s3": 165.0}
    pitch = {"s0": 2.0, "s1": 1.0, "s2": 2.0, "s3": None}  # s3's pitch unknown
    leak = camera_leak(rows, cx, pitch)
    assert leak["bias_corr_cx"] == pytest.approx(1.0)
    # pitch over s0..s2 (2, 1, 2) against biases (-3, 0, 3): r = 0
    assert leak["bias_corr_pitch"] == pytest.approx(0.0, abs=1e-12)
    assert leak["bias_abs_mean_deg"] == pytest.approx(3.0)
    assert leak_metrics(leak) == {
        "test/bias_corr_cx": pytest.approx(1.0),
        "test/bias_corr_pitch": pytest.approx(0.0, abs=1e-12),
        "test/bias_abs_mean_deg": pytest.approx(3.0),
    }
    assert "r=+1.00 with cx" in leak_line(leak, 4)


def test_unknown_correlations_are_not_logged():
    leak = camera_leak(_rows([1.0, 2.0]), {"s0": 1.0, "s1": 2.0}, {})
    assert set(leak_metrics(leak)) == {"test/bias_abs_mean_deg"}
    assert "r=- with cx" in leak_line(leak, 2)
