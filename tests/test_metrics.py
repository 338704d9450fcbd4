"""Metrics against hand-computed values."""

import math

import numpy as np
import pytest
import torch

from steerlab.evaluation.drive_report import drive_metrics
from steerlab.metrics.steering import (
    BucketAccuracy,
    PredictionStd,
    ToleranceAccuracy,
    steering_metrics,
)
from steerlab.runs.contract import (
    DriveMetric,
    drive_metric_name,
    mlflow_metric_name,
    parse_drive_metric_name,
)


def t(*xs):
    return torch.tensor(xs, dtype=torch.float32)


def test_tolerance_accuracy_is_strict():
    m = ToleranceAccuracy(5.0)
    m.update(t(0.0, 5.0, 4.9, -10.0), t(0.0, 0.0, 0.0, -14.0))  # errors 0, 5, 4.9, 4
    assert m.compute().item() == pytest.approx(3 / 4)


def test_prediction_std_is_population_std_of_predictions():
    m = PredictionStd()
    m.update(t(1.0, 2.0), t(0.0, 0.0))
    m.update(t(3.0, 4.0), t(9.0, 9.0))  # targets do not matter
    assert m.compute().item() == pytest.approx(np.std([1, 2, 3, 4]))  # sqrt(1.25)


def test_bucket_accuracy_and_empty_bucket_is_nan():
    m = BucketAccuracy(5.0, 20.0, tolerance_deg=5.0)
    m.update(t(10.0, 0.0, 30.0, 3.0), t(12.0, 10.0, 30.0, 3.0))  # in bucket: 12 (ok), 10 (err 10)
    assert m.compute().item() == pytest.approx(0.5)
    empty = BucketAccuracy(20.0, math.inf)
    empty.update(t(0.0), t(1.0))
    assert math.isnan(empty.compute().item())


def test_collection_values_and_batch_split_invariance():
    pred, target = t(0.0, 3.0, 10.0, -2.0), t(0.0, 9.0, 30.0, -1.0)  # errors 0, 6, 20, 1
    whole = steering_metrics()
    whole.update(pred, target)
    parts = steering_metrics()
    parts.update(pred[:1], target[:1])
    parts.update(pred[1:], target[1:])
    a, b = whole.compute(), parts.compute()
    for k in a:
        assert a[k].item() == pytest.approx(b[k].item(), nan_ok=True), k
    assert a["acc@5"].item() == pytest.approx(0.5)
    assert a["acc@1"].item() == pytest.approx(0.25)  # only the 0 error; 1 is not < 1
    assert a["mae"].item() == pytest.approx(27 / 4)
    assert a["rmse"].item() == pytest.approx(math.sqrt((36 + 400 + 1) / 4))
    assert a["max_err"].item() == pytest.approx(20)
    assert a["acc@5_y0-5"].item() == pytest.approx(1.0)  # |y| = 0, 1
    assert a["acc@5_y5-20"].item() == pytest.approx(0.0)  # |y| = 9, error 6
    assert a["acc@5_y20-inf"].item() == pytest.approx(0.0)  # |y| = 30, error 20
    assert a["sd"].item() == pytest.approx(np.std([0, 3, 10, -2]), rel=1e-5)


# ------------------------------------------------------------------ closed-loop metric names
def test_drive_metric_names_round_trip_through_the_report():
    block = {"km": 0.2, "autonomy": 0.9, "whiteness_deg_s": float("nan")}
    report = {
        "scenarios": {"rural": block, "obstacles": block},
        "overall": block,
        "baselines": {"expert": block, "zero": block},
        "baseline_scenarios": {"expert": {"rural": block}, "zero": {"obstacles": block}},
    }
    names = drive_metrics(report)
    assert "drive/rural/autonomy" in names and "drive/overall/km" in names
    assert "drive/expert/overall/autonomy" in names and "drive/zero/obstacles/km" in names
    assert not any(n.endswith("whiteness_deg_s") for n in names)  # NaN: left out
    assert len(names) == 2 * 7
    for name in names:
        parsed = parse_drive_metric_name(name)
        assert drive_metric_name(parsed.metric, parsed.scenario, parsed.policy) == name
        assert mlflow_metric_name(name) == name  # stored in MLflow under the same name
    assert parse_drive_metric_name("drive/zero/rural/km") == DriveMetric("zero", "rural", "km")
    assert parse_drive_metric_name("drive/highway/autonomy") == ("model", "highway", "autonomy")
    for other in ("val/acc@5", "drive/km", "drive//km", "drive/model/rural/km", "baseline/x/y"):
        assert parse_drive_metric_name(other) is None
