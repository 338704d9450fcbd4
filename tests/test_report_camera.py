"""The camera table (``experiment=camera``): the paper's input (RGB, RGB + maps) against the
canonical camera (canonical RGB, canonical RGB + maps), rows told apart by the ``camera`` tag."""

from __future__ import annotations

import pytest
from helpers.report_store import fill_store, new_store

from steerlab.reporting.grid import expected_grid
from steerlab.reporting.make import make_report
from steerlab.reporting.mlflow_runs import load_runs
from steerlab.runs.contract import GRID_TAGS

ROWS = ["none+native", "none+canonical", "input+native", "input+canonical"]


def test_the_camera_grid_is_four_rows_of_the_recipe_over_five_seeds():
    g = expected_grid("camera")
    assert (g.row_keys, g.rows, g.seeds) == (["fusion", "camera"], ROWS, [0, 1, 2, 3, 4])
    assert [g.labels[r] for r in g.rows] == [
        "RGB",
        "canonical RGB",
        "RGB + maps (the paper)",
        "canonical RGB + maps",
    ]
    assert g.fixed == {"loss": "steeringloss2", "variant": "baseline"}
    assert g.mlflow_experiment == "camera" and "camera" in GRID_TAGS
    # every other experiment fixes the camera: the paper's input
    assert expected_grid("recipe").fixed["camera"] == "native"
    # the same four rows at the quick start's scale: the default config, 3 seeds
    quick = expected_grid("camera_quick")
    assert (quick.row_keys, quick.rows, quick.seeds) == (["fusion", "camera"], ROWS, [0, 1, 2])
    assert [quick.labels[r] for r in quick.rows] == [g.labels[r] for r in g.rows]
    assert quick.mlflow_experiment == "camera_quick"


def test_the_camera_table_takes_each_row_from_its_tagged_runs(tmp_path):
    uri = new_store(tmp_path / "mlflow.db")

    def metrics(run):  # canonical rows 10 points above native ones
        acc = 70.0 + 10.0 * (run["camera"] == "canonical") + 2.0 * (run["fusion"] == "input")
        leak = 0.7 if run["camera"] == "native" else 0.1
        return {
            "test/acc@5": (acc + run["seed"]) / 100,
            "test/sd": 5.0,
            "val/acc@5": 0.8,
            "test/bias_corr_cx": leak,
        }

    grid = {"fusion": ["none", "input"], "camera": ["native", "canonical"], "seed": [0, 1, 2]}
    fill_store(uri, "camera", grid, metrics)
    runs = load_runs(uri, "camera")
    assert sorted(runs["camera"].unique()) == ["canonical", "native"]
    report = make_report("camera", uri, tmp_path / "report", summary_run=False, seeds=[0, 1, 2])
    table = report.paper
    assert [r.id for r in table.rows][:4] == [f"paper-{r.replace('+', '-')}" for r in ROWS]
    cells = {r.id: r.cells["sim:acc@5"] for r in table.rows}
    assert cells["paper-none-native"].mean == pytest.approx(71.0)
    assert cells["paper-none-canonical"].mean == pytest.approx(81.0)
    assert cells["paper-input-canonical"].mean == pytest.approx(83.0)
    # each row against the paper's RGB row, paired by seed: canonical +10 points exactly
    rows = {r.row: r for r in report.comparison.rows}
    versus = rows["none+canonical"].vs_reference["acc@5"]
    assert versus.n == 3 and versus.diff == pytest.approx(10.0)
    # the camera leak beside each row (the extended table)
    leak = {r.id: r.cells["bias_corr_cx"] for r in report.extended.rows}
    assert leak["extended-sim-none-native"].text == "0.70 ± 0.00 (n=3)"
    assert leak["extended-sim-input-canonical"].mean == pytest.approx(0.1)
