"""Each option is declared once: where a library options class is a config node's schema, the
node's YAML holds that class's defaults, key for key (a value the YAML places under ``paths``
aside)."""

from __future__ import annotations

import dataclasses
import inspect

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from steerlab import CONF_DIR
from steerlab.evaluation.drive_options import ClosedLoopOptions
from steerlab.imitation.options import DaggerOptions
from steerlab.training.held_out_camera import HeldOutCameraOptions

#: (the config, its node, the node's options class, keys whose YAML value is a path under
#: ``paths`` that a notebook has no default for)
NODES = [
    ("dagger", "dagger", DaggerOptions, ()),
    ("train", "closed_loop", ClosedLoopOptions, ("baseline_cache",)),
    ("drive", "closed_loop", ClosedLoopOptions, ("baseline_cache",)),
    ("heldout", "heldout", HeldOutCameraOptions, ()),
]


#: the values a config requires (``???``) before it composes
_REQUIRED = {"drive": ["ckpt=x"], "heldout": ["run=x"]}


def _listed(value):
    return [_listed(v) for v in value] if isinstance(value, list | tuple) else value


@pytest.mark.parametrize(("config_name", "node", "options", "paths"), NODES)
def test_the_yaml_holds_the_options_defaults(config_name, node, options, paths):
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF_DIR)):
        cfg = compose(config_name, overrides=_REQUIRED.get(config_name, []))
    yaml = OmegaConf.to_container(cfg[node], resolve=False)
    defaults = {k: _listed(v) for k, v in dataclasses.asdict(options()).items()}
    assert list(yaml) == list(defaults), "the YAML's keys, in the schema's order"
    for key in paths:
        assert str(yaml.pop(key)).startswith("${paths."), key
        defaults.pop(key)
    assert yaml == defaults


def test_the_commands_options_are_the_library_classes():
    from steerlab.cli.group_schemas import ClosedLoop
    from steerlab.cli.train_schema import DaggerConfig

    assert ClosedLoop is ClosedLoopOptions
    assert {f.name: f.type for f in dataclasses.fields(DaggerConfig)}["dagger"] in (
        DaggerOptions,
        "DaggerOptions",
    )


# --------------------------------------------------------------------------- library classes
def _signature_defaults(func) -> dict:
    return {
        k: p.default
        for k, p in inspect.signature(func).parameters.items()
        if p.default is not inspect.Parameter.empty
    }


def _field_defaults(cls) -> dict:
    return {
        f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING
    }


def _library_defaults() -> list[tuple[str, list[str], dict]]:
    """(config, overrides, where: node -> the defaults the library class that takes it has)."""
    from steerlab.catalog.datasets import SOURCES
    from steerlab.data.augment import ClipAugment
    from steerlab.data.canonical import CanonicalCamera
    from steerlab.data.datamodule import SteeringDataModule
    from steerlab.data.sampling import ClipSampling
    from steerlab.models.pilotnet import EncoderConfig
    from steerlab.models.steering_net import SteeringNet
    from steerlab.sim.config import SimConfig
    from steerlab.training.losses import LOSSES
    from steerlab.training.module import OPTIMIZER_DEFAULTS, SCHEDULER_DEFAULTS

    net = {**_field_defaults(EncoderConfig), **_signature_defaults(SteeringNet)}
    nodes = {
        "data": _signature_defaults(SteeringDataModule),
        "data.augment": _field_defaults(ClipAugment),
        "data.sampling": _field_defaults(ClipSampling),
        "model.net": net,
        "model.optimizer": OPTIMIZER_DEFAULTS,
        "model.scheduler": SCHEDULER_DEFAULTS,
        "dataset.sim": _field_defaults(SimConfig),
    }
    cases = [
        ("train", [], nodes),
        ("train", ["camera=canonical"], {"camera": _field_defaults(CanonicalCamera)}),
    ]
    for name, cls in LOSSES.items():
        cases.append(("train", [f"loss={name}"], {"loss": _signature_defaults(cls)}))
    for name, source in SOURCES.items():  # the readers (the simulator's node is SimConfig's)
        cases.append(("train", [f"dataset={name}"], {"dataset": _signature_defaults(source)}))
    return cases


@pytest.mark.parametrize(("config_name", "overrides", "nodes"), _library_defaults())
def test_the_library_classes_defaults_are_the_configs(config_name, overrides, nodes):
    """A notebook user who builds ``SteeringDataModule``, ``SteeringNet``, ``SimConfig``, a loss
    or the canonical camera without an option gets the command line's value of it: every
    parameter a config node and the library class that takes it both name has one default."""
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF_DIR)):
        cfg = compose(config_name, overrides=overrides)
    differ = []
    for node, defaults in nodes.items():
        yaml = OmegaConf.to_container(OmegaConf.select(cfg, node), resolve=False)
        for key, value in yaml.items():
            interpolated = isinstance(value, str) and value.startswith("${")  # a path, a copy
            if key not in defaults or isinstance(value, dict) or interpolated:
                continue
            if _listed(defaults[key]) != value:
                differ.append(f"{node}.{key}: config {value!r}, library {defaults[key]!r}")
    assert not differ, "\n".join(differ)
