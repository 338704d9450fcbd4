"""``python -m steerlab.report experiment=NAME``: an experiment's training runs from MLflow as the
paper's table, the extended table, the closed-loop table (when the runs drove), figures, one
offline HTML page and the MLflow summary run (the library: ``steerlab.reporting``).

Command line (Hydra, ``conf/commands/report/report.yaml``)::

    python -m steerlab.report experiment=table1 [budget=standard] [dataset=livi|livi,pandora]
                              [tracking_uri=URI] [out=DIR] [partial=true] [summary_run=false]
                              [reference=ROW] [output=text|json]
    python -m steerlab.report experiment=closed_loop      # or camera_shift: + the closed-loop table

The command composes from its own config folder, so ``experiment``, ``budget`` and ``dataset``
are plain options here, not the training command's config groups of the same names.
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ValueType
from hydra.errors import HydraException
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, ListConfig, OmegaConf

from steerlab import CONF_DIR, group_options
from steerlab.cli.experiment_grid import ComposedExperiment
from steerlab.cli.scaffold import command
from steerlab.errors import ConfigError, check_choice
from steerlab.reporting.comparison import as_json
from steerlab.reporting.grid import list_experiments
from steerlab.reporting.make import Report, make_report, summary_text
from steerlab.reporting.selection import Problem

#: the report's own config folder (``conf/commands/report/``; a wheel's ``steerlab/conf/...``)
REPORT_CONF_DIR = CONF_DIR / "commands" / "report"
OPTIONS = (
    "experiment",
    "budget",
    "dataset",
    "tracking_uri",
    "out",
    "partial",
    "summary_run",
    "reference",
    "seeds",
    "output",
)
#: what the command prints: the tables as text, or one JSON object (``comparison.as_json``)
OUTPUTS = ("text", "json")
#: dotted keys that reach Hydra as they are (``paths.root_dir=``, ``hydra.verbose=``)
NODES = ("paths", "hydra")
USAGE = "python -m steerlab.report experiment=NAME [budget=NAME] [dataset=NAME] [out=DIR] ..."


def check_command_line(argv: Sequence[str]) -> list[str]:
    """The command line, checked before Hydra reads it: an unknown option, or several values
    where the report takes one, raises ``ConfigError`` (Hydra would refuse them in several
    lines, exit 1). The one change: several data sets or seeds written ``dataset=a,b`` or
    ``seeds=0,1`` are passed as Hydra's lists ``dataset=[a,b]``, ``seeds=[0,1]`` (Hydra's run
    mode reads a bare ``a,b`` as a sweep)."""
    parser = OverridesParser.create()
    out = []
    for arg in argv:
        if not re.match(r"[A-Za-z_][\w.]*=", arg):  # a Hydra flag (--cfg job), +key=, ~key
            out.append(arg)
            continue
        key, value = arg.split("=", 1)
        if key not in OPTIONS and key.split(".")[0] not in NODES:
            raise ConfigError(f"unknown option {key!r}; valid: {', '.join(OPTIONS)}")
        try:
            kind = parser.parse_override(arg).value_type
        except HydraException:  # bad syntax: Hydra's own message says where
            kind = None
        sweep = kind not in (None, ValueType.ELEMENT)
        if key in ("dataset", "seeds") and kind == ValueType.SIMPLE_CHOICE_SWEEP:
            arg = f"{key}=[{value}]"
        elif sweep and key == "experiment":
            check_choice(key, value, list_experiments())  # names the experiments
        elif sweep:
            raise ConfigError(f"{key}={value!r} is not valid: give one value (not a sweep)")
        out.append(arg)
    return out


def dataset_names(value: Any) -> list[str] | None:
    """``dataset=`` as data set names (one name, ``a,b`` or a list), each a ``conf/dataset``
    option; None for all the data sets present."""
    if value is None:
        return None
    if isinstance(value, ListConfig | list | tuple):
        names = [str(v) for v in value]
    else:
        names = [v.strip() for v in str(value).split(",") if v.strip()]
    options = group_options("dataset")
    for name in names:
        check_choice("dataset", name, options)
    return names or None


@command("report", config_dir=REPORT_CONF_DIR, rewrite_argv=check_command_line)
def main(cfg: DictConfig) -> Report:
    """The command: check the options, make the report, print the paper table."""
    if OmegaConf.is_missing(cfg, "experiment"):
        raise ConfigError(f"experiment is required: {USAGE}")
    experiment = ComposedExperiment(str(cfg.experiment))  # ConfigError naming the experiments
    for key in ("partial", "summary_run"):
        if not isinstance(cfg[key], bool):
            raise ConfigError(f"{key}={cfg[key]!r} is not valid; choose one of: true, false")
    check_choice("output", str(cfg.output), OUTPUTS)
    report = make_report(
        experiment,
        str(cfg.tracking_uri),
        Path(to_absolute_path(str(cfg.out))),
        budget=None if cfg.budget is None else str(cfg.budget),
        datasets=dataset_names(cfg.dataset),
        partial=cfg.partial,
        summary_run=cfg.summary_run,
        reference=None if cfg.reference is None else str(cfg.reference),
        seeds=None if cfg.seeds is None else [int(s) for s in cfg.seeds],
    )
    if cfg.output == "json":
        print(json.dumps(as_json(report.comparison, report.selection.budget), allow_nan=False))
    else:
        print(summary_text(report))
    if not report.complete:
        bad = sum(p.kind in Problem.INCOMPLETE for p in report.problems)
        print(
            f"steerlab: warning: {report.paper.experiment} is incomplete: {bad} expected runs "
            "missing, failed or unfinished (listed above)",
            file=sys.stderr,
        )
    return report


if __name__ == "__main__":
    main()
