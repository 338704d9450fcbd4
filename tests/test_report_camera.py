"""The camera table (``experiment=camera``): the paper's input (RGB, RGB + maps) against the
canonical camera (canonical RGB, canonical RGB + maps), rows told apart by the ``camera`` tag."""

from __future__ import annotations

import pytest
from helpers.report_store import fill_store, new_store

from steerlab.cli.experiment_grid import ComposedExperiment
from steerlab.reporting.make import make_report
from steerlab.reporting.mlflow_runs import load_runs
from steerlab.runs.contract import GRID_TAGS

ROWS = ["none+native", "none+canonical", "input+native", "input+canonical"]


def test_the_camera_grid_is_four_rows_of_the_recipe_over_five_seeds():
    g = ComposedExperiment("camera").grid()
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
    assert ComposedExperiment("recipe").grid().fixed["camera"] == "native"
    # the same four rows at the quick start's scale: the default config, 3 seeds
    quick = ComposedExperiment("camera_quick").grid()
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
    report = make_report(
        ComposedExperiment("camera"), uri, tmp_path / "report", summary_run=False, seeds=[0, 1, 2]
    )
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


def test_the_held_out_camera_table_pairs_each_run_with_its_own_cameras(tmp_path):
    """Runs evaluated through a held-out camera (python -m steerlab.heldout) get a table of
    their own: own and held-out values side by side, and each run's held-out minus own value
    (points) as a mean with a t interval over the paired seeds, hand-computed here."""
    uri = new_store(tmp_path / "mlflow.db")
    drops = {0: 1.0, 1: 2.0, 2: 3.0}  # held-out acc@5 is the run's own minus 1, 2, 3 points

    def metrics(run):
        own = 0.80 + 0.10 * (run["camera"] == "canonical")
        out = {"test/acc@5": own, "test/sd": 5.0, "val/acc@5": 0.8}
        if run["camera"] == "canonical":
            out |= {
                "heldout_camera/test/acc@5": own - drops[run["seed"]] / 100,
                "heldout_camera/baseline_zero/test/acc@5": 0.70,
                "heldout_camera/drive/overall/autonomy": 0.75,
                "heldout_camera/own_camera/drive/overall/autonomy": 0.80,
                "heldout_camera/drive/zero/overall/autonomy": 0.40,
            }
        return out

    grid = {"fusion": ["none", "input"], "camera": ["native", "canonical"], "seed": [0, 1, 2]}
    fill_store(uri, "camera", grid, metrics)
    report = make_report(
        ComposedExperiment("camera"), uri, tmp_path / "report", summary_run=False, seeds=[0, 1, 2]
    )
    table = report.held_out
    assert table is not None and (tmp_path / "report" / "held_out_camera_table.md").is_file()
    rows = {r.id: r.cells for r in table.rows}
    canonical = rows["held_out_camera-sim-none-canonical"]
    assert canonical["test:acc@5:own"].mean == pytest.approx(90.0)
    assert canonical["test:acc@5"].mean == pytest.approx(88.0)
    # mean -2, sample sd 1, t(0.975, 2) = 4.303: -2 -/+ 4.303 / sqrt(3) = [-4.5, +0.5]
    assert canonical["test:acc@5:delta"].text == "-2.0 [-4.5, +0.5] (n=3)"
    assert canonical["drive:autonomy:delta"].text.startswith("-5.0 [")
    # a native run has no held-out values: its cells say so, the table still has its row
    native = rows["held_out_camera-sim-none-native"]
    assert native["test:acc@5"].text == "-" and native["test:acc@5:delta"].text == "-"
    # the reference rows that the runs logged: the all-zeros baseline and zero steering
    assert rows["held_out_camera-sim-baseline"]["test:acc@5"].mean == pytest.approx(70.0)
    assert rows["held_out_camera-sim-zero"]["drive:autonomy"].mean == pytest.approx(40.0)
    assert "held-out-camera" in report.dom_ids()["sections"]
