"""Every class of wrong input a new user types stops with steerlab's one line, exit code 2, before
any data, MLflow run or study file: a group option there is no file of (the optional groups
included, before Hydra composes), Hydra's composition errors (an unknown key and whether
``+key=`` would do, a value that cannot be merged, a bad override, a sweep without ``-m``, a bad
flag), keys added with ``+`` that the schema lacks, a search space that cannot work (checked
before the study opens) and options that contradict each other. In process (``cli``)."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers.commands import one_error_line

from steerlab import group_options

SEARCH = "hparams_search=sim_optuna"


def assert_nothing_made(root: Path) -> None:
    """No data, cache, MLflow store or study file under ``root``: at most the run folder
    Hydra makes before a single run's config is checked."""
    outputs = root / "outputs"
    made = {p.name for p in outputs.iterdir()} if outputs.exists() else set()
    assert made <= {"runs"}, made


def choices(group: str) -> str:
    return ", ".join(group_options(group))


# --------------------------------------------------------------------------- group options
@pytest.mark.parametrize(
    ("args", "group", "bad"),
    [
        (["-m", "experiment=table1", "budget=decisiv"], "budget", "decisiv"),  # the issue's
        (["experiment=tabel1"], "experiment", "tabel1"),
        (["variant=fancy"], "variant", "fancy"),
        (["-m", "hparams_search=sim_optna"], "hparams_search", "sim_optna"),
        (["debug=smok"], "debug", "smok"),
        (["-m", "loss=mae,huber"], "loss", "huber"),  # each option of a sweep
        (["budget_data=smoke_livi"], "budget_data", "smoke_livi"),
    ],
)
def test_a_group_option_without_its_file_names_the_options(args, group, bad, cli, tmp_path):
    line = one_error_line(cli("train", *args))
    assert line == (
        f"steerlab: error: {group}={bad!r} is not valid; choose one of: {choices(group)}"
    )
    assert not (tmp_path / "outputs").exists()  # refused before Hydra made anything


def test_other_commands_check_their_groups_too(cli, tmp_path):
    line = one_error_line(cli("dagger", "debug=smok"), "debug='smok'")
    assert line.endswith(f"choose one of: {choices('debug')}")
    line = one_error_line(cli("drive", "loss=mae"))
    assert line.startswith("steerlab: error: loss=mae: drive has no config group loss; its groups:")
    assert not (tmp_path / "outputs").exists()


def test_hydras_own_group_option_is_one_line(cli, tmp_path):
    line = one_error_line(cli("train", "hydra/launcher=nope"), "hydra/launcher='nope'", "basic")
    assert "joblib" in line
    assert_nothing_made(tmp_path)


# --------------------------------------------------------------------------- unknown keys
def test_an_unknown_key_names_the_valid_ones_and_says_plus_would_not_do(cli, tmp_path):
    line = one_error_line(cli("train", "data.sampling.powr=2"))
    assert line == (
        "steerlab: error: data.sampling.powr: no such key (did you mean data.sampling.power?); "
        "valid keys of data.sampling: balanced, bin_deg, power; +data.sampling.powr=2 would not "
        "be valid either: data.sampling takes only these keys"
    )
    assert_nothing_made(tmp_path)


@pytest.mark.parametrize(
    ("override", "advice"),
    [
        ("trainer.max_steps=5", "+trainer.max_steps=5 (a parameter of lightning.pytorch.Trainer)"),
        ("tags.owner=me", "+tags.owner=me"),
        ("dataset.sim.fps=5", "+dataset.sim.fps=5"),  # the simulator's, not in sim.yaml
    ],
)
def test_a_key_plus_would_add_says_so(override, advice, cli, tmp_path):
    key = override.partition("=")[0]
    line = one_error_line(cli("train", override))
    assert line == f"steerlab: error: {key} is not in the config: add it with {advice}"
    assert_nothing_made(tmp_path)


@pytest.mark.parametrize(
    ("override", "says"),
    [
        ("+data.sampling.powr=2", "data.sampling.powr: no such key (did you mean data.samp"),
        ("+trainer.max_step=5", "trainer.max_step: no such key (did you mean trainer.max_steps?)"),
        ("+dataset.sim.n_trian=3", "dataset.sim.n_trian: no such key (did you mean dataset.sim.n"),
    ],
)
def test_a_key_added_with_plus_that_the_schema_lacks_is_refused(override, says, cli, tmp_path):
    line = one_error_line(cli("train", override))  # the default run: before its data
    assert line.startswith(f"steerlab: error: {says}")
    assert_nothing_made(tmp_path)


