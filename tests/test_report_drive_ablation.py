"""The drive ablation (``experiment=drive_ablation``): its variants (``conf/variant/``), its grid
(four variants, then DAgger with 1..3 iterations) and its report, on an MLflow store filled
directly (``report_store.fill_store`` / ``fill_dagger``).

The metrics are chosen so the cells can be checked by hand. For variant index v (baseline,
more_data, viewpoint, balanced = 0..3) and seed s, a training run has

* autonomy = 50 + 10 v + 2 s % (each scenario: the same, highway +5), interventions/km =
  5 - v + 0.25 s, mean |lateral| = 0.4 - 0.05 v + 0.01 s m, test acc@5 = 60 + 3 v + s %,
  test MAE = 4 - 0.5 v + 0.1 s deg, and it runs 10 + 5 v + s minutes;

a DAgger run (variant balanced) of seed s logs, for iteration i = 0..3, a training run with
autonomy = 62 + 10 i + 2 s %, interventions/km = 4 - i + 0.25 s, test acc@5 = 65 + i + s %;
iteration i trains for 20 + s + i minutes, after 3 minutes of collecting its data (i > 0). The
DAgger row k's wall time, from the DAgger run's start to iteration k's end, is
(k + 1)(20 + s) + k(k + 1)/2 + 3 k minutes: 44 + 2 s, 69 + 3 s, 95 + 4 s for k = 1, 2, 3.

Iteration 0 (autonomy 62 + 2 s) has the tags of a balanced run: the balanced row (80 + 2 s)
must not take it. Left out: more_data's seed 2 and DAgger iteration 3 of seed 1.
"""

from __future__ import annotations

import pytest
from helpers.configs import as_run, composed_config
from helpers.report_store import drive_metrics, fill_dagger, fill_store, grid_of, new_store
from omegaconf import OmegaConf

from steerlab import CONF_DIR, group_options
from steerlab.cli import schema
from steerlab.cli.experiment_grid import ComposedExperiment
from steerlab.reporting.closed_loop_table import closed_loop_table
from steerlab.reporting.make import make_report, summary_text
from steerlab.reporting.mlflow_runs import WALL_TIME, load_runs
from steerlab.reporting.selection import select
from steerlab.reporting.tables import paper_table
from steerlab.runs.contract import GRID_TAGS, NO_VALUE, run_tags

VARIANTS = ["baseline", "more_data", "viewpoint", "balanced", "orientations"]
DAGGER_ROWS = ["dagger1", "dagger2", "dagger3"]
LABELS = [
    "baseline (today's default)",
    "more data",
    "+ viewpoint augmentation",
    "+ balanced sampling",
    "+ orientation maps (fusion=input)",
    "+ DAgger, 1 iteration",
    "+ DAgger, 2 iterations",
    "+ DAgger, 3 iterations",
]
SCENARIOS = ["rural", "highway", "urban", "obstacles"]
NAME = "sim-steeringloss2-none-s{}"  # the runs of every variant but orientations
DAGGER_NAME = "sim-steeringloss2-input-s{}"  # orientations' (fusion=input): DAgger's base name
LEFT_OUT = {f"{NAME.format(2)}@more_data"}
DAGGER_LEFT_OUT = {(1, 3)}


def drive(autonomy: float, per_km: float, lateral: float) -> dict[str, float]:
    overall = {"autonomy": autonomy, "interventions_per_km": per_km, "mean_abs_lateral_m": lateral}
    model = {"overall": overall, **{sc: {"autonomy": autonomy} for sc in SCENARIOS}}
    model["highway"] = {"autonomy": autonomy + 0.05}
    expert = {"overall": {"autonomy": 1.0, "interventions_per_km": 0.0}}
    return drive_metrics(model, expert)


