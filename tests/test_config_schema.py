"""Typed configs (``steerlab.cli.schema``): a wrongly typed or out-of-range value is one
``steerlab: error:`` line naming the key, exit code 2, before any data or MLflow run; every
option of every config group passes; library errors name config keys (``config_scope``)."""

from __future__ import annotations

import dataclasses
import sys
import typing
from pathlib import Path

import mlflow
import pytest
from helpers.commands import one_error_line
from helpers.configs import as_run, composed_config
from omegaconf import OmegaConf

from steerlab import (
    calibrate,
    dagger,
    drive,
    export,
    group_options,
    heldout,
    inspect,
    predict,
    report,
    train,
)
from steerlab.catalog.datasets import source_from_config
from steerlab.cli import schema
from steerlab.cli.scaffold import command
from steerlab.errors import ConfigError, config_scope, key_scope
from steerlab.models import PilotNetEncoder, SteeringNet

COMMANDS = {
    m.main.config_name: m.main
    for m in (train, inspect, drive, predict, export, calibrate, dagger, heldout)
}
COMMANDS["report"] = report.main
#: the wrongly typed values of the task, each with its key
BAD_VALUES = [
    "trainer.max_epochs=abc",
    "model.optimizer.lr=abc",
    "loss.alpha=abc",
    "seed=abc",
    "data.height=abc",
    "data.seq_len=2.5",
    "trainer.devices=abc",
    "model.optimizer.lr=0",
]
TRAIN_GROUPS = ("dataset", "fusion", "loss", "model", "trainer", "logger", "callbacks", "debug")
TRAIN_GROUPS += ("budget", "experiment", "closed_loop", "variant", "hparams_search")


def composed(config_name: str, overrides: list[str], tmp_path: Path | None = None):
    """``config_name``'s config as its command composes it, the run folder set as in a run."""
    cfg = composed_config(config_name, overrides, COMMANDS[config_name].config_dir)
    return as_run(cfg, tmp_path or Path("/tmp/run"))


def refused(config_name: str, overrides: list[str]) -> ConfigError:
    with pytest.raises(ConfigError) as err:
        schema.check(composed(config_name, overrides), config_name)
    return err.value


# --------------------------------------------------------------------------- the command line
def assert_nothing_made(root: Path) -> None:
    """No data generated, no cache, no MLflow store: at most the run folder Hydra makes."""
    made = {p.name for p in (root / "outputs").iterdir()} if (root / "outputs").exists() else set()
    assert made <= {"runs"}, made


@pytest.mark.parametrize("override", BAD_VALUES)
def test_a_badly_typed_value_is_one_line_and_exit_2(override, tmp_path, cli):
    key, value = override.split("=")
    line = one_error_line(cli("train", "debug=smoke", override), key)
    shown = value if value[0].isdigit() else repr(value)
    assert line.startswith(f"steerlab: error: {key}={shown} is not valid: expected ")
    assert_nothing_made(tmp_path)


def test_the_default_run_is_refused_before_any_data(tmp_path, cli):
    """Without ``debug=smoke``: the default run would generate its simulator data first.
    (``python -m steerlab.train`` in a subprocess: tests/test_cli_in_process.py, slow.)"""
    line = one_error_line(cli("train", "trainer.max_epochs=abc"), "trainer.max_epochs")
    assert line == (
        "steerlab: error: trainer.max_epochs='abc' is not valid: expected an integer >= -1 or null"
    )
    assert_nothing_made(tmp_path)


def test_every_job_of_a_sweep_is_checked_and_recorded(tmp_path, cli, mlflow_store):
    env = {"MLFLOW_TRACKING_URI": mlflow_store}  # a store with its tables made (seconds saved)
    proc = cli("train", "-m", "debug=smoke", "model.optimizer.lr=0,abc", env=env)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    err = proc.stderr
    assert "steerlab: error: 2 of 2 sweep jobs failed" in err
    assert "model.optimizer.lr=0 is not valid: expected a number > 0" in err
    assert "model.optimizer.lr='abc' is not valid: expected a number > 0" in err
    assert not (tmp_path / "outputs" / "data").exists()
    client = mlflow.MlflowClient(mlflow_store)
    (exp,) = [e for e in client.search_experiments() if e.name == "train"]
    runs = client.search_runs([exp.experiment_id])
    assert sorted(r.info.status for r in runs) == ["FAILED", "FAILED"]  # none trained


