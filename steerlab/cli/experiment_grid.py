"""An experiment's configs as Hydra composes them, for the report: ``ComposedExperiment``
(``reporting.grid.ExperimentConfigs``).

The training config is composed with the experiment (``conf/train.yaml`` +
``conf/experiment/<name>.yaml``), its sweep ``hydra.sweeper.params`` is parsed by Hydra's
override parser exactly as the basic sweeper parses it (``a,b,c``, ``choice(a,b)``,
``range(0,3)``), and the tag a run of each grid row carries (``loss.name``, ``fusion.at``,
``camera.mode``, ``variant.name``) is read from that row's composed job config."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf

from steerlab import CONF_DIR
from steerlab.catalog.datasets import generator_version
from steerlab.cli.training_plan import results_fingerprint
from steerlab.compat.internals import hydra_set_aside
from steerlab.errors import ConfigError, check_choice
from steerlab.reporting.grid import (
    ROW_GROUPS,
    ROW_JOIN,
    ExpectedGrid,
    RowFingerprints,
    dagger_row,
    list_experiments,
    row_label,
)
from steerlab.runs.contract import NO_VALUE, TAG_DAGGER_ITERATION


@dataclass(frozen=True)
class ComposedExperiment:
    """``conf/experiment/<name>.yaml`` (of ``conf_dir``) as ``python -m steerlab.train -m
    experiment=<name>`` composes it; ``ConfigError`` for a name that is no experiment."""

    name: str
    conf_dir: Path = CONF_DIR

    def __post_init__(self) -> None:
        check_choice("experiment", self.name, list_experiments(self.conf_dir))

    @property
    def path(self) -> Path:
        return Path(self.conf_dir) / "experiment" / f"{self.name}.yaml"

    def grid(self, budget: str | None = None) -> ExpectedGrid:
        """What ``python -m steerlab.train -m experiment=<name> [budget=<budget>]`` runs (a
        budget may set the seeds: ``budget=decisive`` sweeps five; ``budget`` None, ``-`` or
        not a ``conf/budget`` option: the experiment's own sweep)."""
        where, base_overrides = self.path.name, [f"experiment={self.name}"]
        if budget is not None and (Path(self.conf_dir) / "budget" / f"{budget}.yaml").is_file():
            base_overrides.append(f"budget={budget}")
        with _compose_api(Path(self.conf_dir)):
            base = _compose(where, base_overrides)
            seeds, datasets, values = _swept(where, base)
            rows = _sweep_rows(self.name, where, base_overrides, values)
            if "variant" in values:
                _add_dagger_rows(rows, where, base_overrides)
            if datasets is not None:
                datasets = [
                    str(_compose(where, [*base_overrides, f"dataset={d}"]).dataset.name)
                    for d in datasets
                ]
        # a group no row sweeps, with the same tag in every row's job: runs must carry it
        fixed = {
            g: str(base[g][key])
            for g, key in ROW_GROUPS.items()
            if g not in values and all(f.get(g) == str(base[g][key]) for f in rows.fixed.values())
        }
        return ExpectedGrid(
            experiment=self.name,
            mlflow_experiment=str(base.task_name),
            title=_title(self.path) or self.name,
            row_keys=list(values),
            rows=list(rows.tags),
            row_tags=rows.tags,
            labels=rows.labels,
            seeds=seeds,
            fixed=fixed,
            row_fixed=rows.fixed,
            row_overrides=rows.overrides,
            datasets=datasets,
            dagger_rows=rows.dagger,
        )

    def row_fingerprints(
        self, grid: ExpectedGrid, wanted: list[tuple[str, str]], budget: str | None
    ) -> RowFingerprints:
        """Each ``(row, dataset)`` of ``wanted``'s training config as the sweep's job composes
        it (``experiment=<name>``, the row's overrides, ``budget=`` unless None or ``-``,
        ``dataset=``), as its results fingerprint of a seed. A row without overrides (a DAgger
        row) or a data set that is no ``conf/dataset`` option is left out."""
        base = [f"experiment={grid.experiment}"]
        if budget not in (None, NO_VALUE):
            base.append(f"budget={budget}")
        datasets = {p.stem for p in (Path(self.conf_dir) / "dataset").glob("*.yaml")}
        out = {}
        with _compose_api(Path(self.conf_dir)):
            for row, dataset in wanted:
                overrides = grid.row_overrides.get(row)
                if overrides is None or dataset not in datasets:
                    continue
                cfg = _compose(self.path.name, [*base, *overrides, f"dataset={dataset}"])
                out[(row, dataset)] = _SeededFingerprint(cfg)
        return out


@dataclass
class _SeededFingerprint:
    """The results fingerprint of a composed training config, of the seed it is called with."""

    cfg: DictConfig

    def __call__(self, seed: int) -> str:
        self.cfg.seed = int(seed)
        return results_fingerprint(self.cfg, generator_version(self.cfg.dataset.get("name")))


@dataclass
class _Rows:
    """What the rows of a sweep's jobs carry (``ExpectedGrid``'s fields of the same names)."""

    tags: dict[str, dict[str, str]] = field(default_factory=dict)
    fixed: dict[str, dict[str, str]] = field(default_factory=dict)
    overrides: dict[str, list[str]] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)
    dagger: list[str] = field(default_factory=list)