def train_metrics(run: dict) -> dict[str, float]:
    v, s = run["index"]["variant"], run["seed"]
    return {
        "test/acc@5": 0.60 + 0.03 * v + 0.01 * s,
        "test/sd": 5.0,
        "test/mae": 4.0 - 0.5 * v + 0.1 * s,
        "val/acc@5": 0.70,
        "baseline_zero/test/acc@5": 0.5,
        "baseline_zero/test/sd": 0.0,
        **drive(0.50 + 0.10 * v + 0.02 * s, 5.0 - v + 0.25 * s, 0.4 - 0.05 * v + 0.01 * s),
    }


def open_loop(run: dict) -> dict[str, float]:
    return {"test/acc@5": 0.6, "test/sd": 5.0}


def dagger_metrics(run: dict) -> dict[str, float]:
    i, s = run["dagger_iteration"], run["seed"]
    return {
        "test/acc@5": 0.65 + 0.01 * i + 0.01 * s,
        "test/sd": 5.0,
        "test/mae": 2.0,
        "val/acc@5": 0.70,
        "baseline_zero/test/acc@5": 0.5,
        "baseline_zero/test/sd": 0.0,
        **drive(0.62 + 0.10 * i + 0.02 * s, 4.0 - i + 0.25 * s, 0.2),
    }


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> str:
    root = tmp_path_factory.mktemp("drive_ablation")
    uri = new_store(root / "mlflow.db")
    grid = {"variant": VARIANTS, "seed": [0, 1, 2]}
    fill_store(
        uri,
        "drive_ablation",
        grid,
        train_metrics,
        budget=NO_VALUE,
        leave_out=LEFT_OUT,
        predictions=False,
        artifact_root=root / "artifacts",
        minutes=lambda run: 10 + 5 * run["index"]["variant"] + run["seed"],
    )
    fill_dagger(
        uri,
        "drive_ablation",
        [0, 1, 2],
        dagger_metrics,
        variant="orientations",
        iterations=3,
        train_minutes=lambda s, i: 20 + s + i,
        collect_minutes=3,
        leave_out=DAGGER_LEFT_OUT,
    )
    return uri


@pytest.fixture(scope="module")
def runs(store):
    return load_runs(store, "drive_ablation")


# --------------------------------------------------------------------------- the variants
def _flat(cfg) -> dict:
    """A composed training config without Hydra's node, as ``{dotted key: value}``."""
    out = {}

    def walk(node, prefix):
        for k, v in node.items():
            if isinstance(v, dict) and v:
                walk(v, f"{prefix}{k}.")
            else:
                out[f"{prefix}{k}"] = v

    tree = OmegaConf.to_container(cfg, resolve=False)
    tree.pop("hydra")
    walk(tree, "")
    return out


def _changes(a: str, b: str) -> dict:
    """What composing ``variant=b`` changes against ``variant=a``: ``{key: (a's, b's)}``."""
    fa, fb = (_flat(composed_config("train", [f"variant={v}"])) for v in (a, b))
    return {k: (fa.get(k), fb.get(k)) for k in fa.keys() | fb.keys() if fa.get(k) != fb.get(k)}


def test_the_variants_are_cumulative_steps_from_todays_default():
    assert group_options("variant") == sorted(VARIANTS)
    default = _flat(composed_config("train", []))
    assert default["variant.name"] == "baseline"  # conf/train.yaml's default
    baseline = OmegaConf.load(CONF_DIR / "variant" / "baseline.yaml")
    assert baseline == {"variant": {"name": "baseline"}}  # nothing else
    steps = [
        {
            "dataset.sim.n_train": (100, 400),
            "dataset.sim.scenario": ("rural", "mixed"),
            "trainer.max_epochs": (12, 4),
        },
        # twice the frames at half the epochs: the same 128,000 frames seen
        {"dataset.sim.viewpoint_copies": (0, 1), "trainer.max_epochs": (4, 2)},
        {"data.sampling.balanced": (False, True)},
        {"fusion.at": ("none", "input")},
    ]
    for a, b, step in zip(VARIANTS[:-1], VARIANTS[1:], steps, strict=True):
        assert _changes(a, b) == {"variant.name": (a, b), **step}, (a, b)