def test_the_scaffold_hands_a_refused_sweep_job_to_the_command(tmp_path, monkeypatch):
    ran, failed = [], []

    def job_failed(cfg, exc):
        failed.append(exc)
        return None

    probe = command("train", job_failed=job_failed)(lambda cfg: ran.append(cfg.trainer.max_epochs))
    monkeypatch.setenv("STEERLAB_ROOT", str(tmp_path))
    monkeypatch.setattr(
        sys, "argv", ["probe", "-m", "logger=none", "debug=smoke", "trainer.max_epochs=abc,2"]
    )
    probe()
    assert ran == [2]
    (exc,) = failed
    assert isinstance(exc, ConfigError) and exc.keys == ("trainer.max_epochs",)


# --------------------------------------------------------------------------- good values pass
@pytest.mark.parametrize("group", TRAIN_GROUPS)
def test_every_option_of_every_training_group_passes(group, tmp_path):
    for option in group_options(group):
        extra = ["dataset.root=/data"] if group == "dataset" and option != "sim" else []
        cfg = composed("train", [f"{group}={option}", *extra], tmp_path)
        schema.check(cfg, "train")
        assert not undeclared(cfg, schema.schema_of("train")), (group, option)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_config_passes_and_is_declared(name, tmp_path):
    cfg = composed(name, [], tmp_path)
    schema.check(cfg, name)  # ??? values (ckpt=...) are the command's to name
    assert not undeclared(cfg, schema.schema_of(name))


def test_interpolations_nulls_and_added_keys(tmp_path):
    good = [
        "data.width=${data.height}",
        "data.eval_context=null",
        "trainer.max_epochs=null",
        "+tags.owner=me",
        "+trainer.max_steps=5",  # a parameter of the trainer's _target_ (Lightning's Trainer)
        "+callbacks.mine={_target_:x.Y}",  # callbacks take more entries
        "trainer.devices=[0,1]",
        "trainer.devices='0,1'",
        "trainer.precision=16",
        "resume=/some/run",
    ]
    schema.check(composed("train", good, tmp_path), "train")
    err = refused("train", ["model.optimizer.lr=${seed}"])  # resolved before the check: 0
    assert str(err) == "model.optimizer.lr=0 is not valid: expected a number > 0"


