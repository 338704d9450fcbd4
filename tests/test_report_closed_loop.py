"""``steerlab.reporting`` for the closed-loop experiments (``closed_loop``: fusion x loss;
``camera_shift``: fusion), on MLflow stores filled directly (``report_store.fill_store``).

The metrics are chosen so the cells can be checked by hand. For fusion index f (none, input,
conv4), loss index l (steeringloss2, mae) and seed s:

* test acc@5 = 60 + 5 f - 2 l + s %, val acc@5 = 70 + 5 f + s %, test MAE = 3 + 0.5 s deg;
* autonomy = 70 + 6 f - 10 l + 2 s % (highway +5, urban -5), interventions/km =
  3 - 0.5 f + 0.5 l + 0.25 s, mean |lateral| = 0.2 + 0.01 s m, max |lateral| = 1 + 0.1 s m,
  collisions = s, whiteness = 10 + s deg/s;
* the expert: autonomy 100 %, 0 interventions/km; zero steering: autonomy 30 %, 12 /km; the
  all-zeros baseline: test acc@5 67.7 %, MAE 4 deg.

Over seeds 0, 1, 2 a cell's mean is the value at s = 1, and the sample std (ddof=1) is the
per-seed step: 2.0 % for autonomy, 0.25 for interventions/km, 1.0 % for accuracy.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from helpers.report_store import drive_metrics, fill_store, grid_of, new_store
from mlflow import MlflowClient

from steerlab.cli.experiment_grid import ComposedExperiment
from steerlab.reporting.closed_loop_table import closed_loop_table, has_drive_metrics
from steerlab.reporting.html import external_references
from steerlab.reporting.make import Report, make_report, summary_text
from steerlab.reporting.mlflow_runs import load_runs
from steerlab.reporting.selection import select
from steerlab.reporting.tables import ReportTable, paper_table

FUSIONS = ["none", "input", "conv4"]
LOSSES = ["steeringloss2", "mae"]
ROWS = [f"{f}+{loss}" for f in FUSIONS for loss in LOSSES]
LABELS = [
    "RGB · SteeringLoss2",
    "RGB · MAE",
    "orientations at input · SteeringLoss2",
    "orientations at input · MAE",
    "orientations after conv4 · SteeringLoss2",
    "orientations after conv4 · MAE",
]
CLOSED_LOOP = {"fusion": FUSIONS, "loss": LOSSES, "seed": [0, 1, 2]}
#: one seed of one row never ran
LEFT_OUT = "sim-mae-input-s2"


def metrics(run: dict) -> dict[str, float]:
    f = run["index"].get("fusion", 0)
    loss = run["index"].get("loss", 0)
    s = run["seed"]
    autonomy = 0.70 + 0.06 * f - 0.10 * loss + 0.02 * s
    overall = {
        "autonomy": autonomy,
        "interventions_per_km": 3.0 - 0.5 * f + 0.5 * loss + 0.25 * s,
        "mean_abs_lateral_m": 0.2 + 0.01 * s,
        "max_abs_lateral_m": 1.0 + 0.1 * s,
        "collisions": float(s),
        "whiteness_deg_s": 10.0 + s,
        "km": 2.0,
    }
    # scenarios listed out of the simulator's order: the table puts highway first
    model = {
        "overall": overall,
        "urban": {"autonomy": autonomy - 0.05},
        "highway": {"autonomy": autonomy + 0.05},
    }
    expert = {
        "overall": {
            "autonomy": 1.0,
            "interventions_per_km": 0.0,
            "mean_abs_lateral_m": 0.05,
            "max_abs_lateral_m": 0.3,
            "collisions": 0.0,
            "whiteness_deg_s": 5.0,
        },
        "highway": {"autonomy": 1.0},
        "urban": {"autonomy": 1.0},
    }
    zero = {"overall": {"autonomy": 0.30, "interventions_per_km": 12.0}}
    return {
        "test/acc@5": 0.60 + 0.05 * f - 0.02 * loss + 0.01 * s,
        "test/sd": 5.0,
        "test/mae": 3.0 + 0.5 * s,
        "val/acc@5": 0.70 + 0.05 * f + 0.01 * s,
        "baseline_zero/test/acc@5": 0.677,
        "baseline_zero/test/sd": 0.0,
        "baseline_zero/test/mae": 4.0,
        **drive_metrics(model, expert, zero),
    }


def open_loop_only(run: dict) -> dict[str, float]:
    return {k: v for k, v in metrics(run).items() if not k.startswith("drive/")}


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> str:
    """closed_loop on sim: 18 runs less ``LEFT_OUT``, and a conv3 run outside the grid."""
    root = tmp_path_factory.mktemp("closed_loop")
    uri = new_store(root / "mlflow.db")
    fill_store(
        uri,
        "closed_loop",
        CLOSED_LOOP,
        metrics,
        leave_out={LEFT_OUT},
        artifact_root=root / "artifacts",
    )
    fill_store(
        uri,
        "closed_loop",
        {"fusion": ["conv3"], "loss": ["mae"], "seed": [0]},
        metrics,
        predictions=False,
        start_ms=1_800_000_000_000,
    )
    return uri


@pytest.fixture(scope="module")
def table(store) -> ReportTable:
    return closed_loop_table(grid_of("closed_loop"), load_runs(store, "closed_loop"))


@pytest.fixture(scope="module")
def made(store, tmp_path_factory) -> Report:
    return make_report(
        ComposedExperiment("closed_loop"), store, tmp_path_factory.mktemp("out") / "closed_loop"
    )


# --------------------------------------------------------------------------- grid
def test_grid_of_two_swept_groups_fusion_outer_loss_inner():
    # grid_of: ComposedExperiment's grid, composed once for the session's tests
    g = grid_of("closed_loop")
    assert g.row_keys == ["fusion", "loss"] and g.row_key == "fusion+loss"
    assert g.rows == ROWS
    assert [g.labels[r] for r in ROWS] == LABELS
    assert g.row_tags["input+mae"] == {"fusion": "input", "loss": "mae"}
    # the groups it does not sweep: variant (today's default)
    assert g.fixed == {"camera": "native", "variant": "baseline"} and g.seeds == [0, 1, 2]
    assert g.datasets is None and g.dagger_rows == []
    assert g.mlflow_experiment == "closed_loop"

    c = ComposedExperiment("camera_shift").grid()
    assert (c.row_key, c.rows) == ("fusion", ["none", "input", "conv4"])
    assert c.fixed == {"loss": "steeringloss2", "camera": "native", "variant": "baseline"}
    assert [c.labels[r] for r in c.rows] == [
        "RGB",
        "orientations at input",
        "orientations after conv4",
    ]
    # the paper's tables keep their one key and labels
    t1 = grid_of("table1")
    assert t1.row_keys == ["loss"] and t1.rows[0] == "mae" and t1.labels["mae"] == "MAE"


def test_runs_match_a_row_on_both_tags(store):
    runs = load_runs(store, "closed_loop")
    sel = select(grid_of("closed_loop"), runs)
    st = sel.status
    assert len(st) == 18 and list(st["row"].drop_duplicates()) == ROWS
    line = st[(st["row"] == "conv4+mae") & (st["seed"] == 1)].iloc[0]
    assert line["run_name"] == "sim-mae-conv4-s1" and line["status"] == "finished"
    chosen = runs[runs["run_id"] == line["run_id"]].iloc[0]
    assert (chosen["fusion"], chosen["loss"]) == ("conv4", "mae")
    kinds = {(p.kind, p.what, p.detail) for p in sel.problems}
    assert ("missing", LEFT_OUT, "no run") in kinds
    assert (
        "outside-grid",
        "sim-mae-conv3-s0",
        "fusion=conv3, loss=mae is not in the grid",
    ) in kinds

    paper = paper_table(grid_of("closed_loop"), runs)
    assert paper.index == ["fusion · loss"]
    assert [r.labels[0] for r in paper.rows] == [*LABELS, "all-zeros baseline"]
    assert [r.id for r in paper.rows][:2] == ["paper-none-steeringloss2", "paper-none-mae"]
    cell = paper.row("conv4+mae").cells["sim:acc@5"]
    assert cell.text == "69.0 ± 1.0 (n=3)" and cell.paper is None  # 60 + 10 - 2 + 1
    assert paper.row("input+mae").cells["sim:acc@5"].text == "2/3 seeds"


# --------------------------------------------------------------------------- the table
def test_closed_loop_table_rows_and_columns(table):
    assert table.name == "closed_loop" and table.index == ["data set", "fusion · loss"]
    assert [r.labels[1] for r in table.rows] == [
        *LABELS,
        "expert driver",
        "zero steering",
        "all-zeros baseline",
    ]
    assert [r.id for r in table.rows][-3:] == [
        "closed_loop-sim-expert",
        "closed_loop-sim-zero",
        "closed_loop-sim-baseline",
    ]
    assert table.rows[0].id == "closed_loop-sim-none-steeringloss2"
    assert table.header()[2:] == [
        "val acc@5 (%)",
        "test acc@5 (%)",
        "test MAE (deg)",
        "autonomy (%)",
        "interventions/km",
        "mean |lateral| (m)",
        "max |lateral| (m)",
        "collisions",
        "whiteness (deg/s)",
        "on-policy acc@5 (%)",
        "on-policy acc@5, |expert| >= 20 (%)",
        "autonomy highway (%)",  # the simulator's scenario order, only those driven
        "autonomy urban (%)",
        "wall time (min)",
    ]


def test_closed_loop_cells_by_hand(table):
    rgb = table.row("none+steeringloss2").cells  # f = 0, l = 0
    assert rgb["overall:autonomy"].text == "72.0 ± 2.0 (n=3)"  # 70, 72, 74 %
    assert rgb["overall:autonomy"].mean == pytest.approx(72.0)
    assert rgb["overall:autonomy"].std == pytest.approx(2.0)
    assert rgb["overall:interventions_per_km"].text == "3.25 ± 0.25 (n=3)"  # 3, 3.25, 3.5
    assert rgb["highway:autonomy"].text == "77.0 ± 2.0 (n=3)"
    assert rgb["urban:autonomy"].text == "67.0 ± 2.0 (n=3)"
    assert rgb["val:acc@5"].text == "71.0 ± 1.0 (n=3)"
    assert rgb["test:acc@5"].text == "61.0 ± 1.0 (n=3)"
    assert rgb["test:mae"].text == "3.50 ± 0.50 (n=3)"
    assert rgb["overall:mean_abs_lateral_m"].text == "0.210 ± 0.010 (n=3)"  # metres: 3 decimals
    assert rgb["overall:max_abs_lateral_m"].text == "1.100 ± 0.100 (n=3)"
    assert rgb["overall:collisions"].text == "1.00 ± 1.00 (n=3)"  # 0, 1, 2 collisions
    assert rgb["overall:whiteness_deg_s"].text == "11.00 ± 1.00 (n=3)"

    conv4_mae = table.row("conv4+mae").cells  # f = 2, l = 1
    assert conv4_mae["overall:autonomy"].text == "74.0 ± 2.0 (n=3)"  # 72, 74, 76 %
    assert conv4_mae["overall:interventions_per_km"].text == "2.75 ± 0.25 (n=3)"
    assert conv4_mae["val:acc@5"].text == "81.0 ± 1.0 (n=3)"
    assert conv4_mae["test:acc@5"].text == "69.0 ± 1.0 (n=3)"


def test_a_missing_seed_says_k_of_n_seeds(store, table):
    cell = table.row("input+mae").cells["overall:autonomy"]
    assert cell.text == "2/3 seeds" and cell.status == "incomplete"
    assert not table.row("input+mae").complete and not table.complete
    runs = load_runs(store, "closed_loop")
    partial = closed_loop_table(grid_of("closed_loop"), runs, partial=True)
    cell = partial.row("input+mae").cells["overall:autonomy"]  # f = 1, l = 1: 66, 68 %
    assert cell.text == "67.0 ± 1.4 (n=2) [2/3 seeds]" and cell.status == "partial"


def test_reference_rows(table):
    expert = table.row("expert").cells
    assert expert["overall:autonomy"].text == "100.0 ± 0.0 (n=17)"  # the 17 finished runs
    assert expert["overall:interventions_per_km"].text == "0.00 ± 0.00 (n=17)"
    assert expert["overall:mean_abs_lateral_m"].text == "0.050 ± 0.000 (n=17)"
    assert expert["highway:autonomy"].text == "100.0 ± 0.0 (n=17)"
    assert expert["test:acc@5"].text == "-" and expert["test:acc@5"].status == "ref"
    zero = table.row("zero").cells
    assert zero["overall:autonomy"].text == "30.0 ± 0.0 (n=17)"
    assert zero["overall:interventions_per_km"].text == "12.00 ± 0.00 (n=17)"
    assert zero["overall:collisions"].text == "-"  # not logged for zero steering here
    base = table.row("baseline").cells
    assert base["test:acc@5"].text == "67.7 ± 0.0 (n=17)"
    assert base["test:mae"].text == "4.00 ± 0.00 (n=17)"
    assert base["val:acc@5"].text == "-" and base["overall:autonomy"].text == "-"
    assert all(r.complete for r in table.rows if r.kind == "baseline")


# --------------------------------------------------------------------------- files, HTML
def test_report_writes_the_closed_loop_table_and_its_html_section(made, store, tmp_path):
    assert made.closed_loop is not None and made.closed_loop.name == "closed_loop"
    names = {p.name for p in made.files}
    assert {f"closed_loop_table.{e}" for e in ("md", "tex", "csv")} <= names
    assert {"paper_table.md", "extended_table.md", "report.html", "trace_sim.png"} <= names

    md = (made.out / "closed_loop_table.md").read_text()
    assert md.startswith(
        "| data set | fusion · loss | val acc@5 (%) | test acc@5 (%) | test MAE (deg) | "
        "autonomy (%) | interventions/km | mean \\|lateral\\| (m) |"
    )
    assert "| sim | orientations after conv4 · MAE | 81.0 ± 1.0 (n=3) | 69.0 ± 1.0 (n=3) |" in md
    assert "| sim | expert driver | - | - | - | 100.0 ± 0.0 (n=17) |" in md
    assert "INCOMPLETE: 1 expected runs did not finish" in md
    tex = (made.out / "closed_loop_table.tex").read_text()
    assert r"autonomy (\%)" in tex and r"74.0 $\pm$ 2.0 (n=3)" in tex
    assert tex.count(r"\midrule") == 2  # under the header, before the three reference rows
    csv = pd.read_csv(made.out / "closed_loop_table.csv")
    cell = csv[
        (csv.row_id == "closed_loop-sim-conv4-mae") & (csv.metric == "drive/overall/autonomy")
    ]
    assert cell[["mean", "std", "n", "expected", "unit"]].values.tolist() == [
        [pytest.approx(74.0), pytest.approx(2.0), 3, 3, "%"]
    ]
    lateral = csv[(csv.row_id == "closed_loop-sim-none-mae") & (csv.metric.str.endswith("_m"))]
    assert set(lateral.unit) == {"m"}

    page = (made.out / "report.html").read_text()
    ids = made.dom_ids()
    assert ids["tables"] == [
        "paper-table",
        "comparison-table",
        "closed_loop-table",
        "extended-table",
    ]
    assert ids["sections"] == ["comparison", "closed-loop"]
    assert '<section id="closed-loop">' in page and 'id="closed_loop-table"' in page
    assert page.index('id="paper-table"') < page.index('id="closed_loop-table"')
    for row_id in ids["rows"]["closed_loop-table"]:
        assert f'<tr id="{row_id}"' in page
    assert '<tr id="closed_loop-sim-input-mae" class="run-row incomplete"' in page
    assert external_references(page) == []

    printed = summary_text(made)
    assert printed.index("| fusion · loss | sim acc@5 (%)") < printed.index("Closed-loop table:")
    assert "| sim | RGB · SteeringLoss2 | 71.0 ± 1.0 (n=3) |" in printed

    client = MlflowClient(store)
    arts = {a.path for a in client.list_artifacts(made.summary_run_id)}
    assert {"closed_loop_table.md", "closed_loop_table.json", "paper_table.json"} <= arts
    path = client.download_artifacts(made.summary_run_id, "closed_loop_table.json", str(tmp_path))
    logged = json.loads(Path(path).read_text())
    assert logged["columns"][:3] == ["data set", "fusion · loss", "val acc@5 (%)"]
    assert logged["data"][0][1] == "RGB · SteeringLoss2"


def test_camera_shift_paper_and_closed_loop_tables(tmp_path, mlflow_store):
    uri = mlflow_store
    grid = {"fusion": FUSIONS, "seed": [0, 1, 2]}
    fill_store(uri, "camera_shift", grid, metrics, predictions=False, artifact_root=tmp_path / "a")
    report = make_report(
        ComposedExperiment("camera_shift"), uri, tmp_path / "out", summary_run=False
    )
    assert [r.labels[0] for r in report.paper.rows] == [
        "RGB",
        "orientations at input",
        "orientations after conv4",
        "all-zeros baseline",
    ]
    assert report.paper.index == ["fusion"]
    # conv4 (f = 2): test acc@5 70, 71, 72 % and autonomy 82, 84, 86 %
    assert report.paper.row("conv4").cells["sim:acc@5"].text == "71.0 ± 1.0 (n=3)"
    t = report.closed_loop
    assert t is not None and [r.key for r in t.rows] == [*FUSIONS, "expert", "zero", "baseline"]
    assert t.row("conv4").cells["overall:autonomy"].text == "84.0 ± 2.0 (n=3)"
    assert (tmp_path / "out" / "closed_loop_table.md").is_file()


def test_no_closed_loop_table_without_drive_metrics(tmp_path, mlflow_store):
    uri = mlflow_store
    grid = {"loss": ["mae", "mse", "steeringloss", "steeringloss2"], "seed": [0, 1]}
    fill_store(uri, "table1", grid, open_loop_only, predictions=False, artifact_root=tmp_path / "a")
    runs = load_runs(uri, "table1")
    assert not has_drive_metrics(runs)
    assert closed_loop_table(grid_of("table1"), runs) is None
    report = make_report(ComposedExperiment("table1"), uri, tmp_path / "out", summary_run=False)
    assert report.closed_loop is None
    assert not list((tmp_path / "out").glob("closed_loop_table.*"))
    page = (tmp_path / "out" / "report.html").read_text()
    assert 'id="closed-loop"' not in page and 'id="closed_loop-table"' not in page
    ids = report.dom_ids()
    assert ids["tables"] == ["paper-table", "comparison-table", "extended-table"]
    assert ids["sections"] == ["comparison"]
    assert "Closed-loop table:" not in summary_text(report)


def with_intervals(run: dict) -> dict[str, float]:
    """``metrics`` plus the drives' 95 % intervals over roads: autonomy [A - 3 - s, A + 2] %,
    interventions/km [R - 0.5, R + 1]; zero steering's autonomy [25, 35] %."""
    m = metrics(run)
    s = run["seed"]
    autonomy, per_km = m["drive/overall/autonomy"], m["drive/overall/interventions_per_km"]
    bounds = {
        "drive/overall/autonomy_ci95": (autonomy - 0.03 - 0.01 * s, autonomy + 0.02),
        "drive/overall/interventions_per_km_ci95": (per_km - 0.5, per_km + 1.0),
        "drive/zero/overall/autonomy_ci95": (0.25, 0.35),
    }
    for name, (lo, hi) in bounds.items():
        m[f"{name}_lo"], m[f"{name}_hi"] = lo, hi
    return m


