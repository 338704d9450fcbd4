"""Hyperparameter search (``python -m steerlab.train -m hparams_search=<name>``,
``steerlab.search``): Hydra's sweep grammar as Optuna distributions, the sweeper's options and
their refusals, the ask-and-tell loop with failed trials and resume, and the real command: trials
as MLflow runs of one experiment, the study in SQLite, the best trial printed, a resume."""

from __future__ import annotations

import math
import re
import time

import mlflow
import optuna
import pytest
import yaml
from helpers.commands import one_error_line, run_command
from helpers.configs import compose_config
from helpers.report_store import new_store
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.plugins import Plugins
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import TrialState

from steerlab.cli.scaffold import register_plugins
from steerlab.errors import ConfigError, config_scope
from steerlab.search import SWEEPER_PLUGIN
from steerlab.search.options import SearchOptions, make_sampler
from steerlab.search.space import parse_space
from steerlab.search.study import (
    TAG_STUDY,
    TAG_TRIAL,
    Search,
    open_storage,
    open_study,
    trials_in,
)

SEARCH = "hparams_search=sim_optuna"
SEARCHED = ["model.optimizer.lr", "data.batch_size", "loss.alpha", "loss.gamma", "loss.beta"]


def dist(text: str):
    (param,) = parse_space({"x": text}).params
    return param.distribution


# --------------------------------------------------------------------------- the grammar
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("interval(0.5, 2.0)", FloatDistribution(0.5, 2.0)),
        ("interval(0, 1)", FloatDistribution(0.0, 1.0)),  # Hydra's interval is of floats
        ("tag(log, interval(1e-4, 1e-2))", FloatDistribution(1e-4, 1e-2, log=True)),
        ("int(interval(2, 8))", IntDistribution(2, 8)),
        ("tag(int, interval(2, 8))", IntDistribution(2, 8)),
        ("tag(log, int(interval(1, 64)))", IntDistribution(1, 64, log=True)),
        ("range(1, 10, 3)", IntDistribution(1, 7, step=3)),  # Hydra's range: stop excluded
        ("range(4)", IntDistribution(0, 3)),
        ("range(0.1, 0.5, 0.1)", FloatDistribution(0.1, 0.4, step=0.1)),
        ("choice(4, 8, 16)", CategoricalDistribution([4, 8, 16])),
        ("mae,steeringloss2", CategoricalDistribution(["mae", "steeringloss2"])),
        ("choice(true, 0.5, 'a b')", CategoricalDistribution([True, 0.5, "a b"])),
    ],
)
def test_sweep_grammar_maps_to_optuna_distributions(text, expected):
    assert dist(text) == expected


def test_each_value_becomes_an_override_hydra_reads_back():
    space = parse_space(
        {
            "lr": "tag(log, interval(1e-5, 1e-3))",
            "+new.key": "choice(a, 'b c', 3)",
            "n": "range(2, 9, 2)",
        }
    )
    parser = OverridesParser.create()
    for values in ({"lr": 1.5e-05, "new.key": "b c", "n": 8}, {"lr": 0.0003, "new.key": 3, "n": 2}):
        parsed = {}
        for text in space.overrides(values):
            o = parser.parse_override(text)
            parsed[o.key_or_group] = o.value()
        assert parsed == values
    assert space.overrides({"lr": 1e-4, "new.key": "a", "n": 4})[1] == "+new.key=a"


def test_plain_values_are_fixed_and_the_command_line_wins():
    space = parse_space(
        {"seed": 0, "model": {"optimizer.lr": "interval(1e-4, 1e-3)"}, "data.batch_size": "4,8"},
        ["debug=smoke", "data.batch_size=16", "loss.beta=tag(log, interval(0.01, 1))"],
    )
    assert [p.name for p in space.params] == ["model.optimizer.lr", "loss.beta"]
    assert space.fixed == ("seed=0", "data.batch_size=16", "debug=smoke")
    assert space.first_point() == {"model.optimizer.lr": 1e-4, "loss.beta": 0.01}


