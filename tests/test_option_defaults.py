"""Each option is declared once: where a library options class is a config node's schema, the
node's YAML holds that class's defaults, key for key (a value the YAML places under ``paths``
aside)."""

from __future__ import annotations

import dataclasses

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