def test_every_variant_passes_the_schema_and_tags_its_runs(tmp_path):
    for variant in VARIANTS:
        cfg = as_run(composed_config("train", [f"variant={variant}"]), tmp_path)
        schema.check(cfg, "train")
        assert run_tags(cfg, "sim", "/data", {})["variant"] == variant
    cfg = as_run(composed_config("dagger", ["experiment=drive_ablation"]), tmp_path)
    schema.check(cfg, "dagger")
    assert cfg.variant.name == "orientations"  # the recipe's variant is DAgger's default
    assert cfg.data.sampling.balanced and cfg.dataset.sim.viewpoint_copies == 1
    assert "variant" in GRID_TAGS
    # a config from before the variants (no variant node): "-"
    old = OmegaConf.create(
        {
            "loss": {"name": "mae"},
            "fusion": {"at": "none"},
            "seed": 0,
            "trainer": {"precision": "auto"},
            "paths": {"output_dir": "/x"},
        }
    )
    assert run_tags(old, "sim", "/data", {})["variant"] == NO_VALUE


def test_the_experiment_drives_every_scenario_without_video():
    cfg = composed_config("train", ["experiment=drive_ablation"])
    assert cfg.task_name == "drive_ablation"
    cl = cfg.closed_loop
    assert (cl.enabled, cl.episodes, list(cl.scenarios), cl.video) == (True, 8, SCENARIOS, None)
    assert dict(cfg.hydra.sweeper.params) == {
        "variant": "baseline,more_data,viewpoint,balanced,orientations",
        "seed": "0,1,2",
    }


# --------------------------------------------------------------------------- the grid
def test_grid_rows_are_the_variants_then_dagger_iterations():
    g = grid_of("drive_ablation")
    assert g.row_keys == ["variant"] and g.rows == [*VARIANTS, *DAGGER_ROWS]
    assert [g.labels[r] for r in g.rows] == LABELS
    assert g.dagger_rows == DAGGER_ROWS  # dagger.iterations of conf/dagger.yaml: 3
    assert g.row_tags["balanced"] == {"variant": "balanced"}
    assert g.row_tags["dagger2"] == {"variant": "orientations", "dagger_iteration": "2"}
    # the orientations variant sets fusion.at: only the loss is every row's
    assert g.fixed == {"loss": "steeringloss2", "camera": "native"}
    native = {"loss": "steeringloss2", "camera": "native"}
    assert g.row_fixed["balanced"] == {**native, "fusion": "none"}
    assert g.row_fixed["dagger1"] == {**native, "fusion": "input"}
    assert g.seeds == [0, 1, 2] and g.mlflow_experiment == "drive_ablation"
    assert g.title.startswith("Models that drive: baseline, + more data")


# --------------------------------------------------------------------------- selection
def test_load_runs_leaves_out_dagger_parents_and_times_every_run(runs):
    # 14 training runs + 3 x 4 DAgger iterations less one; the 3 parent runs are not training runs
    assert len(runs) == 14 + 11
    assert not runs["run_name"].str.startswith("dagger-").any()
    one = runs[(runs["variant"] == "viewpoint") & (runs["seed"] == 1)]
    assert one[WALL_TIME].tolist() == [pytest.approx(21.0)]  # 10 + 5 * 2 + 1
    it = runs[(runs["dagger_iteration"] == "2") & (runs["seed"] == 0)]
    assert it["run_name"].tolist() == ["sim-steeringloss2-input-s0-dagger2"]
    # from the parent's start: iterations 0, 1, 2 (20, 21, 22 min) and two collections (3 min)
    assert it[WALL_TIME].tolist() == [pytest.approx(69.0)]
    zero = runs[(runs["dagger_iteration"] == "0") & (runs["seed"] == 2)]
    assert zero[WALL_TIME].tolist() == [pytest.approx(22.0)]