@pytest.mark.parametrize(
    ("params", "says"),
    [
        ({"x": "interval(1e-4"}, "could not be parsed"),
        ({"x": "tag(log, interval(0, 1))"}, "low > 0"),
        ({"x": "interval(2, 1)"}, "is not valid"),
        ({"x": "tag(foo, interval(0, 1))"}, "unknown tag(s) ['foo']; valid tags: log, int"),
        ({"x": "tag(log, choice(1, 2))"}, "tags (log, int) apply to interval and range"),
        ({"x": "range(5, 1)"}, "the range is empty"),
        ({"x": "tag(int, interval(0.5, 3))"}, "whole numbers"),
        ({"x": "choice([1, 2], [3])"}, "numbers or strings"),
        ({"x": [1, 2]}, "expected a sweep"),
    ],
)
def test_a_bad_search_space_names_its_key(params, says):
    with pytest.raises(ConfigError) as err, config_scope("hydra.sweeper"):
        parse_space(params)
    assert err.value.keys == ("hydra.sweeper.params.x",)
    assert str(err.value).startswith("hydra.sweeper.params.x=") and says in str(err.value)


def test_a_space_with_nothing_to_search_is_refused():
    with pytest.raises(ConfigError, match="nothing to search"):
        parse_space({"seed": 0}, ["debug=smoke"])


# --------------------------------------------------------------------------- the options
@pytest.mark.parametrize(
    ("option", "value", "says"),
    [
        ("direction", "up", "direction='up' is not valid; choose one of: maximize, minimize"),
        ("n_trials", 0, "n_trials=0 is not valid: expected an integer >= 1"),
        ("n_jobs", "abc", "n_jobs='abc' is not valid"),
        ("study_name", "a b", "study_name='a b' is not valid"),
        ("storage", "outputs/optuna.db", "expected a database URL"),
        ("sampler", {"seed": 1}, "expected a mapping with _target_"),
    ],
)
def test_bad_options_are_refused_naming_the_key(option, value, says):
    with pytest.raises(ConfigError) as err:
        SearchOptions(**{"study_name": "s", option: value})
    assert says in str(err.value) and err.value.keys[0] == option


def test_the_sampler_is_made_with_its_seed_moved_on_by_the_trials_so_far():
    spec = {"_target_": "optuna.samplers.RandomSampler", "seed": 3}

    def first_draw(seed_offset: int) -> float:
        study = optuna.create_study(sampler=make_sampler(spec, seed_offset))
        return study.ask({"x": FloatDistribution(0, 1)}).params["x"]

    assert first_draw(0) == first_draw(0) != first_draw(2)
    with pytest.raises(ConfigError, match="could not be made"):
        make_sampler({"_target_": "optuna.samplers.NoSuchSampler"})
    with pytest.raises(ConfigError, match="is not a class of optuna.samplers"):
        make_sampler({"_target_": "collections.OrderedDict"})


# --------------------------------------------------------------------------- ask and tell
def _search(url: str, n_trials: int, n_jobs: int = 1, direction: str = "maximize") -> Search:
    storage = open_storage(url)
    sampler = make_sampler({"_target_": "optuna.samplers.RandomSampler", "seed": 0})
    space = parse_space({"lr": "interval(0, 1)", "bs": "choice(4, 8)"}, ["debug=smoke"])
    return Search(open_study(storage, "s", direction, sampler), space, n_trials, n_jobs)


class FakeLauncher:
    """Returns ``values`` in turn (one per job) and records the batches it was given."""

    def __init__(self, *values):
        self.values, self.batches = list(values), []

    def __call__(self, batch, first_job):
        self.batches.append((first_job, batch))
        return [self.values.pop(0) for _ in batch]


def test_failed_trials_are_told_failed_and_a_rerun_runs_only_the_missing_ones(tmp_path):
    url = f"sqlite:///{tmp_path}/db/optuna.db"  # its folder is made
    launch = FakeLauncher(0.5, None, float("nan"), 0.7)
    search = _search(url, n_trials=4, n_jobs=2)
    search.run(launch)
    assert [len(b) for _, b in launch.batches] == [2, 2] and search.missing() == 2
    states = [t.state for t in search.study.trials]
    assert states == [TrialState.COMPLETE, TrialState.FAIL, TrialState.FAIL, TrialState.COMPLETE]
    first, batch = launch.batches[0]
    assert first == 0 and batch[0][0] == "debug=smoke"
    assert batch[1][-2:] == [f"++tags.{TAG_TRIAL}=1", f"++tags.{TAG_STUDY}='s'"]

    again = FakeLauncher(0.9, 0.1)
    resumed = _search(url, n_trials=4, n_jobs=2)  # the same study, from its database
    assert trials_in(open_storage(url), "s") == 4
    resumed.run(again)
    assert [len(b) for _, b in again.batches] == [2] and resumed.missing() == 0
    results = resumed.results()
    assert (results.complete, results.failed, results.best_trial) == (4, 2, 4)
    assert results.best_value == 0.9 and results.best_params == resumed.study.trials[4].params
    resumed.run(FakeLauncher())  # complete: nothing more to launch


