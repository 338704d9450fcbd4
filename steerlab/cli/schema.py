"""Typed checks of composed configs: a wrongly typed or out-of-range value stops with one line
naming the key, the value and what is expected, before any data is generated or MLflow run is
opened (the scaffold calls ``check`` before the command runs, in every job of a multirun)::

    steerlab: error: trainer.max_epochs='abc' is not valid: expected an integer >= -1 or null

Each command's config is a dataclass (``SCHEMAS``): ``train_schema.TrainConfig``, the others
in ``command_schemas``, the groups several commands share in ``groups``; the annotations and
how they are checked are ``typecheck``'s. Every value a user can type has a type there (a
choice is a ``Literal``: its message is ``check_choice``'s). A range is declared where no
library class checks it before the work starts (the learning rate, the schedule, Lightning's
options, the closed loop after training); the ranges the classes check when they are built
(the network's, the losses', the data module's, the simulator's) stay theirs, named by key
through ``steerlab.errors.config_scope``. ``paths`` (any folder or URI) is not checked.
"""

from __future__ import annotations

import importlib

from omegaconf import DictConfig

from steerlab.cli.typecheck import check_node

#: config name -> ``module:class`` of its schema (imported when that command runs: the
#: training schema imports torch and Lightning for their option lists)
SCHEMAS = {
    "train": "steerlab.cli.train_schema:TrainConfig",
    "dagger": "steerlab.cli.dagger_schema:DaggerConfig",
    "drive": "steerlab.cli.command_schemas:DriveConfig",
    "predict": "steerlab.cli.command_schemas:PredictConfig",
    "export": "steerlab.cli.command_schemas:ExportConfig",
    "inspect": "steerlab.cli.command_schemas:InspectConfig",
    "calibrate": "steerlab.cli.command_schemas:CalibrateConfig",
    "report": "steerlab.cli.command_schemas:ReportConfig",
}


def schema_of(config_name: str) -> type | None:
    """The schema dataclass of ``conf/<config_name>.yaml`` (None for a config without one)."""
    where = SCHEMAS.get(config_name)
    if where is None:
        return None
    module, name = where.split(":")
    return getattr(importlib.import_module(module), name)


def check(cfg: DictConfig, config_name: str) -> None:
    """Raise ``ConfigError`` for the first value of ``cfg`` that its schema refuses."""
    schema = schema_of(config_name)
    if schema is not None:
        check_node(cfg, schema)
