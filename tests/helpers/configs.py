"""Commands' configs composed as the commands compose them (Hydra's compose API), with the run
folder a Hydra run would set."""

from __future__ import annotations

import copy
import functools
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

from steerlab import CONF_DIR


def compose_config(
    config_name: str, overrides: list[str] | None = None, config_dir: Path = CONF_DIR
) -> DictConfig:
    """``config_dir/<config_name>.yaml`` with ``overrides``, the ``hydra`` node included."""
    with initialize_config_dir(str(config_dir), version_base="1.3"):
        return compose(config_name, overrides=list(overrides or []), return_hydra_config=True)


def composed_config(
    config_name: str, overrides: list[str] | None = None, config_dir: Path = CONF_DIR
) -> DictConfig:
    """``compose_config``, composed once per test process for each config and overrides
    (a composition takes a tenth of a second, a copy a hundredth): a copy of its own each call.
    For tests that compose the same configs (every option of every group); the configs do not
    change while the tests run."""
    return copy.deepcopy(_composed(config_name, tuple(overrides or ()), Path(config_dir)))


@functools.cache
def _composed(config_name: str, overrides: tuple[str, ...], config_dir: Path) -> DictConfig:
    return compose_config(config_name, list(overrides), config_dir)


def as_run(cfg: DictConfig, output_dir: Path) -> DictConfig:
    """``cfg`` as the current run's config (``${hydra:...}`` resolves), its run folder
    ``paths.output_dir`` set to ``output_dir``."""
    HydraConfig.instance().set_config(cfg)
    if "paths" in cfg and "output_dir" in cfg.paths:
        with open_dict(cfg):
            cfg.paths.output_dir = str(output_dir)
    return cfg
