"""Typed checks of composed configs: a wrongly typed or out-of-range value, a key the config
does not have or options that contradict each other stop with one line naming the key, the
value and what is expected, before any data is generated or MLflow run is opened (the
scaffold calls ``check`` before the command runs, in every job of a multirun)::

    steerlab: error: trainer.max_epochs='abc' is not valid: expected an integer >= -1 or null

Each command's config is a dataclass (``SCHEMAS``): ``train_schema.TrainConfig``, the others
in ``command_schemas``, the groups several commands share in ``group_schemas``, and a node
with a library options class (``dagger``, ``closed_loop``) has that class, declared once with
its defaults; the annotations are ``steerlab.schema.annotations``', pydantic checks them
(``steerlab.schema.validation``), and the options that contradict each other are
``contradictions``'. Every value a user can type has a type there (a
choice is a ``Literal``: its message is ``check_choice``'s). A range is declared where no
library class checks it before the work starts (the learning rate, the schedule, Lightning's
options, the closed loop after training) and for every number a search may sweep (the data
module's, the network's, the losses': ``steerlab.cli.search_check`` checks a search space
against them before its study opens); the simulator's ranges stay ``SimConfig``'s, named by
key through ``steerlab.errors.config_scope``. ``paths`` (any folder or URI) and ``hydra``
(Hydra's own) are not checked.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import InterpolationResolutionError

from steerlab.cli.contradictions import check_contradictions
from steerlab.schema.validation import check_node

#: config name -> ``module:class`` of its schema (imported when that command runs: the
#: training schema imports torch and Lightning for their option lists)
SCHEMAS = {
    "train": "steerlab.cli.train_schema:TrainConfig",
    "dagger": "steerlab.cli.train_schema:DaggerConfig",
    "drive": "steerlab.cli.command_schemas:DriveConfig",
    "predict": "steerlab.cli.command_schemas:PredictConfig",
    "export": "steerlab.cli.command_schemas:ExportConfig",
    "heldout": "steerlab.cli.train_schema:HeldOutConfig",
    "inspect": "steerlab.cli.command_schemas:InspectConfig",
    "calibrate": "steerlab.cli.command_schemas:CalibrateConfig",
    "report": "steerlab.cli.command_schemas:ReportConfig",
}
#: top-level nodes no schema checks
UNCHECKED = ("paths", "hydra")


def schema_of(config_name: str) -> type | None:
    """The schema dataclass of ``conf/<config_name>.yaml`` (None for a config without one)."""
    where = SCHEMAS.get(config_name)
    if where is None:
        return None
    module, name = where.split(":")
    return getattr(importlib.import_module(module), name)


def checked_data(cfg: DictConfig) -> dict[str, Any]:
    """``cfg`` as the plain Python its schema checks (``plain``, less
    ``UNCHECKED``)."""
    return plain(cfg, skip=UNCHECKED)


def check(cfg: DictConfig, config_name: str) -> None:
    """Raise ``ConfigError`` for the first value of ``cfg`` that its schema refuses, then for
    options that contradict each other."""
    schema = schema_of(config_name)
    if schema is None:
        return
    data = checked_data(cfg)
    check_node(data, schema)
    check_contradictions(data, config_name)


# --------------------------------------------------------------------------- the config as data
def plain(node: Any, skip: Sequence[str] = ()) -> Any:
    """``node`` (a config node) as plain Python, interpolations resolved; keys left ``???``,
    keys whose interpolation cannot be resolved, keys starting with ``_`` (but ``_target_``)
    and ``node``'s keys in ``skip`` are left out: they are not checked."""
    if isinstance(node, DictConfig):
        out = {}
        for name in node:
            if name in skip or (str(name).startswith("_") and name != "_target_"):
                continue
            if OmegaConf.is_missing(node, name):
                continue
            try:
                value = node[name]
                out[name] = plain(value)
            except (InterpolationResolutionError, _Unresolved):
                continue
        return out
    if isinstance(node, ListConfig):
        try:
            return OmegaConf.to_container(node, resolve=True)
        except InterpolationResolutionError:
            raise _Unresolved from None
    return node


class _Unresolved(Exception):
    """A list whose interpolation cannot be resolved here: the command meets the error where
    it reads the value, as without the check (``out: .../${report.experiment}`` with the
    experiment left ``???`` is the report's "experiment is required")."""