@pytest.mark.parametrize(
    "override, message",
    [
        ("fusion.at=conv9", "fusion.at='conv9' is not valid; choose one of: none, input, conv1"),
        ("loss.unit=radians", "loss.unit='radians' is not valid; choose one of: rad, deg"),
        ("data.clip_stride=0", "data.clip_stride=0 is not valid: expected an integer >= 1 or null"),
        ("data.clip_jitter=1", "data.clip_jitter=1 is not valid: expected true or false"),
        ("seed=-1", "seed=-1 is not valid: expected an integer in [0, 4294967295]"),
        ("loss.alpha=true", "loss.alpha=True is not valid: expected a number"),
        ("loss.alpha=nan", "loss.alpha=nan is not valid: expected a number"),
        ("dataset.crop.top=2.5", "dataset.crop.top=2.5 is not valid: expected an integer or null"),
        ("dataset.sim.n_train=x", "dataset.sim.n_train='x' is not valid: expected an integer"),
        ("dataset.sim.hfov_deg_range=[a,1]", "dataset.sim.hfov_deg_range=['a', 1] is not valid"),
        ("closed_loop.scenarios=[moon]", "closed_loop.scenarios='moon' is not valid; choose"),
        ("closed_loop.video=moon", "closed_loop.video='moon' is not valid; choose one of: rural"),
        ("closed_loop.scenarios=[]", "closed_loop.scenarios=[] is not valid: expected a non-emp"),
        ("trainer.precision=17", "trainer.precision=17 is not valid: expected one of: auto, "),
        ("trainer.devices=0", "trainer.devices=0 is not valid: expected a number of devices"),
        ("model.scheduler.every_frames=0", "model.scheduler.every_frames=0 is not valid"),
        ("dataset.name=nope", "dataset.name='nope' is not valid; choose one of: sim, folder"),
        ("run_name=7", "run_name=7 is not valid: expected a string or null"),
        # ranges a search may sweep (the library classes check them again when built)
        ("data.batch_size=0", "data.batch_size=0 is not valid: expected an integer >= 1"),
        ("loss.beta=0", "loss.beta=0 is not valid: expected a number > 0"),
        (
            "model.net.dropout=1.0",
            "model.net.dropout=1.0 is not valid: expected a number in [0, 1)",
        ),
        ("data.sampling.power=-1", "data.sampling.power=-1 is not valid: expected a number >= 0"),
    ],
)
def test_refusals_name_the_key_the_value_and_what_is_expected(override, message):
    err = refused("train", [override])
    assert str(err).startswith(message) and "\n" not in str(err)
    assert err.keys == (override.split("=")[0],)


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "+data.sampling.powr=2",
            "data.sampling.powr: no such key (did you mean data.sampling.power?); valid keys of "
            "data.sampling: balanced, bin_deg, power",
        ),
        ("+trainer.max_step=5", "trainer.max_step: no such key (did you mean trainer.max_steps?)"),
        (
            "+dataset.sim.n_trian=3",
            "dataset.sim.n_trian: no such key (did you mean dataset.sim.n_t",
        ),
        ("+loss.delta=1", "loss.delta: no such key (did you mean loss.beta?); valid keys of loss:"),
        ("+callbacks.lr_monitor.every=1", "callbacks.lr_monitor.every: no such key;"),
    ],
)
def test_a_key_added_that_the_schema_lacks_is_refused(override, message):
    err = refused("train", [override])
    assert str(err).startswith(message) and "\n" not in str(err)
    assert err.keys == (override[1:].split("=")[0],)


@pytest.mark.parametrize(
    "config_name, overrides, message",
    [
        ("train", ["register_as=m1", "log_model=false"], "but log_model=false logs none"),
        ("train", ["register_as=m1", "test=false"], "but test=false logs none"),
        ("train", ["register_as=m1", "logger=none"], "without the MLflow logger"),
        ("dagger", ["register_as=m1", "log_model=false"], "but log_model=false logs none"),
        ("train", ["trainer.min_epochs=3", "trainer.max_epochs=2"], "is more than trainer.max_"),
        (
            "train",
            ["closed_loop.enabled=true", "closed_loop.video=urban"],
            "closed_loop.video='urb",
        ),
        ("drive", ["closed_loop.scenarios=[rural]"], "closed_loop.video='obstacles' is not one of"),
    ],
)
def test_contradictory_options_are_refused(config_name, overrides, message):
    assert message in str(refused(config_name, [*overrides, "closed_loop.scenarios=[rural]"]))


def test_options_that_only_look_contradictory_pass(tmp_path):
    fine = [
        ["register_as=m1"],  # log_model=true, test=true, logger=mlflow: the defaults
        ["closed_loop.scenarios=[rural]"],  # closed_loop.enabled=false: the video is not made
        ["trainer.min_epochs=1", "trainer.max_epochs=0"],  # 0: no training at all
    ]
    for overrides in fine:
        schema.check(composed("train", overrides, tmp_path), "train")


def test_other_commands_refuse_their_badly_typed_values():
    assert str(refused("inspect", ["data.width=0"])).startswith("data.width=0 is not valid")
    assert str(refused("inspect", ["check_images=maybe"])).startswith("check_images='maybe'")
    assert str(refused("predict", ["fps=abc"])).startswith("fps='abc' is not valid: expected")
    assert str(refused("export", ["formats=onnx"])).endswith("expected a list of strings")
    assert str(refused("calibrate", ["pattern=[9,x]"])).startswith("pattern=[9, 'x'] is not")
    assert str(refused("drive", ["closed_loop.episodes=0"])).startswith("closed_loop.episodes=0")
    assert str(refused("report", ["partial=2"])).startswith("partial=2 is not valid")