def test_a_crashed_job_fails_its_trial_and_is_raised_after_its_batch(tmp_path):
    search = _search(f"sqlite:///{tmp_path}/optuna.db", n_trials=4, n_jobs=2)
    with pytest.raises(RuntimeError, match="bug"):
        search.run(FakeLauncher(0.5, RuntimeError("bug"), 0.6, 0.6))
    assert [t.state for t in search.study.trials] == [TrialState.COMPLETE, TrialState.FAIL]


def test_a_study_is_not_resumed_in_the_other_direction(tmp_path):
    url = f"sqlite:///{tmp_path}/optuna.db"
    _search(url, 1)
    with pytest.raises(ConfigError, match="made with direction='maximize'"):
        _search(url, 1, direction="minimize")


# --------------------------------------------------------------------------- the configs
def test_the_search_config_composes_into_the_sweeper_and_its_space(tmp_path):
    cfg = compose_config("train", [SEARCH, "budget=decisive", f"paths.root_dir={tmp_path}"])
    sweeper = cfg.hydra.sweeper
    assert sweeper._target_ == SWEEPER_PLUGIN and cfg.task_name == "hparams_search_sim_optuna"
    assert sweeper.study_name == "hparams_search_sim_optuna"
    assert sweeper.storage == f"sqlite:///{tmp_path}/outputs/optuna.db"
    space = parse_space(sweeper.params)
    assert [p.name for p in space.params] == SEARCHED
    assert space.fixed == ("seed=0",)  # the budget's seed list is not searched


def test_the_train_command_registers_the_sweeper_with_hydra():
    register_plugins([SWEEPER_PLUGIN, "hydra_plugins.not_installed.Sweeper"])
    assert SWEEPER_PLUGIN in Plugins.instance().class_name_to_class


# --------------------------------------------------------------------------- the command
def no_runs(uri: str) -> None:
    client = mlflow.MlflowClient(uri)
    assert not client.search_runs([e.experiment_id for e in client.search_experiments()])


@pytest.mark.parametrize(
    ("override", "names"),
    [
        ("hydra.sweeper.direction=up", ["hydra.sweeper.direction", "maximize, minimize"]),
        ("hydra.sweeper.n_trials=0", ["hydra.sweeper.n_trials=0", ">= 1"]),
        ("++hydra.sweeper.params.seed='interval(1'", ["hydra.sweeper.params.seed", "parsed"]),
        ("++hydra.sweeper.n_trails=3", ["n_trails", "n_trials"]),
        ("hydra.sweeper.sampler._target_=optuna.Nope", ["hydra.sweeper.sampler", "optuna.Nope"]),
        ("++hydra.sweeper.params.loss.delta='interval(0,1)'", ["loss.delta"]),
        # the space against the schema: no trial, no study file
        ("model.optimizer.lr=interval(-1.0,0.1)", ["model.optimizer.lr=-1.0", "> 0"]),
        ("+data.sampling.powr=choice(1,2)", ["data.sampling.powr: no such key", "power"]),
        ("data.batch_size=choice(4,0)", ["data.batch_size=0", ">= 1"]),
        ("data.batch_size=interval(2,8.5)", ["data.batch_size=2.0", "an integer"]),
        ("loss=choice(steeringloss2,mae)", ["loss.alpha: no such key", "name, unit"]),
        ("+dataset.sim.fps=choice(0.5,200.0)", ["dataset.sim.fps=0.5", "[1.0, 100.0]"]),
    ],
)
def test_a_bad_search_option_is_one_line_before_any_run(override, names, cli, tmp_path):
    uri = new_store(tmp_path / "outputs" / "mlflow.db")
    one_error_line(cli("train", "-m", SEARCH, "debug=smoke", override), *names)
    no_runs(uri)
    assert not (tmp_path / "outputs" / "optuna.db").exists()
    assert not (tmp_path / "outputs" / "data").exists()


