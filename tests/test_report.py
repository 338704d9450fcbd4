"""``steerlab.report`` (the command) and ``steerlab.reporting`` (the library) on MLflow stores
filled directly (``report_store.fill_store``): no training.

The metrics are chosen so the table's arithmetic can be checked by hand: for row ``i`` (0 = MAE,
1 = MSE, ...) and seed ``s``, test acc@5 = 60 + 5 i + 2 s (+1 on livi, +2 on pandora) % and
SD = 5 + i + s deg. Over seeds 0, 1, 2 the mean is 62 + 5 i (+offset) % with a sample std of
exactly 2.0 %, and the SD column is 6 + i +- 1.00 deg.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import pandas as pd
import pytest
import yaml
from helpers.commands import one_error_line, run_command
from helpers.report_store import fill_store, grid_of, new_store
from hydra import compose, initialize_config_dir
from mlflow import MlflowClient
from PIL import Image

from steerlab.cli.experiment_grid import ComposedExperiment
from steerlab.errors import ConfigError, DataError
from steerlab.report import REPORT_CONF_DIR, check_command_line, dataset_names
from steerlab.report import main as report_command
from steerlab.reporting.grid import ExpectedGrid
from steerlab.reporting.html import external_references
from steerlab.reporting.make import Report, make_report
from steerlab.reporting.mlflow_runs import load_runs
from steerlab.reporting.selection import Problem, run_status
from steerlab.reporting.summary import log_summary_run
from steerlab.reporting.tables import extended_table, paper_table
from steerlab.runs.contract import mlflow_metric_name

LOSSES = ["mae", "mse", "steeringloss", "steeringloss2"]
TABLE1 = {"loss": LOSSES, "seed": [0, 1, 2]}
OFFSET = {"sim": 0.0, "livi": 0.01, "pandora": 0.02}


def metrics(run: dict) -> dict[str, float]:
    i, s = run["row_index"], run["seed"]
    acc5 = 0.60 + 0.05 * i + 0.02 * s + OFFSET[run["dataset"]]
    m = {f"test/acc@{t}": acc5 - 0.1 * (5 - t) for t in range(1, 6)}
    m |= {
        "test/sd": 5.0 + i + s,
        "test/mae": 3.0 + s,
        "test/rmse": 5.0 + s,
        "test/max_err": 40.0,
        "test/acc@5_y0-5": 0.9,
        "test/acc@5_y5-20": 0.5,
        # the simulator's test split here has no |label| >= 20 deg: the bucket is empty (NaN)
        "test/acc@5_y20-inf": math.nan if run["dataset"] == "sim" else 0.2,
        "val/acc@5": acc5,
        "val/sd": 5.0,
    }
    m |= {f"baseline_zero/test/{k}": v for k, v in (("acc@5", 0.677), ("sd", 0.0), ("mae", 4.0))}
    return m


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> str:
    """Table 1 complete on sim, livi and pandora (36 runs)."""
    root = tmp_path_factory.mktemp("store")
    uri = new_store(root / "mlflow.db")
    fill_store(
        uri,
        "table1",
        TABLE1,
        metrics,
        datasets=("sim", "livi", "pandora"),
        artifact_root=root / "artifacts",
    )
    return uri


@pytest.fixture(scope="module")
def incomplete_store(tmp_path_factory) -> str:
    """Table 1 on sim with: sim-mse-none-s2 never run, sim-steeringloss-none-s1 FAILED (with a
    test acc@5 of 99% that must not be averaged), sim-mae-none-s2 still RUNNING, no
    steeringloss2 run at all, and a conv3 run that is not part of table1."""
    root = tmp_path_factory.mktemp("incomplete")
    uri = new_store(root / "mlflow.db")

    def with_failure(run):
        m = metrics(run)
        if (run["loss"], run["seed"]) == ("steeringloss", 1):
            m["test/acc@5"] = 0.99
        return m

    leave_out = {"sim-mse-none-s2"} | {f"sim-steeringloss2-none-s{s}" for s in range(3)}
    fill_store(
        uri,
        "table1",
        TABLE1,
        with_failure,
        leave_out=leave_out,
        failed={"sim-steeringloss-none-s1"},
        running={"sim-mae-none-s2"},
        artifact_root=root / "artifacts",
    )
    fill_store(
        uri,
        "table1",
        {"loss": ["mae"], "seed": [0]},
        metrics,
        fixed={"fusion": "conv3"},
        start_ms=1_800_000_000_000,
    )
    return uri


@pytest.fixture(scope="module")
def made(store, tmp_path_factory) -> Report:
    return make_report(
        ComposedExperiment("table1"), store, tmp_path_factory.mktemp("out") / "table1"
    )


# --------------------------------------------------------------------------- grid
def test_expected_grid_comes_from_the_experiment_configs():
    # grid_of: ComposedExperiment's grid, composed once for the session's tests
    g = grid_of("table1")
    assert isinstance(g, ExpectedGrid)
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.seeds = [7]
    assert (g.row_key, g.rows, g.seeds) == ("loss", LOSSES, [0, 1, 2])
    assert g.fixed == {"fusion": "none", "camera": "native", "variant": "baseline"}
    assert g.mlflow_experiment == "table1"
    assert [g.labels[r] for r in LOSSES] == ["MAE", "MSE", "SteeringLoss", "SteeringLoss2"]
    g2 = ComposedExperiment("table2").grid()
    assert g2.rows == ["none", "input"]
    assert g2.fixed == {"loss": "steeringloss2", "camera": "native", "variant": "baseline"}
    assert [g2.labels[r] for r in g2.rows] == ["RGB", "RGB + orientations"]
    g3 = grid_of("table3")
    assert g3.rows == ["input", "conv1", "conv2", "conv3", "conv4", "conv5"]
    with pytest.raises(ConfigError, match="table9.*table1, table2, table3"):
        ComposedExperiment("table9").grid()
    # a budget may sweep more seeds (budget=decisive: five); the rows stay the experiment's
    g5 = ComposedExperiment("table2").grid(budget="decisive")
    assert (g5.rows, g5.seeds) == (g2.rows, [0, 1, 2, 3, 4])
    assert g2.row_overrides == {"none": ["fusion=none"], "input": ["fusion=input"]}


def test_the_recipe_grid_is_table_2_over_five_seeds():
    g = ComposedExperiment("recipe").grid()
    assert (g.row_key, g.rows, g.seeds) == ("fusion", ["none", "input"], [0, 1, 2, 3, 4])
    assert g.fixed == {"loss": "steeringloss2", "camera": "native", "variant": "baseline"}
    assert [g.labels[r] for r in g.rows] == ["RGB", "RGB + orientations"]
    assert g.mlflow_experiment == "recipe"


def test_metric_names_are_steerlabs_mlflow_names():
    assert mlflow_metric_name("test/acc@5_y20-inf") == "test/acc_at_5_y20-inf"
    assert mlflow_metric_name("val/acc@1") == "val/acc_at_1"


# --------------------------------------------------------------------------- tables
def test_load_runs_one_row_per_training_run(store):
    runs = load_runs(store, "table1")
    assert len(runs) == 36 and set(runs["status"]) == {"FINISHED"}
    assert runs["seed"].tolist()[:3] == [0, 1, 2]  # oldest first, seeds as ints
    assert {"dataset", "loss", "fusion", "budget", "test/acc_at_5", "test/sd"} <= set(runs)
    assert load_runs(store, "table1", budget="smoke").empty
    with pytest.raises(DataError, match="no MLflow experiment 'table3'"):
        load_runs(store, "table3")


def test_paper_table_rows_cells_and_published_values(store):
    t = paper_table(grid_of("table1"), load_runs(store, "table1"))
    assert [r.id for r in t.rows] == [f"paper-{x}" for x in LOSSES] + ["paper-baseline"]
    assert [r.labels[0] for r in t.rows][:4] == ["MAE", "MSE", "SteeringLoss", "SteeringLoss2"]
    assert [c.key for c in t.columns][:2] == ["livi:acc@5", "livi:sd"]  # paper data sets first
    assert [c.dataset for c in t.columns][::2] == ["livi", "pandora", "sim"]

    mae = t.row("mae").cells
    # sim, MAE: acc@5 = 60, 62, 64 % -> 62.0 +- 2.0 (ddof=1); SD = 5, 6, 7 deg -> 6.00 +- 1.00
    assert mae["sim:acc@5"].text == "62.0 ± 2.0 (n=3)"
    assert mae["sim:acc@5"].mean == pytest.approx(62.0)
    assert mae["sim:acc@5"].std == pytest.approx(2.0)
    assert mae["sim:sd"].text == "6.00 ± 1.00 (n=3)"
    assert t.row("steeringloss2").cells["pandora:acc@5"].text == "79.0 ± 2.0 (n=3)"  # 60+15+2+2
    # the paper's values beside livi and pandora, "-" for sim
    assert mae["livi:acc@5"].paper == 66.3 and mae["pandora:sd"].paper == 9.58
    assert t.row("steeringloss2").cells["pandora:sd"].paper == 22.99
    assert mae["sim:acc@5"].paper is None
    frame = t.frame()
    assert frame.loc[0, "LiVi-Set acc@5 paper"] == "66.3"
    assert frame.loc[0, "sim acc@5 paper"] == "-" and frame.loc[0, "sim SD paper"] == "-"
    base = t.row("baseline").cells
    assert base["sim:acc@5"].text == "67.7 ± 0.0 (n=12)" and base["sim:sd"].mean == 0.0
    assert t.complete and not [p for p in t.problems if p.kind in Problem.INCOMPLETE]


def test_extended_table_all_accuracies_errors_and_buckets(store):
    t = extended_table(grid_of("table1"), load_runs(store, "table1"), datasets=["sim"])
    assert [r.id for r in t.rows] == [f"extended-sim-{x}" for x in LOSSES] + [
        "extended-sim-baseline"
    ]
    mse = t.row("mse", "sim").cells
    assert mse["acc@1"].text == "27.0 ± 2.0 (n=3)"  # acc@5 - 40 %
    assert mse["mae"].text == "4.00 ± 1.00 (n=3)" and mse["rmse"].text == "6.00 ± 1.00 (n=3)"
    assert mse["acc@5_y5-20"].text == "50.0 ± 0.0 (n=3)"
    assert mse["acc@5_y20-inf"].text == "-"  # empty bucket in every seed: no value, not 0
    assert t.row("baseline", "sim").cells["mae"].text == "4.00 ± 0.00 (n=12)"


def test_incomplete_cells_are_flagged_not_averaged(incomplete_store):
    runs = load_runs(incomplete_store, "table1")
    t = paper_table(grid_of("table1"), runs)
    assert [c.dataset for c in t.columns] == ["sim", "sim"]
    cells = {r.key: r.cells["sim:acc@5"] for r in t.rows}
    assert cells["mae"].text == "2/3 seeds" and cells["mae"].status == "incomplete"  # RUNNING
    assert cells["mse"].text == "2/3 seeds"  # missing seed
    assert cells["steeringloss"].text == "2/3 seeds"  # FAILED seed
    assert cells["steeringloss2"].text == "missing" and cells["steeringloss2"].status == "missing"
    assert not t.complete and not t.row("mse").complete
    kinds = {(p.kind, p.what) for p in t.problems}
    assert ("missing", "sim-mse-none-s2") in kinds
    assert ("failed", "sim-steeringloss-none-s1") in kinds
    assert ("unfinished", "sim-mae-none-s2") in kinds
    assert ("missing", "sim-steeringloss2-none-s0") in kinds
    assert ("outside-grid", "sim-mae-conv3-s0") in kinds  # listed, never counted

    partial = paper_table(grid_of("table1"), runs, partial=True)
    sl = partial.row("steeringloss").cells["sim:acc@5"]
    # seeds 0 and 2 only: 70 and 74 % (the failed seed's 99 % is not in it)
    assert sl.text == "72.0 ± 2.8 (n=2) [2/3 seeds]" and sl.status == "partial"
    assert partial.row("steeringloss2").cells["sim:acc@5"].text == "missing"

    status = run_status(grid_of("table1"), runs)
    assert len(status) == 12
    assert status["status"].value_counts().to_dict() == {
        "finished": 6,
        "missing": 4,
        "failed": 1,
        "unfinished": 1,
    }


def test_table3_rows_are_fusion_points_with_their_published_values(tmp_path, mlflow_store):
    uri = mlflow_store
    fusions = ["input", "conv1", "conv2", "conv3", "conv4", "conv5"]
    fill_store(
        uri,
        "table3",
        {"fusion": fusions, "seed": [0, 1, 2]},
        metrics,
        datasets=("pandora",),
        predictions=False,
        artifact_root=tmp_path / "a",
    )
    t = paper_table(grid_of("table3"), load_runs(uri, "table3"))
    assert [r.labels[0] for r in t.rows] == [*fusions, "all-zeros baseline"]
    conv3 = t.row("conv3").cells
    assert conv3["pandora:acc@5"].text == "79.0 ± 2.0 (n=3)"  # 60 + 5*3 + 2 + 2
    assert (conv3["pandora:acc@5"].paper, conv3["pandora:sd"].paper) == (78.1, 21.92)
    assert t.complete


def test_seeds_option_reports_the_seeds_the_runs_have(tmp_path, mlflow_store):
    """Runs trained with more seeds than the experiment sweeps (seed=0,...,4 on the command
    line): seeds= makes every row expect them, and the comparison pairs all of them."""
    uri = mlflow_store
    fill_store(uri, "table2", {"fusion": ["none", "input"], "seed": [0, 1, 2, 3, 4]}, metrics)
    default = make_report(ComposedExperiment("table2"), uri, tmp_path / "r3", summary_run=False)
    assert [len(r.seeds) for r in default.comparison.rows] == [3, 3]  # table2 sweeps 0, 1, 2
    assert any(p.kind == "outside-grid" for p in default.problems)
    more = make_report(
        ComposedExperiment("table2"),
        uri,
        tmp_path / "r5",
        summary_run=False,
        seeds=[4, 3, 2, 1, 0, 0],
    )
    assert [r.seeds for r in more.comparison.rows] == [[0, 1, 2, 3, 4]] * 2 and more.complete
    assert more.paper.title.endswith("Reported over 5 seeds (seeds=0,1,2,3,4).")
    (versus,) = [r for r in more.comparison.rows if r.vs_reference]
    assert versus.vs_reference["acc@5"].n == 5


def test_several_budgets_must_be_chosen(tmp_path, mlflow_store):
    uri = mlflow_store
    grid = {"loss": LOSSES, "seed": [0]}
    fill_store(uri, "table1", grid, metrics, budget="smoke", artifact_root=tmp_path / "a")
    fill_store(
        uri,
        "table1",
        grid,
        metrics,
        budget="standard",
        predictions=False,
        start_ms=1_800_000_000_000,
    )
    runs = load_runs(uri, "table1")
    with pytest.raises(ConfigError, match=r"smoke \(4 runs\), standard \(4 runs\); choose one"):
        paper_table(grid_of("table1"), runs)
    t = paper_table(grid_of("table1"), runs, budget="smoke")
    assert t.row("mae").cells["sim:acc@5"].text == "1/3 seeds"  # only seed 0 in this store
    with pytest.raises(DataError, match="budget='paper'"):
        paper_table(grid_of("table1"), runs, budget="paper")


def test_a_rerun_replaces_its_failed_run(tmp_path, mlflow_store):
    uri = mlflow_store
    grid = {"loss": LOSSES, "seed": [0, 1, 2]}
    fill_store(
        uri,
        "table1",
        grid,
        metrics,
        failed={"sim-mae-none-s0"},
        predictions=False,
        artifact_root=tmp_path / "a",
    )
    fill_store(
        uri,
        "table1",
        {"loss": ["mae"], "seed": [0]},
        metrics,
        predictions=False,
        start_ms=1_800_000_000_000,
    )
    t = paper_table(grid_of("table1"), load_runs(uri, "table1"))
    assert t.row("mae").cells["sim:acc@5"].text == "62.0 ± 2.0 (n=3)"
    assert [p.kind for p in t.problems] == ["duplicate"]


# --------------------------------------------------------------------------- files, HTML
def test_report_writes_tables_figures_and_one_offline_page(made):
    out = made.out
    names = {p.name for p in made.files}
    assert {f"{t}_table.{e}" for t in ("paper", "extended") for e in ("md", "tex", "csv")} <= names
    assert {"trace_sim.png", "trace_livi.png", "trace_pandora.png"} <= names
    assert {"steering_distribution.png", "report.html", "runs.csv"} <= names
    assert all((out / n).stat().st_size > 0 for n in names)
    with Image.open(out / "trace_sim.png") as img:
        assert img.size[0] > 1000  # the two panels: whole test split and zoom

    md = (out / "paper_table.md").read_text()
    for label in ("| MAE |", "| MSE |", "| SteeringLoss |", "| SteeringLoss2 |", "all-zeros"):
        assert label in md
    assert "62.0 ± 2.0 (n=3)" in md and "| 66.3 |" in md
    tex = (out / "paper_table.tex").read_text()
    assert r"\begin{tabular}" in tex and r"62.0 $\pm$ 2.0 (n=3)" in tex
    assert r"SteeringLoss2 &" in tex and r"acc@5 (\%)" in tex
    csv = pd.read_csv(out / "paper_table.csv")
    cell = csv[(csv.row_id == "paper-mae") & (csv.dataset == "sim") & (csv.metric == "acc@5")]
    assert cell[["mean", "std", "n", "expected"]].values.tolist() == [[62.0, 2.0, 3, 3]]
    ext = pd.read_csv(out / "extended_table.csv")
    assert "extended-livi-steeringloss2" in set(ext.row_id)

    page = (out / "report.html").read_text()
    ids = made.dom_ids()
    for table, rows in ids["rows"].items():
        assert f'id="{table}"' in page
        for row_id in rows:
            assert f'<tr id="{row_id}"' in page
    assert ids["images"] == [
        "img-trace_livi",
        "img-trace_pandora",
        "img-trace_sim",
        "img-steering_distribution",
    ]
    for img in ids["images"]:
        assert re.search(rf'<img id="{img}" [^>]*src="data:image/png;base64,', page)
    assert page.count("<img ") == 4
    # self-contained: no reference outside the page
    assert external_references(page) == []
    assert "http" not in page and "<script" not in page and "<link" not in page
    assert re.findall(r'src="([^"]{0,5})', page) == ["data:"] * 4
    assert '<tr id="paper-mae" class="run-row complete"' in page
    assert 'class="status-complete"' in page


def test_runs_without_predictions_get_no_figures(tmp_path, mlflow_store):
    uri = mlflow_store
    fill_store(
        uri,
        "table1",
        {"loss": ["mae"], "seed": [0]},
        metrics,
        predictions=False,
        artifact_root=tmp_path / "a",
    )
    report = make_report(ComposedExperiment("table1"), uri, tmp_path / "out", summary_run=False)
    assert report.figures == {} and report.summary_run_id is None
    assert ("no-predictions", "sim-mae-none-s0") in {(p.kind, p.what) for p in report.problems}
    assert "<img" not in (tmp_path / "out" / "report.html").read_text()


# --------------------------------------------------------------------------- summary run
def test_summary_run_holds_the_outputs_and_is_replaced(made, store, tmp_path):
    client = MlflowClient(store)
    run = client.get_run(made.summary_run_id)
    assert run.info.run_name == "report" and run.data.tags["steerlab.report"] == "true"
    assert run.info.status == "FINISHED"
    assert run.data.tags["steerlab.report.selection"] == "budget=standard;datasets=all"
    arts = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {"paper_table.json", "report.html", "paper_table.md", "trace_sim.png"} <= arts
    path = client.download_artifacts(run.info.run_id, "paper_table.json", str(tmp_path))
    table = json.loads(Path(path).read_text())
    assert table["columns"][0] == "loss" and table["data"][0][0] == "MAE"
    assert "62.0 ± 2.0 (n=3)" in table["data"][0]
    assert len(load_runs(store, "table1")) == 36  # not a training run

    # the next report of the same selection replaces it
    files = [made.out / "paper_table.md"]
    again = log_summary_run(store, "table1", files, made.paper, "budget=standard;datasets=all")
    exp = client.get_experiment_by_name("table1")
    summaries = [
        r.info.run_id
        for r in client.search_runs([exp.experiment_id])
        if r.data.tags.get("steerlab.report.selection") == "budget=standard;datasets=all"
    ]
    assert summaries == [again]
    assert client.get_run(made.summary_run_id).info.lifecycle_stage == "deleted"


def test_incomplete_report_says_so(incomplete_store, tmp_path, capsys):
    with initialize_config_dir(version_base="1.3", config_dir=str(REPORT_CONF_DIR)):
        cfg = compose(
            "report",
            overrides=check_command_line(
                ["experiment=table1", f"tracking_uri={incomplete_store}", f"out={tmp_path}"]
            ),
        )
    report = report_command.run(cfg)
    printed = capsys.readouterr()
    assert not report.complete
    assert "INCOMPLETE: 6 expected runs did not finish" in printed.out
    assert "failed: sim-steeringloss-none-s1" in printed.out
    assert "outside-grid: sim-mae-conv3-s0" in printed.out
    assert "steerlab: warning: table1 is incomplete" in printed.err
    page = (tmp_path / "report.html").read_text()
    assert '<tr id="paper-mse" class="run-row incomplete"' in page
    assert '<li class="problem failed">' in page and 'class="status-incomplete"' in page
    assert "INCOMPLETE" in (tmp_path / "paper_table.md").read_text()


def test_library_errors_a_user_can_cause(tmp_path, store, mlflow_store):
    with pytest.raises(DataError, match="no MLflow store there"):
        make_report(ComposedExperiment("table1"), f"sqlite:///{tmp_path}/nope.db", tmp_path / "o")
    empty = mlflow_store
    MlflowClient(empty).create_experiment("table1", artifact_location=tmp_path.as_uri())
    with pytest.raises(DataError, match="has no training runs"):
        make_report(ComposedExperiment("table1"), empty, tmp_path / "o")
    with pytest.raises(ConfigError, match="unknown option 'budgt'"):
        check_command_line(["experiment=table1", "budgt=smoke"])
    with initialize_config_dir(version_base="1.3", config_dir=str(REPORT_CONF_DIR)):
        cfg = compose("report", overrides=["budget=smoke"])
    with pytest.raises(ConfigError, match="experiment is required"):
        report_command.run(cfg)
    with pytest.raises(ConfigError, match="dataset='nope'"):
        dataset_names("nope")


def test_report_options_are_not_the_training_groups():
    """The report composes from its own folder: ``experiment``, ``budget`` and ``dataset`` are
    plain options there (in conf/ they are config groups), and ``dataset=a,b`` is a list."""
    argv = ["experiment=table2", "budget=standard", "dataset=livi,pandora", "partial=true"]
    overrides = check_command_line(argv)
    assert overrides == [*argv[:2], "dataset=[livi,pandora]", "partial=true"]
    with initialize_config_dir(version_base="1.3", config_dir=str(REPORT_CONF_DIR)):
        cfg = compose("report", overrides=overrides)
    assert (cfg.experiment, cfg.budget, cfg.partial) == ("table2", "standard", True)
    assert dataset_names(cfg.dataset) == ["livi", "pandora"]
    assert cfg.out.endswith("/outputs/reports/table2")
    assert check_command_line(["dataset=sim", "--cfg", "job"]) == ["dataset=sim", "--cfg", "job"]


# --------------------------------------------------------------------------- command line
def test_cli_prints_the_paper_table(made, store, tmp_path, cli):
    # a second report on the store: the summary run of the first (``made``) is no training run
    out = tmp_path / "rep"
    proc = cli("report", "experiment=table1", f"tracking_uri={store}", f"out={out}", "dataset=sim")
    assert proc.returncode == 0, proc.stderr[-3000:]
    paper_part, _, versus = proc.stdout.partition("Against the reference row:")
    table = [line for line in paper_part.splitlines() if line.startswith("| ")]
    assert table[0] == "| loss | sim acc@5 (%) | sim acc@5 paper | sim SD (deg) | sim SD paper |"
    rows = [line.split("|")[1].strip() for line in table[1:]]
    assert rows == ["MAE", "MSE", "SteeringLoss", "SteeringLoss2", "all-zeros baseline"]
    assert table[1] == "| MAE | 62.0 ± 2.0 (n=3) | - | 6.00 ± 1.00 (n=3) | - |"
    assert "| sim | MSE | 3 | +5.00 | [+5.00, +5.00] |" in versus  # each row against MAE
    assert f"wrote {out}" in proc.stdout and (out / "report.html").is_file()
    assert "MLflow: summary run" in proc.stdout
    assert "INCOMPLETE" not in proc.stdout and "steerlab:" not in proc.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["experiment=table9"],
            "experiment='table9' is not valid; choose one of: camera, camera_quick, camera_shift",
        ),
        (["experiment=table1", "budgt=smoke"], "unknown option 'budgt'"),
        (["experiment=table3", "tracking_uri={store}"], "no MLflow experiment 'table3'"),
        (["budget=smoke"], "experiment is required: python -m steerlab.report experiment=NAME"),
        (["experiment=table1", "partial=maybe"], "partial='maybe' is not valid"),
        (["experiment=table1", "seeds=[0,-1]"], "expected a list of integers (an integer >= 0)"),
    ],
)
def test_cli_user_errors_exit_2_with_one_line(store, tmp_path, cli, args, message):
    args = [a.format(store=store) for a in args]
    one_error_line(cli("report", *args, f"out={tmp_path / 'o'}"), message)


def test_cli_cfg_job_prints_the_report_options(cli):
    args = ["experiment=table2", "dataset=livi,pandora", "summary_run=false", "--cfg", "job"]
    proc = cli("report", *args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cfg = yaml.safe_load(proc.stdout)
    assert (cfg["experiment"], cfg["dataset"], cfg["summary_run"]) == (
        "table2",
        ["livi", "pandora"],
        False,
    )
    assert cfg["out"] == "${paths.outputs_dir}/reports/${experiment}" and cfg["budget"] is None


@pytest.mark.slow
def test_smoke_experiment_then_report_prints_its_rows(tmp_path, sim_root):
    """The real thing, end to end: a smoke-budget sweep of table 2 with 2 seeds, then its
    report as text and as JSON (``output=json``)."""
    train = run_command(
        "train",
        tmp_path,
        "-m",
        "experiment=table2",
        "budget=smoke",
        "seed=0,1",
        f"dataset.root={sim_root}",
        "dataset.progress=false",
        timeout=900,
    )
    assert train.returncode == 0, train.stderr[-3000:]
    rep = run_command("report", tmp_path, "experiment=table2", "partial=true", timeout=300)
    assert rep.returncode == 0, rep.stderr[-3000:]
    for row in ("| RGB |", "| RGB + orientations |", "(n=2) [2/3 seeds]", "Against the reference"):
        assert row in rep.stdout, rep.stdout
    assert (tmp_path / "outputs" / "reports" / "table2" / "report.html").is_file()
    rep = run_command(
        "report", tmp_path, "experiment=table2", "partial=true", "output=json", timeout=300
    )
    assert rep.returncode == 0, rep.stderr[-3000:]
    obj = json.loads(rep.stdout)
    assert (obj["experiment"], obj["reference_row"], obj["budget"]) == ("table2", "none", "smoke")
    ref, maps = obj["rows"]
    assert (ref["row"], maps["row"]) == ("none", "input")
    for row in (ref, maps):
        assert row["dataset"] == "sim" and row["n_seeds"] == 2 and row["seeds"] == [0, 1]
        for metric in ("acc@5", "sd", "mae"):
            m = row["metrics"][metric]
            assert len(m["values"]) == 2 and m["mean"] == pytest.approx(sum(m["values"]) / 2)
    assert ref["vs_reference"] is None
    vs = maps["vs_reference"]
    for metric in ("acc@5", "mae"):
        diffs = [
            a - b
            for a, b in zip(
                maps["metrics"][metric]["values"], ref["metrics"][metric]["values"], strict=True
            )
        ]
        assert vs[metric]["diff"] == pytest.approx(sum(diffs) / 2)
        lo, hi = vs[metric]["ci95"]
        assert lo <= vs[metric]["diff"] <= hi
        assert len(vs[metric]["ci95_bootstrap"]) == 2  # the runs logged their predictions
        assert isinstance(vs[metric]["significant"], bool)


@dataclasses.dataclass
class GivenExperiment:
    """An experiment's configs without Hydra (``reporting.grid.ExperimentConfigs``): the grid
    a notebook user holds, and no fingerprints to borrow runs by."""

    grid_of: ExpectedGrid
    name: str = "table1"

    def grid(self, budget=None) -> ExpectedGrid:
        return self.grid_of

    def row_fingerprints(self, grid, wanted, budget) -> dict:
        return {}


def test_the_report_library_takes_a_grid_made_without_hydra(store, made, tmp_path):
    given = make_report(GivenExperiment(grid_of("table1")), store, tmp_path, summary_run=False)
    assert given.paper.rows == made.paper.rows and given.complete
    assert (tmp_path / "paper_table.md").read_text() == (made.out / "paper_table.md").read_text()