# --------------------------------------------------------------------------- other composition
@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (
            ["dataset.sim.viewpoint_shift_m_range={a:1}"],
            "dataset.sim.viewpoint_shift_m_range={a:1} is not valid: a mapping cannot replace a "
            "list; expected a pair of numbers",
        ),
        (["data.batch_size=[1,"], "'data.batch_size=[1,' could not be parsed: no viable "),
        (["loss=mae,mse"], "loss=mae,mse: several values are a sweep, which needs -m; for a"),
        (["+seed=1"], "+seed=1: seed is in the config already: write seed=1 (or ++seed=1"),
        (["~data.foo"], "~data.foo: data.foo is not in the config: nothing to delete"),
        (["+loss=mae"], "+loss=mae: loss is chosen already (without +: loss=mae)"),
        (["--cfgg"], "unrecognized arguments: --cfgg; usage: python -m steerlab.train [-m]"),
        (["-m", "seed=0,1", "hydra.job.chdr=true"], "hydra.job.chdr: no such key (did you mean"),
    ],
)
def test_hydras_errors_are_one_line(args, expected, cli, tmp_path):
    line = one_error_line(cli("train", *args))
    assert line.startswith(f"steerlab: error: {expected}")
    assert_nothing_made(tmp_path)


def test_a_later_job_of_a_sweep_is_composed_before_the_first_runs(cli, tmp_path):
    """``loss.beta`` is SteeringLoss2's: the sweep's second job (mae) cannot be composed."""
    line = one_error_line(
        cli("train", "-m", "debug=smoke", "loss=steeringloss2,mae", "loss.beta=1")
    )
    assert line.startswith("steerlab: error: loss.beta: no such key; valid keys of loss: name,")
    assert_nothing_made(tmp_path)


# --------------------------------------------------------------------------- search spaces
@pytest.mark.parametrize(
    ("sweep", "says"),
    [
        (
            "+data.sampling.powr=choice(1,2)",  # the issue's: 30 FAILED trials before
            "search space: +data.sampling.powr=choice(1,2): data.sampling.powr: no such key",
        ),
        (
            "model.optimizer.lr=interval(-1.0,0.1)",
            "search space: model.optimizer.lr=interval(-1.0,0.1): model.optimizer.lr=-1.0 is not "
            "valid: expected a number > 0",
        ),
        (
            "model.optimizer.lr=interval(1e-4,abc)",
            "'model.optimizer.lr=interval(1e-4,abc)' could not be parsed",
        ),
        ("loss=choice(mae,huber)", "loss='huber' is not valid; choose one of: mae, mse"),
    ],
)
def test_a_search_space_that_cannot_work_stops_before_the_study(sweep, says, cli, tmp_path):
    line = one_error_line(cli("train", "-m", SEARCH, "debug=smoke", sweep))
    assert line.startswith(f"steerlab: error: {says}")
    assert_nothing_made(tmp_path)  # no optuna.db, no MLflow store: the multirun never started


# --------------------------------------------------------------------------- contradictions
@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["register_as=m1", "log_model=false"], "but log_model=false logs none"),  # the issue's
        (["register_as=m1", "test=false"], "but test=false logs none"),
        (["register_as=m1", "logger=csv"], "but without the MLflow logger"),
    ],
)
def test_register_as_needs_a_logged_model(args, says, cli, tmp_path):
    line = one_error_line(cli("train", *args))  # the default run: before its data
    assert line.startswith(
        f"steerlab: error: register_as='m1' registers the run's logged model, {says}"
    )
    assert_nothing_made(tmp_path)


def test_other_contradictions_are_refused(cli, tmp_path):
    video = ["closed_loop.enabled=true", "closed_loop.scenarios=[rural]"]
    line = one_error_line(cli("train", *video))
    assert line == (
        "steerlab: error: closed_loop.video='obstacles' is not one of closed_loop.scenarios "
        "[rural]: no episode of it is driven; choose one of: rural, null (no video)"
    )
    line = one_error_line(cli("train", "trainer.min_epochs=5", "trainer.max_epochs=2"))
    assert "trainer.min_epochs=5 is more than trainer.max_epochs=2" in line
    assert_nothing_made(tmp_path)
