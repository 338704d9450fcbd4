"""Every private name of Hydra, OmegaConf, Lightning and MLflow that steerlab uses, and every
text of Hydra's that it reads, behind a function or a constant of its own. Nothing else in
steerlab imports a private module or touches a private attribute of these libraries; each entry
here has a test against the pinned versions (``tests/test_compat.py``), so an upgrade that moves
one fails there first.

Hydra (1.3):
- ``hydra_args_parser``: ``hydra._internal.utils.get_args_parser``, Hydra's own argparse parser;
- ``reporting_through``: ``hydra._internal.utils.run_and_report`` wrapped for a block (Hydra
  reports every error of a command through it and offers no hook before a config is composed);
- ``BASIC_SWEEPER``, ``split_sweep``: the basic sweeper's dotted name and its
  ``BasicSweeper.split_arguments`` (the jobs of a ``-m`` command line);
- ``hydra_set_aside``: Hydra's global instance set aside and restored around a block (the
  compose API inside a running Hydra app);
- ``HydraText``: the texts of Hydra's composition errors that ``steerlab.cli.composition``
  turns into one line.

OmegaConf (2.3): ``config_root``: ``Node._get_root``, a node's whole config.

Lightning (2.x): ``lightning_precisions`` (``_PRECISION_INPUT``, the precision names),
``flat_params`` (``_convert_params`` + ``_flatten_dict``: the params as its loggers log them),
``logger_tracking_uri`` (``MLFlowLogger._tracking_uri``).

MLflow (3.x): ``tracking_uri_for`` (``_use_tracking_uri``: the fluent API pointed at a store
for a block, unset included afterwards), ``dataset_entity`` (``Dataset._to_mlflow_entity``).
"""

from __future__ import annotations

import re
import typing
from collections.abc import Callable, Iterator, Mapping
from contextlib import AbstractContextManager, contextmanager
from typing import Any

import hydra._internal.utils as _hydra_utils
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.global_hydra import GlobalHydra

# ------------------------------------------------------------------------------- Hydra
#: Hydra's basic sweeper, as ``hydra.sweeper._target_`` names it
BASIC_SWEEPER = "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"


def hydra_args_parser() -> Any:
    """Hydra's own ``argparse.ArgumentParser`` of a command line (``-m``, ``--cfg``, ...)."""
    return _hydra_utils.get_args_parser()


@contextmanager
def reporting_through(wrap: Callable[[Callable[[], Any]], Callable[[], Any]]) -> Iterator[None]:
    """Inside, Hydra runs each command's work (and reports its errors) as
    ``run_and_report(wrap(func))`` instead of ``run_and_report(func)``."""
    original = _hydra_utils.run_and_report

    def run_and_report(func: Any) -> Any:
        return original(wrap(func))

    _hydra_utils.run_and_report = run_and_report
    try:
        yield
    finally:
        _hydra_utils.run_and_report = original


def split_sweep(overrides: list[Any]) -> list[list[str]]:
    """Each job's overrides, as the basic sweeper makes them from parsed ``overrides`` (one
    batch); a sweep it does not take (an interval) raises Hydra's ``HydraException``."""
    (jobs,) = BasicSweeper.split_arguments(overrides, None)
    return jobs


@contextmanager
def hydra_set_aside() -> Iterator[None]:
    """Hydra's global instance cleared for the block (the compose API may initialise its
    own), the running app's put back after it."""
    global_hydra = GlobalHydra.instance()
    outer = global_hydra.hydra if global_hydra.is_initialized() else None
    global_hydra.clear()
    try:
        yield
    finally:
        if outer is not None:
            GlobalHydra.instance().clear()
            GlobalHydra.instance().initialize(outer)


class HydraText:
    """The texts of Hydra's composition errors that steerlab reads (``cli/composition.py``),
    one per case: the start of a message, or a pattern whose groups are what it needs."""

    #: an override of a key the config lacks (an OmegaConf key error is its cause)
    NO_KEY = "Could not override"
    NO_KEY_ADD = re.compile(r"use \+(\S+)")  # the line with +, Hydra's suggestion
    #: a value that cannot be merged (a mapping where a list is); the line is the 4th word on
    MERGE = "Error merging override"
    MERGE_KINDS = re.compile(r"Cannot merge (\w+)Config with (\w+)Config")
    APPEND_EXISTS = re.compile(r"Could not append to config\. An item is already at '(.*)'")
    APPEND_LINE = re.compile(r"remove \+ prefix: '(.*)'")
    DELETE_MISSING = re.compile(r"Could not delete from config\. '(.*)' does not exist")
    AMBIGUOUS = re.compile(r"Ambiguous value for argument '(.*)'")
    SWEEP_WITHOUT_M = re.compile(r"Sweep parameters '(.*)' requires --multirun")
    GROUP_TWICE = re.compile(r"Multiple values for (\S+)\. To override .* use '\S+ \S+: (.*)'")
    #: an option no file holds: its name, then the group's options, one per tab-indented line
    #: before the search path
    MISSING_OPTION = re.compile(r"Could not find '([^']*)'")
    OPTION_LINE = re.compile(r"^\t(\S+)$", re.MULTILINE)
    SEARCH_PATH = "Config search path"
    #: Hydra's pointer to its docs at the end of a message
    DOCS_POINTER = re.compile(r"\s*See https?://\S+ for details\.?")


# ------------------------------------------------------------------------------- OmegaConf
def config_root(node: Any) -> Any:
    """The whole config a node is part of (OmegaConf's own link from a node to its root)."""
    return node._get_root()


# ------------------------------------------------------------------------------- Lightning
def lightning_precisions() -> tuple[str, ...]:
    """Lightning's precision names (``32-true``, ``bf16-mixed``, ``16``, ...), as text."""
    from lightning.fabric.plugins.precision.precision import _PRECISION_INPUT

    names = (str(a) for t in typing.get_args(_PRECISION_INPUT) for a in t.__args__)
    return tuple(dict.fromkeys(names))


def flat_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` flattened (``a/b``) and converted as Lightning's loggers log hyper-parameters."""
    from lightning.fabric.utilities.logger import _convert_params, _flatten_dict

    return _flatten_dict(_convert_params(dict(params)))


def logger_tracking_uri(logger: Any) -> str:
    """The store an ``MLFlowLogger`` logs to."""
    return logger._tracking_uri


# ------------------------------------------------------------------------------- MLflow
def tracking_uri_for(uri: str) -> AbstractContextManager[None]:
    """MLflow's fluent API pointed at ``uri`` for the block, then back to what it was, unset
    included (setting back ``mlflow.get_tracking_uri()`` would make the default store,
    ./mlruns, that of whatever runs next)."""
    from mlflow.tracking._tracking_service.utils import _use_tracking_uri

    return _use_tracking_uri(uri)


def dataset_entity(dataset: Any) -> Any:
    """An ``mlflow.data.Dataset`` as the entity a ``DatasetInput`` holds."""
    return dataset._to_mlflow_entity()