def test_rows_match_tags_not_names_and_dagger_iteration_0_is_no_balanced_run(store, runs):
    sel = select(grid_of("drive_ablation"), runs)
    st = sel.status
    assert len(st) == 8 * 3 and list(st["row"].drop_duplicates()) == [*VARIANTS, *DAGGER_ROWS]
    chosen = runs.set_index("run_id")
    for row in VARIANTS:
        ids = st.loc[(st["row"] == row) & (st["status"] == "finished"), "run_id"]
        assert set(chosen.loc[ids, "variant"]) == {row}
        assert chosen.loc[ids, "dagger_iteration"].isna().all()  # never a DAgger iteration
    for k, row in enumerate(DAGGER_ROWS, 1):
        ids = st.loc[(st["row"] == row) & (st["status"] == "finished"), "run_id"]
        assert set(chosen.loc[ids, "dagger_iteration"]) == {str(k)}
    line = st[(st["row"] == "dagger3") & (st["seed"] == 2)].iloc[0]
    assert line["run_name"] == "sim-steeringloss2-input-s2-dagger3" and line["runs"] == 1

    kinds = sorted((p.kind, p.what, p.detail) for p in sel.problems)
    zero_note = (
        "variant=orientations, dagger_iteration=0 is not in the grid (DAgger's iteration 0: expert "
        "data only; the variant's row is its own runs)"
    )
    assert kinds == [
        ("missing", "sim-steeringloss2-input-s1-dagger3 (variant=orientations)", "no run"),
        ("missing", "sim-steeringloss2-none-s2 (variant=more_data)", "no run"),
        *[("outside-grid", f"{DAGGER_NAME.format(s)}-dagger0", zero_note) for s in range(3)],
    ]


def test_dagger_runs_outside_a_grid_without_dagger_rows(mlflow_store):
    grid = {"fusion": ["none"], "loss": ["mae"], "seed": [0]}
    fill_store(mlflow_store, "closed_loop", grid, open_loop, budget=NO_VALUE, predictions=False)
    fill_dagger(
        mlflow_store,
        "closed_loop",
        [0],
        dagger_metrics,
        variant="baseline",
        iterations=1,
        train_minutes=lambda s, i: 1.0,
        collect_minutes=1.0,
    )
    sel = select(grid_of("closed_loop"), load_runs(mlflow_store, "closed_loop"))
    notes = {(p.what, p.detail) for p in sel.problems if p.kind == "outside-grid"}
    # same loss/fusion tags as the closed_loop row RGB · SteeringLoss2, yet not its runs
    why = "a DAgger iteration (dagger_iteration={}); the grid has no DAgger rows"
    assert notes == {(f"{NAME.format(0)}-dagger{i}", why.format(i)) for i in (0, 1)}
    line = sel.status[(sel.status["row"] == "none+steeringloss2")].iloc[0]
    assert line["status"] == "missing"