@contextmanager
def _compose_api(conf_dir: Path) -> Iterator[None]:
    """Hydra's compose API on ``conf_dir``, also inside a running Hydra app (the report
    command): Hydra keeps one global instance, so the app's is set aside for the block."""
    with (
        hydra_set_aside(),
        initialize_config_dir(
            version_base="1.3", config_dir=str(conf_dir), job_name="steerlab_report"
        ),
    ):
        yield


def _compose(where: str, overrides: list[str], config_name: str = "train") -> DictConfig:
    """The training config (or another command's, ``config_name``) with ``overrides``; a
    composition error names the experiment file."""
    try:
        return compose(config_name, overrides=overrides, return_hydra_config=True)
    except HydraException as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"{where}: {' '.join(overrides)}: {first}") from None


def sweep_values(where: str, params: dict[str, Any]) -> dict[str, list[str]]:
    """Each swept key's values, as Hydra's basic sweeper expands ``key=value``: ``a,b,c``,
    ``choice(a,b)``, ``range(0,3)``; a single value sweeps one."""
    parser = OverridesParser.create()
    values = {}
    for key, value in params.items():
        try:
            override = parser.parse_override(f"{key}={value}")
        except HydraException as exc:
            raise ConfigError(f"{where}.{key}={value!r}: cannot read the values ({exc})") from None
        if override.is_sweep_override() and not override.is_discrete_sweep():
            raise ConfigError(f"{where}.{key}={value!r}: give a,b,c, choice(a,b) or range(a,b)")
        if override.is_sweep_override():
            values[str(key)] = list(override.sweep_string_iterator())
        else:
            values[str(key)] = [override.get_value_element_as_str()]
    return values


def _swept(where: str, base: DictConfig) -> tuple[list[int], list[str] | None, dict]:
    """The seeds, the data sets (None if not swept) and the row groups' values (group ->
    values, in the order written) of the composed config ``base``'s sweep."""
    params = base.hydra.sweeper.get("params")
    params = {} if params is None else OmegaConf.to_container(params, resolve=False)
    values = sweep_values(f"{where}: hydra.sweeper.params", params)
    try:
        seeds = [int(s) for s in values.pop("seed", [str(base.seed)])]
    except ValueError:
        raise ConfigError(f"{where}: hydra.sweeper.params.seed must be integers") from None
    datasets = values.pop("dataset", None)
    if not values or any(k not in ROW_GROUPS for k in values):
        raise ConfigError(
            f"{where}: a report needs one or more of {', '.join(ROW_GROUPS)} swept "
            f"(besides seed and dataset) and nothing else; hydra.sweeper.params sweeps "
            f"{sorted(values) or 'none'}"
        )
    return seeds, datasets, values


def _sweep_rows(experiment: str, where: str, base_overrides: list[str], values: dict) -> _Rows:
    """One row per combination of the swept groups' values (the first group the outer loop),
    from that row's composed job config (as the sweep composes it): the tags its runs carry."""
    row_keys = list(values)
    rows = _Rows()
    for combo in itertools.product(*(values[k] for k in row_keys)):
        choices = [f"{k}={v}" for k, v in zip(row_keys, combo, strict=True)]
        job = _compose(where, [*base_overrides, *choices])
        tags = {k: str(job[k][ROW_GROUPS[k]]) for k in row_keys}
        row = ROW_JOIN.join(tags.values())
        rows.tags[row] = tags
        rows.overrides[row] = choices
        # the other groups' tags as this row's job has them (a variant may set fusion.at)
        rows.fixed[row] = {
            g: str(job[g][key])
            for g, key in ROW_GROUPS.items()
            if g not in values and g in job and key in job[g]
        }
    rows.labels.update({r: row_label(experiment, tags) for r, tags in rows.tags.items()})
    return rows


def _add_dagger_rows(rows: _Rows, where: str, base_overrides: list[str]) -> None:
    """Add the DAgger rows ``dagger1`` .. ``dagger<N>`` (N: ``dagger.iterations`` of the
    experiment's DAgger config) to ``rows``: the last row's tags plus the iteration."""
    last = list(rows.tags.values())[-1]
    dagger = _compose(where, base_overrides, "dagger").dagger
    for k in range(1, int(dagger.iterations) + 1):
        row, label = dagger_row(k)
        rows.tags[row] = {**last, TAG_DAGGER_ITERATION: str(k)}
        rows.fixed[row] = rows.fixed[ROW_JOIN.join(last.values())]
        rows.labels[row] = label
        rows.dagger.append(row)


def _title(path: Path) -> str:
    """The first comment line of an experiment file (not Hydra's ``# @package`` line)."""
    for line in path.read_text().splitlines():
        if line.startswith("#") and "@package" not in line:
            return line.lstrip("#").strip()
    return ""