def test_closed_loop_table_shows_the_intervals_over_roads_when_logged(tmp_path, mlflow_store):
    grid = {"fusion": FUSIONS, "seed": [0, 1, 2]}
    fill_store(mlflow_store, "camera_shift", grid, with_intervals, predictions=False)
    t = closed_loop_table(grid_of("camera_shift"), load_runs(mlflow_store, "camera_shift"))
    header = t.header()[1:]
    i = header.index("on-policy acc@5, |expert| >= 20 (%)")
    assert header[i + 1 : i + 4] == [
        "autonomy 95% CI (%)",
        "interventions/km 95% CI",
        "autonomy highway (%)",
    ]
    # conv4 (f = 2): autonomy 82, 84, 86 %: lower bounds 79, 80, 81 (mean 80), upper 84, 86, 88
    cells = t.row("conv4").cells
    assert cells["overall:autonomy"].text == "84.0 ± 2.0 (n=3)"
    assert cells["overall:autonomy_ci95"].text == "[80.0, 86.0] (n=3)"
    # interventions/km 2, 2.25, 2.5: [1.75, 3.25]
    assert cells["overall:interventions_per_km_ci95"].text == "[1.75, 3.25] (n=3)"
    assert t.row("zero").cells["overall:autonomy_ci95"].text == "[25.0, 35.0] (n=9)"
    assert t.row("expert").cells["overall:autonomy_ci95"].text == "-"  # none logged