# --------------------------------------------------------------------------- the tables
def test_closed_loop_table_rows_cells_and_wall_time(runs):
    t = closed_loop_table(grid_of("drive_ablation"), runs)
    assert t is not None and t.index == ["data set", "variant"]
    assert [r.labels[1] for r in t.rows] == [
        *LABELS,
        "expert driver",
        "zero steering",
        "all-zeros baseline",
    ]
    header = t.header()[2:]
    assert header[3:6] == ["autonomy (%)", "interventions/km", "mean |lateral| (m)"]
    assert header[1:3] == ["test acc@5 (%)", "test MAE (deg)"]
    assert header[-5:] == [
        "autonomy highway (%)",
        "autonomy rural (%)",
        "autonomy urban (%)",
        "autonomy obstacles (%)",
        "wall time (min)",
    ]
    balanced = t.row("balanced").cells  # v = 3; iteration 0 would give 64 %
    assert balanced["overall:autonomy"].text == "82.0 ± 2.0 (n=3)"
    assert balanced["overall:interventions_per_km"].text == "2.25 ± 0.25 (n=3)"
    assert balanced["overall:mean_abs_lateral_m"].text == "0.260 ± 0.010 (n=3)"
    assert balanced["test:acc@5"].text == "70.0 ± 1.0 (n=3)"
    assert balanced["test:mae"].text == "2.60 ± 0.10 (n=3)"
    assert balanced["highway:autonomy"].text == "87.0 ± 2.0 (n=3)"
    assert balanced["run:wall_time"].text == "26.0 ± 1.0 (n=3)"  # 25, 26, 27 min
    assert t.row("baseline").cells["run:wall_time"].text == "11.0 ± 1.0 (n=3)"

    d1, d2 = t.row("dagger1").cells, t.row("dagger2").cells
    assert d1["overall:autonomy"].text == "74.0 ± 2.0 (n=3)"
    assert d2["overall:autonomy"].text == "84.0 ± 2.0 (n=3)"
    assert d2["overall:interventions_per_km"].text == "2.25 ± 0.25 (n=3)"
    assert d1["run:wall_time"].text == "46.0 ± 2.0 (n=3)"  # 44, 46, 48 min
    assert d2["run:wall_time"].text == "72.0 ± 3.0 (n=3)"  # 69, 72, 75 min
    assert d2["run:wall_time"].mean == pytest.approx(72.0)
    assert d2["run:wall_time"].std == pytest.approx(3.0)

    # left out: more_data's seed 2, DAgger iteration 3 of seed 1
    assert t.row("more_data").cells["overall:autonomy"].text == "2/3 seeds"
    assert t.row("dagger3").cells["run:wall_time"].text == "2/3 seeds"
    assert not t.row("dagger3").complete
    expert = t.row("expert").cells  # the 19 finished runs of the grid, no iteration 0
    assert expert["overall:autonomy"].text == "100.0 ± 0.0 (n=22)"
    assert expert["run:wall_time"].text == "-"

    partial = closed_loop_table(grid_of("drive_ablation"), runs, partial=True)
    d3 = partial.row("dagger3").cells["run:wall_time"]  # seeds 0 and 2: 95 and 103 min
    assert d3.text == "99.0 ± 5.7 (n=2) [2/3 seeds]" and d3.status == "partial"
    more = partial.row("more_data").cells["run:wall_time"]  # seeds 0, 1: 15, 16 min
    assert more.text == "15.5 ± 0.7 (n=2) [2/3 seeds]"


def test_paper_table_has_every_row(runs):
    paper = paper_table(grid_of("drive_ablation"), runs)
    assert [r.labels[0] for r in paper.rows] == [*LABELS, "all-zeros baseline"]
    assert paper.row("dagger1").cells["sim:acc@5"].text == "67.0 ± 1.0 (n=3)"
    assert paper.row("viewpoint").cells["sim:acc@5"].text == "67.0 ± 1.0 (n=3)"


def test_the_report_command_rebuilds_the_table(store, tmp_path, cli):
    out = tmp_path / "rep"
    proc = cli("report", "experiment=drive_ablation", f"tracking_uri={store}", f"out={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.splitlines()
    closed = lines[lines.index("Closed-loop table:") + 2 :]
    assert closed[0].startswith("| data set | variant | val acc@5 (%) | test acc@5 (%) |")
    assert closed[0].endswith("| autonomy obstacles (%) | wall time (min) |")
    assert any(
        line.startswith("| sim | + DAgger, 2 iterations |") and "| 72.0 ± 3.0 (n=3) |" in line
        for line in closed
    )
    assert "  missing: sim-steeringloss2-none-s2 (variant=more_data) (no run)" in lines
    assert "  missing: sim-steeringloss2-input-s1-dagger3 (variant=orientations) (no run)" in lines
    assert "is incomplete: 2 expected runs missing" in proc.stderr
    written = (out / "closed_loop_table.md").read_text()
    assert "| sim | + balanced sampling |" in written
    assert (out / "runs.csv").read_text().count("\n") == 1 + 8 * 3


def test_make_report_summary_names_the_rows(store, tmp_path):
    report = make_report(
        ComposedExperiment("drive_ablation"), store, tmp_path / "out", summary_run=False
    )
    text = summary_text(report)
    assert "drive_ablation: Models that drive" in text
    assert "22 of 24 expected runs finished" in text
    assert report.closed_loop is not None
    ids = [r.id for r in report.closed_loop.rows]
    assert ids[:8] == [f"closed_loop-sim-{r}" for r in [*VARIANTS, *DAGGER_ROWS]]