def test_a_failed_trial_is_a_failed_run_and_not_a_complete_trial(cli, tmp_path):
    uri = new_store(tmp_path / "outputs" / "mlflow.db")
    # sequences shorter than a clip: every value is valid on its own (the space passes the
    # check before the study), but no trial's generated data has a training clip, so each
    # trial's job fails once its data is read: a FAILED run
    short, trials = "dataset.sim.frames_per_sequence=choice(4,5)", "hydra.sweeper.n_trials=2"
    proc = cli("train", "-m", SEARCH, "debug=smoke", short, trials)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "steerlab: error: 2 of 2 sweep jobs failed" in proc.stderr
    assert "0 of 2 trials complete, 2 failed" in proc.stdout
    study = optuna.load_study(
        study_name="hparams_search_sim_optuna", storage=f"sqlite:///{tmp_path}/outputs/optuna.db"
    )
    assert [t.state for t in study.trials] == [TrialState.FAIL] * 2
    client = mlflow.MlflowClient(uri)
    runs = client.search_runs(
        [client.get_experiment_by_name("hparams_search_sim_optuna").experiment_id]
    )
    assert sorted(r.data.tags[TAG_TRIAL] for r in runs) == ["0", "1"]
    assert {r.info.status for r in runs} == {"FAILED"}


def _best_printed(stdout: str) -> tuple[int, float, str]:
    trial = int(re.search(r"best trial: (\d+)", stdout).group(1))
    value = float(re.search(r"best value: val/acc@5 = (\S+)", stdout).group(1))
    params = re.search(r"best params: (.*)", stdout).group(1)
    return trial, value, params


@pytest.mark.slow  # 3 smoke trainings in 2 processes: about 45 s on 2 busy cores
def test_a_search_runs_its_trials_as_mlflow_runs_and_resumes(tmp_path, sim_root):
    uri = new_store(tmp_path / "outputs" / "mlflow.db")
    args = ["-m", SEARCH, "debug=smoke", "test=false", f"dataset.root={sim_root}"]
    start = time.perf_counter()
    first = run_command("train", tmp_path, *args, "hydra.sweeper.n_trials=2", timeout=600)
    assert first.returncode == 0, first.stderr[-3000:]
    assert "2 of 2 trials complete, 0 failed" in first.stdout
    resumed = run_command("train", tmp_path, *args, "hydra.sweeper.n_trials=3", timeout=600)
    wall = time.perf_counter() - start
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    print(f"3-trial search in 2 processes: {wall:.0f} s")

    study = optuna.load_study(
        study_name="hparams_search_sim_optuna", storage=f"sqlite:///{tmp_path}/outputs/optuna.db"
    )
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 3
    assert "launching 1, 1 at a time" in resumed.stdout  # the resume ran exactly one more
    sweeps = sorted((tmp_path / "outputs" / "multiruns").iterdir())
    assert [sorted(p.name for p in s.iterdir() if p.is_dir()) for s in sweeps] == [
        ["0", "1"],
        ["0"],
    ]

    client = mlflow.MlflowClient(uri)
    experiment = client.get_experiment_by_name("hparams_search_sim_optuna")
    runs = client.search_runs([experiment.experiment_id])
    assert len(runs) == 3 and {r.info.status for r in runs} == {"FINISHED"}
    by_trial = {int(r.data.tags[TAG_TRIAL]): r for r in runs}
    assert sorted(by_trial) == [0, 1, 2]
    assert {r.data.tags[TAG_STUDY] for r in runs} == {"hparams_search_sim_optuna"}
    points = set()
    for trial in study.trials:
        run = by_trial[trial.number]
        assert set(trial.params) == set(SEARCHED)
        for name, value in trial.params.items():
            assert math.isclose(float(run.data.params[name.replace(".", "/")]), value)
        assert math.isclose(run.data.metrics["val/acc_at_5"], trial.value, rel_tol=1e-6)
        points.add(tuple(sorted(trial.params.items())))
    assert len(points) == 3  # distinct parameters

    best = study.best_trial
    number, value, params = _best_printed(resumed.stdout)
    assert (number, value) == (best.number, best.value)
    printed = dict(p.split("=", 1) for p in params.split())
    assert {k: float(v) for k, v in printed.items()} == pytest.approx(best.params)
    (results_file,) = sweeps[-1].glob("optimization_results.yaml")
    results = yaml.safe_load(results_file.read_text())
    assert results["best_params"] == best.params and results["best_value"] == best.value
    assert results["complete_trials"] == 3 and results["best_trial"] == best.number
