"""The report's expert ceiling row and the share of the gap, on MLflow stores filled directly
(``report_store.fill_store``): runs that logged ``baseline_ceiling/test/...`` (the simulator's)
get a ceiling row beside the all-zeros row; runs without it (real data sets, older runs) get
none (``tests/test_report.py`` and ``tests/test_report_closed_loop.py`` check those tables
row by row).

By hand: on sim, the ceiling's test acc@5 is 95 + s % for seeds 0, 1 of each of the four rows
(a reference row averages all eight runs: 95.5 ± 0.5, sample std), its MAE 0.5 deg; in the
closed-loop store the share of the gap is 30 + 10 s % over seeds 0, 1, 2 (40.0 ± 10.0), the
ceiling's acc@5 96.0 ± 1.0."""

from __future__ import annotations

import pytest
from helpers.report_store import drive_metrics, fill_store, grid_of, new_store

from steerlab.reporting.closed_loop_table import closed_loop_table
from steerlab.reporting.mlflow_runs import load_runs
from steerlab.reporting.tables import extended_table, paper_table

LOSSES = ["mae", "mse", "steeringloss", "steeringloss2"]


def open_loop(run: dict) -> dict[str, float]:
    s = run["seed"]
    m = {
        "test/acc@5": 0.60 + 0.02 * s,
        "test/sd": 5.0,
        "test/mae": 3.0,
        "val/acc@5": 0.7,
        "baseline_zero/test/acc@5": 0.677,
        "baseline_zero/test/sd": 0.0,
        "baseline_zero/test/mae": 4.0,
    }
    if run["dataset"] == "sim":  # real data sets have no expert command
        m |= {
            "baseline_ceiling/test/acc@5": 0.95 + 0.01 * s,
            "baseline_ceiling/test/sd": 6.0,
            "baseline_ceiling/test/mae": 0.5,
            "gap_closed/test/acc@5": 0.30 + 0.10 * s,
        }
    return m


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> str:
    """Table 1 (seeds 0, 1) on sim (with the ceiling) and livi (without)."""
    root = tmp_path_factory.mktemp("ceiling")
    uri = new_store(root / "mlflow.db")
    fill_store(
        uri,
        "table1",
        {"loss": LOSSES, "seed": [0, 1]},
        open_loop,
        datasets=("sim", "livi"),
        artifact_root=root / "artifacts",
        predictions=False,
    )
    return uri


def test_paper_table_has_the_ceiling_row_beside_the_all_zeros_row(store):
    t = paper_table(grid_of("table1"), load_runs(store, "table1"), datasets=["sim", "livi"])
    assert [r.labels[0] for r in t.rows][-2:] == ["all-zeros baseline", "expert ceiling"]
    ceiling = t.row("ceiling")
    assert (ceiling.id, ceiling.kind) == ("paper-ceiling", "baseline")
    assert ceiling.cells["sim:acc@5"].text == "95.5 ± 0.5 (n=8)"
    assert ceiling.cells["sim:sd"].text == "6.00 ± 0.00 (n=8)"
    assert ceiling.cells["livi:acc@5"].text == "-"  # livi's runs have no expert command
    assert ceiling.cells["sim:acc@5"].paper is None


def test_extended_table_has_a_ceiling_row_only_for_the_data_set_that_logged_it(store):
    t = extended_table(grid_of("table1"), load_runs(store, "table1"), datasets=["sim", "livi"])
    refs = [(r.dataset, r.labels[1]) for r in t.rows if r.kind == "baseline"]
    assert refs == [
        ("livi", "all-zeros baseline"),
        ("sim", "all-zeros baseline"),
        ("sim", "expert ceiling"),
    ]
    ceiling = t.row("ceiling", "sim")
    assert ceiling.id == "extended-sim-ceiling"
    assert ceiling.cells["acc@5"].text == "95.5 ± 0.5 (n=8)"
    assert ceiling.cells["mae"].text == "0.50 ± 0.00 (n=8)"
    assert ceiling.cells["rmse"].text == "-"  # not logged: an empty cell, no crash


def closed_loop_run(run: dict) -> dict[str, float]:
    model = {"overall": {"autonomy": 0.7, "interventions_per_km": 3.0}}
    expert = {"overall": {"autonomy": 1.0, "interventions_per_km": 0.0}}
    return {**open_loop(run), **drive_metrics(model, expert, {"overall": {"autonomy": 0.3}})}


def test_closed_loop_table_shows_the_ceiling_and_the_gap_closed(tmp_path):
    uri = new_store(tmp_path / "mlflow.db")
    grid = {"fusion": ["none"], "loss": ["steeringloss2"], "seed": [0, 1, 2]}
    fill_store(uri, "closed_loop", grid, closed_loop_run, predictions=False)
    t = closed_loop_table(grid_of("closed_loop"), load_runs(uri, "closed_loop"))
    assert [r.labels[1] for r in t.rows][-4:] == [
        "expert driver",
        "zero steering",
        "all-zeros baseline",
        "expert ceiling",
    ]
    header = t.header()[2:]
    assert header[:4] == [
        "val acc@5 (%)",
        "test acc@5 (%)",
        "test MAE (deg)",
        "test acc@5 gap closed (%)",
    ]
    row = t.row("none+steeringloss2").cells
    assert row["test:gap_closed"].text == "40.0 ± 10.0 (n=3)"
    ceiling = t.row("ceiling").cells
    assert ceiling["test:acc@5"].text == "96.0 ± 1.0 (n=3)"
    assert ceiling["test:mae"].text == "0.50 ± 0.00 (n=3)"
    assert ceiling["val:acc@5"].text == "-" and ceiling["test:gap_closed"].text == "-"
    assert ceiling["overall:autonomy"].text == "-"  # an open-loop reference: no drive
    assert t.row("baseline").cells["test:gap_closed"].text == "-"


def test_closed_loop_table_of_runs_without_the_ceiling_has_neither(tmp_path):
    uri = new_store(tmp_path / "mlflow.db")
    grid = {"fusion": ["none"], "loss": ["steeringloss2"], "seed": [0]}

    def older(run):
        m = closed_loop_run(run)
        return {k: v for k, v in m.items() if not k.startswith(("baseline_ceiling", "gap"))}

    fill_store(uri, "closed_loop", grid, older, predictions=False)
    t = closed_loop_table(grid_of("closed_loop"), load_runs(uri, "closed_loop"))
    assert [r.labels[1] for r in t.rows][-1] == "all-zeros baseline"
    assert "test acc@5 gap closed (%)" not in t.header()
