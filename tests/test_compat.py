"""Each private name of Hydra, OmegaConf, Lightning and MLflow that steerlab uses
(``steerlab.compat.internals``), tested against the installed (pinned) versions: an upgrade
that moves one fails here first."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import hydra
import mlflow
import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException, MissingConfigException
from lightning.pytorch.loggers import MLFlowLogger
from omegaconf import OmegaConf

from steerlab.compat.internals import (
    BASIC_SWEEPER,
    HydraText,
    config_root,
    dataset_entity,
    flat_params,
    hydra_args_parser,
    hydra_set_aside,
    lightning_precisions,
    logger_tracking_uri,
    reporting_through,
    split_sweep,
    tracking_uri_for,
)


@pytest.fixture
def conf(tmp_path: Path) -> Path:
    """A config with a group of two options and a node ``a: {b: 1}``."""
    root = tmp_path / "conf"
    (root / "group").mkdir(parents=True)
    (root / "config.yaml").write_text("defaults:\n  - group: x\n  - _self_\na:\n  b: 1\n")
    (root / "group" / "x.yaml").write_text("v: 1\n")
    (root / "group" / "y.yaml").write_text("v: 2\n")
    return root


def _error(conf: Path, *overrides: str) -> Exception:
    with (
        initialize_config_dir(version_base="1.3", config_dir=str(conf)),
        pytest.raises(HydraException) as info,
    ):
        compose("config", overrides=list(overrides))
    return info.value


# ----------------------------------------------------------------------------- Hydra
def test_hydra_args_parser_reads_hydra_flags():
    args = hydra_args_parser().parse_args(["-m", "--cfg", "job", "a=1", "b=2"])
    assert args.multirun and args.cfg == "job" and args.overrides == ["a=1", "b=2"]


def test_reporting_through_wraps_a_hydra_app(conf, tmp_path, monkeypatch):
    seen: list = []

    def wrap(func):
        def wrapped():
            seen.append("wrapped")
            return func()

        return wrapped

    @hydra.main(version_base="1.3", config_path=str(conf), config_name="config")
    def app(cfg):
        seen.append(cfg.a.b)

    run_dir = tmp_path / "run"
    monkeypatch.setattr(
        sys, "argv", ["app", f"hydra.run.dir={run_dir}", "hydra.output_subdir=null"]
    )
    with reporting_through(wrap):
        app()
    assert seen[0] == "wrapped" and 1 in seen
    seen.clear()
    app()  # outside the block, nothing is wrapped
    assert seen == [1]


def test_split_sweep_makes_the_basic_sweepers_jobs():
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

    assert f"{BasicSweeper.__module__}.{BasicSweeper.__name__}" == BASIC_SWEEPER
    overrides = OverridesParser.create().parse_overrides(["a=1,2", "b=x"])
    assert split_sweep(overrides) == [["a=1", "b=x"], ["a=2", "b=x"]]
    with pytest.raises(HydraException):
        split_sweep(OverridesParser.create().parse_overrides(["a=interval(0,1)"]))


def test_hydra_set_aside_restores_the_running_app(conf, tmp_path):
    with initialize_config_dir(version_base="1.3", config_dir=str(conf)):
        outer = GlobalHydra.instance().hydra
        with hydra_set_aside():
            assert not GlobalHydra.instance().is_initialized()
            with initialize_config_dir(version_base="1.3", config_dir=str(conf)):
                assert compose("config").a.b == 1
        assert GlobalHydra.instance().hydra is outer


@pytest.mark.parametrize(
    ("overrides", "pattern", "groups"),
    [
        (["a.b=1,2"], HydraText.AMBIGUOUS, ("a.b=1,2",)),
        (["a.b=choice(1,2)"], HydraText.SWEEP_WITHOUT_M, ("a.b=choice(1,2)",)),
        (["+a.b=2"], HydraText.APPEND_EXISTS, ("a.b",)),
        (["~a.zzz"], HydraText.DELETE_MISSING, ("a.zzz",)),
        (["+group=y"], HydraText.GROUP_TWICE, ("group", "y")),
    ],
)
def test_hydra_error_texts_match(conf, overrides, pattern, groups):
    message = str(_error(conf, *overrides))
    found = pattern.match(message)
    assert found and found.groups() == groups, message


def test_hydra_error_text_of_an_unknown_key_and_a_merge(conf):
    message = str(_error(conf, "a.missing=1"))
    assert message.startswith(HydraText.NO_KEY)
    assert HydraText.NO_KEY_ADD.search(message).group(1) == "a.missing=1"
    message = str(_error(conf, "+a.b=2"))
    assert HydraText.APPEND_LINE.search(message).group(1) == "a.b=2"
    exc = _error(conf, "a=[1]")
    assert str(exc).startswith(HydraText.MERGE)
    reason = str(exc.__cause__).split("\n")[0]
    assert HydraText.MERGE_KINDS.fullmatch(reason).groups() == ("Dict", "List")


def test_hydra_error_text_of_a_missing_option(conf):
    exc = _error(conf, "group=nope")
    assert isinstance(exc, MissingConfigException)
    message = str(exc)
    assert HydraText.MISSING_OPTION.search(message).group(1) == "group/nope"
    assert HydraText.OPTION_LINE.findall(message.split(HydraText.SEARCH_PATH)[0]) == ["x", "y"]


def test_hydra_error_text_points_at_its_docs(conf):
    message = str(_error(conf, "a.b=[1"))
    assert HydraText.DOCS_POINTER.search(message)
    assert "http" not in HydraText.DOCS_POINTER.sub("", message)


# ----------------------------------------------------------------------------- OmegaConf
def test_config_root_is_the_whole_config():
    cfg = OmegaConf.create({"a": {"b": {"c": 1}}})
    assert config_root(cfg.a.b) is cfg


# ----------------------------------------------------------------------------- Lightning
def test_lightning_precisions_name_the_usual_ones():
    names = lightning_precisions()
    assert {"32-true", "bf16-mixed", "16-mixed", "64", "32"} <= set(names)
    assert len(names) == len(set(names))


def test_flat_params_flatten_as_lightnings_loggers():
    assert flat_params({"a": {"b": 1, "c": {"d": "x"}}, "e": 2}) == {"a/b": 1, "a/c/d": "x", "e": 2}


def test_logger_tracking_uri(tmp_path):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    assert logger_tracking_uri(MLFlowLogger(tracking_uri=uri)) == uri


# ----------------------------------------------------------------------------- MLflow
def test_tracking_uri_for_sets_and_unsets(tmp_path, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    mlflow.set_tracking_uri(None)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    with tracking_uri_for(uri):
        assert mlflow.get_tracking_uri() == uri
    assert not mlflow.is_tracking_uri_set()


def test_dataset_entity():
    dataset = mlflow.data.from_numpy(np.zeros(3), name="zeros")
    entity = dataset_entity(dataset)
    assert entity.name == "zeros" and entity.digest == dataset.digest


# ----------------------------------------------------------------------------- nowhere else
LIBRARIES = ("hydra", "omegaconf", "lightning", "mlflow")
#: the private attributes ``internals`` reads, by name
PRIVATE_ATTRIBUTES = ("_tracking_uri", "_get_root", "_to_mlflow_entity", "run_and_report")


def _private_uses(path: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [(a.name, "") for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [(node.module, a.name) for a in node.names]
        elif isinstance(node, ast.Attribute) and node.attr in PRIVATE_ATTRIBUTES:
            out.append(f"{path}:{node.lineno}: .{node.attr}")
            continue
        else:
            continue
        for module, name in names:
            parts = module.split(".")
            private = any(p.startswith("_") for p in parts) or name.startswith("_")
            if parts[0] in LIBRARIES and private:
                out.append(f"{path}:{node.lineno}: {module} {name}".rstrip())
    return out


def test_no_private_name_of_the_libraries_outside_compat():
    package = Path(__file__).resolve().parents[1] / "steerlab"
    offenders = [
        use
        for path in sorted(package.rglob("*.py"))
        if path.parent.name != "compat"
        for use in _private_uses(path)
    ]
    assert not offenders, "private names outside steerlab/compat:\n" + "\n".join(offenders)