# --------------------------------------------------------------------------- config_scope
def test_library_errors_name_their_parameter_and_a_scope_names_the_key():
    with pytest.raises(ConfigError, match=r"^lstm_hidden=-1 must be >= 1$"):
        SteeringNet(lstm_hidden=-1)
    net_key = r"^model\.net\.lstm_hidden=-1 must be >= 1$"
    with pytest.raises(ConfigError, match=net_key) as err, config_scope("model.net"):
        SteeringNet(lstm_hidden=-1)
    assert err.value.keys == ("model.net.lstm_hidden",)
    small = r"^data\.height x data\.width = 10x200 is too small"
    sizes = config_scope("model.net", input_height="data.height", input_width="data.width")
    with pytest.raises(ConfigError, match=small), sizes:
        PilotNetEncoder(input_height=10)
    parts = config_scope(parts={"net": "model.net", "net.fusion": "fusion.at"})
    conv9 = r"^fusion\.at='conv9' is not valid"
    # key_scope("net"): a class building a part from its own parameter ``net``
    with pytest.raises(ConfigError, match=conv9), parts, key_scope("net"):
        SteeringNet(fusion="conv9")


def test_the_data_set_source_names_its_dataset_keys():
    with pytest.raises(ConfigError, match=r"^dataset\.root is not set: .* dataset\.root=PATH"):
        source_from_config({"name": "livi", "root": None})
    with pytest.raises(ConfigError, match=r"^dataset=livi has unknown keys \['rott'\]"):
        source_from_config({"name": "livi", "root": "/x", "rott": 1})
    with pytest.raises(ConfigError, match=r"^dataset\.crop has unknown keys \['up'\]"):
        source_from_config({"name": "folder", "root": "/x", "crop": {"up": 1}})


def test_an_error_without_keys_leaves_a_scope_unchanged():
    with pytest.raises(ConfigError, match=r"^plain message$") as err, config_scope("model.net"):
        raise ConfigError("plain message")
    assert err.value.keys == ()


# --------------------------------------------------------------------------- helpers
def undeclared(cfg, schema_type: type) -> list[str]:
    """The leaf keys of ``cfg`` (not ``paths``, ``_target_``) that ``schema_type`` lacks."""
    data = OmegaConf.to_container(cfg, resolve=False)
    data.pop("paths", None)
    data.pop("hydra", None)
    return _undeclared(data, schema_type, "")


def _undeclared(node: dict, tp, key: str) -> list[str]:
    tp = _unwrap(tp, node)
    if tp is typing.Any or typing.get_origin(tp) is dict or not dataclasses.is_dataclass(tp):
        return []
    hints = typing.get_type_hints(tp, include_extras=True)
    out = []
    for name, value in node.items():
        sub = f"{key}.{name}" if key else name
        if name.startswith("_"):
            continue
        if name not in hints:
            if not (isinstance(value, dict) and all(k.startswith("_") for k in value)):
                out.append(sub)  # (a node of only ``_target_`` holds nothing to type)
        elif isinstance(value, dict):
            out += _undeclared(value, hints[name], sub)
    return out


def _unwrap(tp, node: dict):
    """``tp`` without ``Annotated``/``None``; the member of a tagged union ``node`` names."""
    if typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    members = [a for a in typing.get_args(tp) if a is not type(None)]
    if len(members) > 1 and all(dataclasses.is_dataclass(m) for m in members):
        for m in members:
            hints = typing.get_type_hints(m, include_extras=True)
            if typing.get_args(hints["name"]) == (node.get("name"),):
                return m
    if len(members) == 1:
        return _unwrap(members[0], node)
    return tp


def test_every_command_has_a_schema():
    assert set(schema.SCHEMAS) == set(COMMANDS)
