"""Runs reused across experiments (``steerlab.runs.fingerprints``,
``steerlab.reporting.borrowed``): the results fingerprint of the paper tables' shared rows, a
``reuse=true`` job that does not train, and the report that finds the reused run by its
fingerprint."""

from __future__ import annotations

import json
import logging
from types import SimpleNamespace

import pytest
from hydra import compose, initialize_config_dir
from mlflow import MlflowClient
from omegaconf import OmegaConf

from steerlab import CONF_DIR
from steerlab.cli.training_plan import results_config, results_fingerprint
from steerlab.runs.contract import TAG_CONFIG_FINGERPRINT
from steerlab.training.run import reused_metrics


@pytest.fixture
def composed():
    """``composed(*overrides)``: the training config as a sweep job composes it."""

    def make(*overrides: str):
        with initialize_config_dir(version_base="1.3", config_dir=str(CONF_DIR)):
            return compose("train", overrides=list(overrides), return_hydra_config=True)

    return make


def test_the_paper_tables_shared_rows_have_one_fingerprint(composed):
    fp = lambda *o: results_fingerprint(composed(*o, "budget=standard"))  # noqa: E731
    rgb = fp("experiment=table1", "loss=steeringloss2", "seed=1")
    assert rgb == fp("experiment=table2", "fusion=none", "seed=1")
    maps = fp("experiment=table2", "fusion=input", "seed=1")
    assert maps == fp("experiment=table3", "fusion=input", "seed=1")
    assert len({rgb, maps, fp("experiment=table2", "fusion=none", "seed=2")}) == 3
    assert fp("experiment=table1", "loss=mae", "seed=1") != rgb


#: the recipe as the command line it was measured with (docs/closed-loop.md)
RECIPE_COMMAND_LINE = (
    "dataset.sim.scenario=mixed",
    "dataset.sim.n_train=400",
    "dataset.sim.n_val=40",
    "dataset.sim.n_test=80",
    "dataset.sim.viewpoint_copies=1",
    "fusion=input",
    "trainer.max_epochs=5",
    "closed_loop.enabled=true",
    "closed_loop.episodes=32",
    "closed_loop.seed=1",
    "closed_loop.workers=2",
    "closed_loop.video=null",
    "camera=native",
)


def test_the_recipe_experiment_is_the_measured_command_line(composed):
    """experiment=recipe trains what the documented command line trains (one fingerprint, so
    a seed trained either way is reused by the other), and its RGB row differs only in fusion."""
    recipe = composed("experiment=recipe", "seed=2")
    assert results_fingerprint(recipe) == results_fingerprint(
        composed(*RECIPE_COMMAND_LINE, "seed=2")
    )
    sim = recipe.dataset.sim
    assert (sim.scenario, sim.n_train, sim.n_val, sim.n_test) == ("mixed", 400, 40, 80)
    assert recipe.data.sampling.balanced is False and recipe.loss.name == "steeringloss2"
    rgb = composed("experiment=recipe", "seed=2", "fusion=none")
    assert results_fingerprint(rgb) != results_fingerprint(recipe)
    assert results_config(rgb)["dataset"] == results_config(recipe)["dataset"]


def test_what_cannot_change_results_is_not_fingerprinted(composed):
    base = composed("experiment=table2", "fusion=none")
    same = composed(
        "experiment=table2",
        "fusion=none",
        "task_name=elsewhere",
        "compute.threads=1",
        "closed_loop.workers=4",
        "run_name=mine",
        "reuse=false",
        "trainer.log_every_n_steps=1",
        "paths.root_dir=/elsewhere",
    )
    assert results_fingerprint(base) == results_fingerprint(same)
    for change in ("trainer.max_epochs=7", "dataset.sim.n_test=21", "model.optimizer.lr=1e-4"):
        other = composed("experiment=table2", "fusion=none", change)
        assert results_fingerprint(other) != results_fingerprint(base), change
    assert "root" not in results_config(base)["dataset"]  # the simulator's data is its config
    folder = composed("dataset=folder", "dataset.root=/data/mine")
    assert results_config(folder)["dataset"]["root"] == "/data/mine"


@pytest.mark.parametrize(
    ("tag", "says"), [("table1", "(r, experiment table1)"), ("-", "(r, MLflow experiment 7)")]
)
def test_the_reuse_line_names_the_experiment_the_run_came_from(caplog, tag, says):
    """A run with an ``experiment=`` choice is named by it; one without (tag "-") by its MLflow
    experiment, not by the empty tag."""
    cfg = OmegaConf.create({"optimized_metric": "val/acc@5"})
    info = SimpleNamespace(run_id="abc", run_name="r", experiment_id="7")
    data = SimpleNamespace(metrics={"val/acc_at_5": 0.5}, tags={"experiment": tag})
    with caplog.at_level(logging.INFO, logger="steerlab.train"):
        metrics = reused_metrics(cfg, SimpleNamespace(info=info, data=data))
    assert metrics["val/acc@5"] == 0.5
    assert f"reuse=true: run abc {says} has this config's results" in caplog.text


@pytest.mark.slow
def test_a_row_another_table_trained_is_reused_and_reported(tmp_path, sim_root, cli):
    """Table 1's SteeringLoss2 run, then Table 2's RGB job: it does not train; Table 2's report
    takes Table 1's run for that row, found by the fingerprint."""
    data = [f"dataset.root={sim_root}", "dataset.progress=false", "budget=smoke"]
    first = cli("train", "experiment=table1", "loss=steeringloss2", *data)
    assert first.returncode == 0, first.stderr[-3000:]
    again = cli("train", "experiment=table2", "fusion=none", *data)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "reuse=true: run " in again.stdout + again.stderr
    assert "experiment table1" in again.stdout + again.stderr
    maps = cli("train", "experiment=table2", "fusion=input", *data)
    assert maps.returncode == 0, maps.stderr[-3000:]

    client = MlflowClient(f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}")
    table1 = client.get_experiment_by_name("table1").experiment_id
    table2 = client.get_experiment_by_name("table2").experiment_id
    (rgb,) = client.search_runs([table1])
    (own,) = client.search_runs([table2])  # the orientation run only
    assert own.data.tags["fusion"] == "input"
    assert rgb.data.tags[TAG_CONFIG_FINGERPRINT] != own.data.tags[TAG_CONFIG_FINGERPRINT]

    rep = cli("report", "experiment=table2", "partial=true", "output=json", "summary_run=false")
    assert rep.returncode == 0, rep.stderr[-3000:]
    rows = {r["row"]: r for r in json.loads(rep.stdout)["rows"]}
    assert rows["none"]["n_seeds"] == 1 and rows["input"]["n_seeds"] == 1
    assert rows["none"]["metrics"]["acc@5"]["values"] == [
        pytest.approx(100 * rgb.data.metrics["test/acc_at_5"])
    ]
    assert rows["input"]["vs_reference"]["acc@5"]["n"] == 1
    text = cli("report", "experiment=table2", "partial=true", "summary_run=false")
    assert f"reused: sim-steeringloss2-none-s0 (run {rgb.info.run_id} of experiment table1" in (
        text.stdout
    )
