"""The report's statistics (``steerlab.reporting.statistics``, ``comparison``): the t interval,
the detectable difference, the seeds a gap needs and the bootstrap over test sequences against
hand-computed values, then the comparison of a made-up store's rows and the JSON of
``python -m steerlab.report output=json``.

Hand values: Student t quantiles t(0.975, 2) = 4.302653, t(0.975, 4) = 2.776445,
t(0.8, 4) = 0.940965 (any t table)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers.commands import one_error_line
from helpers.report_store import fill_store, grid_of, new_store
from mlflow import MlflowClient

from steerlab.cli.experiment_grid import ComposedExperiment
from steerlab.errors import ConfigError
from steerlab.reporting.comparison import as_json, compare
from steerlab.reporting.make import make_report
from steerlab.reporting.mlflow_runs import load_runs, read_predictions
from steerlab.reporting.selection import select
from steerlab.reporting.statistics import (
    SequenceSums,
    detectable_difference,
    excludes_zero,
    metrics_from_sums,
    seeds_needed,
    sequence_bootstrap,
    t_interval,
)


# --------------------------------------------------------------------------- formulas
def test_t_interval_by_hand():
    # mean 2, sample std 1, n 3: 2 -+ 4.302653 / sqrt(3)
    lo, hi = t_interval([1.0, 2.0, 3.0])
    assert (lo, hi) == pytest.approx((2 - 2.484138, 2 + 2.484138), abs=1e-5)
    # differences of 5 seeds: mean 1.0, sample std 0.5 -> 1 -+ 2.776445 * 0.5 / sqrt(5)
    d = [1.5, 0.5, 1.0, 1.5, 0.5]
    assert np.std(d, ddof=1) == pytest.approx(0.5)
    assert t_interval(d) == pytest.approx((1 - 0.620832, 1 + 0.620832), abs=1e-5)
    assert all(math.isnan(x) for x in t_interval([3.0]))


def test_detectable_difference_and_seeds_needed_by_hand():
    # (2.776445 + 0.940965) * 1.0 / sqrt(5)
    assert detectable_difference(1.0, 5) == pytest.approx(1.662476, abs=1e-5)
    assert detectable_difference(2.0, 5) == pytest.approx(2 * 1.662476, abs=1e-5)
    assert math.isnan(detectable_difference(1.0, 1))
    # std 1, gap 1: 9 seeds detect 1.0650 (> 1), 10 seeds detect 0.9947 (<= 1)
    assert detectable_difference(1.0, 9) > 1.0 >= detectable_difference(1.0, 10)
    assert seeds_needed(1.0, 1.0) == 10
    assert seeds_needed(1.0, -1.0) == 10  # the sign of a gap does not matter
    # the spread of issue 16 (5.5 points) against the paper's LiVi-Set gap of Table 2 (0.9)
    n = seeds_needed(5.5, 0.9)
    assert detectable_difference(5.5, n - 1) > 0.9 >= detectable_difference(5.5, n)
    assert seeds_needed(float("nan"), 1.0) is None and seeds_needed(1.0, 0.0) is None


def test_excludes_zero_needs_every_interval_on_one_side():
    assert excludes_zero((0.1, 2.0)) and excludes_zero((-3.0, -0.5), (-2.0, -0.1))
    assert not excludes_zero((0.1, 2.0), (-0.1, 1.0))
    assert not excludes_zero((0.1, 2.0), (-2.0, -1.0))  # opposite sides: no sign is sure
    assert not excludes_zero((float("nan"), float("nan")))


def frames(per_sequence: dict[str, list[tuple[float, float]]]) -> pd.DataFrame:
    """A predictions frame: {sequence: [(target_deg, prediction_deg), ...]}."""
    rows = [
        {"sequence": seq, "frame": i, "target_deg": t, "prediction_deg": p}
        for seq, pairs in per_sequence.items()
        for i, (t, p) in enumerate(pairs)
    ]
    return pd.DataFrame(rows)


def test_sequence_sums_give_the_test_metrics():
    f = frames({"a": [(0.0, 1.0), (10.0, 4.0)], "b": [(2.0, 2.0), (-8.0, 0.0)]})
    sums = SequenceSums.from_predictions(f)
    assert sums.sequences == ("a", "b")
    m = metrics_from_sums(sums.sums.sum(axis=0))
    err = np.abs(f.prediction_deg - f.target_deg)
    assert m["acc@5"] == pytest.approx(100 * np.mean(err < 5))  # errors 1, 6, 0, 8: 50 %
    assert m["mae"] == pytest.approx(err.mean()) and m["mae"] == pytest.approx(3.75)
    assert m["sd"] == pytest.approx(np.std(f.prediction_deg))  # population SD


def test_bootstrap_resamples_whole_sequences_by_hand():
    # two sequences of 10 frames; the row hits 8 and 5 of them, the reference 6 and 5: the
    # difference is +20 points on sequence a and 0 on b. Drawing 2 sequences with replacement
    # gives (a, a): +20 with probability 1/4, (a, b): +10 with 1/2, (b, b): 0 with 1/4, so the
    # 2.5 and 97.5 percentiles are exactly 0 and +20 (a frame bootstrap would give a spread
    # of values in between, never these extremes with a quarter of the mass each)
    def run(hits_a: int, hits_b: int) -> SequenceSums:
        a = [(0.0, 0.0)] * hits_a + [(0.0, 9.0)] * (10 - hits_a)
        b = [(0.0, 0.0)] * hits_b + [(0.0, 9.0)] * (10 - hits_b)
        return SequenceSums.from_predictions(frames({"a": a, "b": b}))

    boot = sequence_bootstrap([(run(8, 5), run(6, 5))], n_boot=4000)
    assert boot["acc@5"] == pytest.approx((0.0, 20.0))
    # two seeds on the same test set share each draw: seed 1 gains +20 on a, seed 2 +20 on b;
    # every draw then averages to +10 (independent draws would spread from 0 to +20)
    pairs = [(run(8, 5), run(6, 5)), (run(5, 8), run(5, 6))]
    assert sequence_bootstrap(pairs, n_boot=4000)["acc@5"] == pytest.approx((10.0, 10.0))
    with pytest.raises(ValueError, match="different sequences"):
        other = SequenceSums.from_predictions(frames({"c": [(0.0, 0.0)]}))
        sequence_bootstrap([(run(8, 5), other)])


# --------------------------------------------------------------------------- a made-up store
#: Table 2 on sim with 4 seeds: RGB test acc@5 70, 72, 74, 76 %; orientations 71, 74, 75, 80 %
#: (paired differences +1, +2, +1, +4: mean 2, sample std sqrt(2)); MAE 4 deg and 3.5 deg
ACC = {"none": [70.0, 72.0, 74.0, 76.0], "input": [71.0, 74.0, 75.0, 80.0]}


def made_up_metrics(run: dict) -> dict[str, float]:
    acc = ACC[run["fusion"]][run["seed"]] / 100
    return {
        "test/acc@5": acc,
        "test/sd": 5.0 + run["seed"],
        "test/mae": 4.0 if run["fusion"] == "none" else 3.5,
        "val/acc@5": acc,
    }


@pytest.fixture(scope="module")
def table2_store(tmp_path_factory) -> tuple[str, Path]:
    root = tmp_path_factory.mktemp("table2")
    uri = new_store(root / "mlflow.db")
    fill_store(
        uri,
        "table2",
        {"fusion": ["none", "input"], "seed": [0, 1, 2, 3]},
        made_up_metrics,
        artifact_root=root / "artifacts",
        predictions=False,
    )
    return uri, root


def test_paired_t_interval_of_a_made_up_store(table2_store):
    uri, _ = table2_store
    runs = load_runs(uri, "table2")
    sel = select(replace(grid_of("table2"), seeds=[0, 1, 2, 3]), runs)
    comp = compare(sel)  # no predictions: no bootstrap
    ref, row = comp.rows
    assert (comp.reference, ref.vs_reference) == ("none", None)
    c = row.vs_reference["acc@5"]
    # d = 1, 2, 1, 4: mean 2, std sqrt(2), t(0.975, 3) = 3.182446
    half = 3.182446 * math.sqrt(2) / 2
    assert (c.n, c.diff, c.std) == (4, pytest.approx(2.0), pytest.approx(math.sqrt(2)))
    assert c.ci95 == pytest.approx((2 - half, 2 + half), abs=1e-4)
    assert c.ci95_bootstrap is None and c.significant is False  # [-0.25, 4.25] holds 0
    # Table 2's own gap: LiVi-Set 67.9 - 67.0 and PandoraDriving 77.9 - 76.4: mean 1.2
    assert c.paper_gap == pytest.approx(1.2)
    assert c.seeds_for_paper_gap == seeds_needed(math.sqrt(2), 1.2)
    mae = row.vs_reference["mae"]
    assert (mae.diff, mae.std, mae.paper_gap) == (pytest.approx(-0.5), 0.0, None)
    with pytest.raises(ConfigError, match="reference='conv9' is not valid; choose one of"):
        compare(sel, reference="conv9")


@pytest.fixture(scope="module")
def bootstrap_store(tmp_path_factory) -> str:
    """Table 2, seeds 0..2, with predictions on 3 test sequences whose hits are set by hand."""
    root = tmp_path_factory.mktemp("boot")
    uri = new_store(root / "mlflow.db")
    ids = fill_store(
        uri,
        "table2",
        {"fusion": ["none", "input"], "seed": [0, 1, 2]},
        made_up_metrics,
        artifact_root=root / "artifacts",
        predictions=False,
    )
    client = MlflowClient(uri)
    # per sequence (10 frames each) the frames within 5 deg: RGB 5, 6, 7; orientations 7, 6, 7
    hits = {"none": (5, 6, 7), "input": (7, 6, 7)}
    for name, run_id in ids.items():
        fusion = name.split("-")[2]
        folder = root / name
        folder.mkdir()
        path = folder / "predictions_test.csv"
        preds = []
        for j, h in enumerate(hits[fusion]):
            preds += [(f"seq_{j}", i, 0.0, 0.0 if i < h else 9.0) for i in range(10)]
        pd.DataFrame(preds, columns=["sequence", "frame", "target_deg", "prediction_deg"]).to_csv(
            path, index=False
        )
        client.log_artifact(run_id, str(path), "predictions")
    return uri


def test_bootstrap_interval_of_a_made_up_store(bootstrap_store, tmp_path):
    uri = bootstrap_store
    sel = select(grid_of("table2"), load_runs(uri, "table2"))
    comp = compare(sel, lambda run_id: read_predictions(uri, run_id))
    c = comp.rows[1].vs_reference["acc@5"]
    # the difference per sequence is +20, 0, 0 points (every seed alike, one shared draw):
    # a draw of 3 sequences with k copies of seq_0 gives 20 k / 3; k ~ Binomial(3, 1/3):
    # P(k=0) = 8/27 = 29.6 % > 2.5 % and P(k=3) = 1/27 = 3.7 % > 2.5 %: percentiles 0 and 20
    assert c.ci95_bootstrap == pytest.approx((0.0, 20.0))
    report = make_report(ComposedExperiment("table2"), uri, tmp_path / "out", summary_run=False)
    obj = as_json(report.comparison, report.selection.budget)
    assert obj["rows"][1]["vs_reference"]["acc@5"]["ci95_bootstrap"] == [0.0, 20.0]
    csv = pd.read_csv(tmp_path / "out" / "comparison_table.csv")
    line = csv[(csv.row == "input") & (csv.metric == "acc@5")].iloc[0]
    assert (line.boot_low, line.boot_high, line.n) == (0.0, 20.0, 3)
    md = (tmp_path / "out" / "comparison_table.md").read_text()
    assert "| sim | RGB + orientations | 3 |" in md and "[+0.00, +20.00]" in md
    assert "comparison-table" in (tmp_path / "out" / "report.html").read_text()


def test_report_output_json_prints_one_object(table2_store, tmp_path, cli):
    uri, _ = table2_store
    proc = cli(
        "report",
        "experiment=table2",
        f"tracking_uri={uri}",
        f"out={tmp_path / 'o'}",
        "output=json",
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    obj = json.loads(proc.stdout)  # stdout is the JSON object and nothing else
    assert (obj["experiment"], obj["reference_row"]) == ("table2", "none")
    ref, row = obj["rows"]
    assert (ref["row"], ref["dataset"], ref["vs_reference"]) == ("none", "sim", None)
    # the grid's seeds are 0, 1, 2 (seed 3 is outside it)
    assert ref["n_seeds"] == 3 and ref["metrics"]["acc@5"]["values"] == pytest.approx(
        ACC["none"][:3]
    )
    assert ref["metrics"]["acc@5"]["mean"] == pytest.approx(72.0)
    assert ref["metrics"]["acc@5"]["std"] == pytest.approx(2.0)
    vs = row["vs_reference"]["acc@5"]
    assert vs["diff"] == pytest.approx(4 / 3) and vs["ci95_bootstrap"] is None
    assert set(row["vs_reference"]) == {"acc@5", "sd", "mae"}
    assert set(vs) >= {"diff", "ci95", "ci95_bootstrap", "significant"}
    assert isinstance(vs["significant"], bool) and len(vs["ci95"]) == 2


def test_report_output_must_be_text_or_json(table2_store, tmp_path, cli):
    uri, _ = table2_store
    proc = cli("report", "experiment=table2", f"tracking_uri={uri}", "output=yaml")
    one_error_line(proc, "output='yaml' is not valid; choose one of: text, json")
