"""An experiment's expected runs: what ``python -m steerlab.train -m experiment=<name>`` launches.

Hydra's own machinery reads it: the training config is composed with the experiment
(``conf/train.yaml`` + ``conf/experiment/<name>.yaml``), its sweep ``hydra.sweeper.params`` is
parsed by Hydra's override parser exactly as the basic sweeper parses it (``a,b,c``,
``choice(a,b)``, ``range(0,3)``), and the tag a run of each grid row carries (``loss.name``,
``fusion.at``, ``variant.name``) is read from that row's composed job config.

A grid that sweeps ``variant`` (the drive ablation) also expects what
``python -m steerlab.dagger experiment=<name> variant=<the last variant>`` logs: rows
``dagger1`` .. ``dagger<N>`` (N = ``dagger.iterations`` of ``conf/dagger.yaml`` composed with the
experiment), matched to the training runs of those DAgger iterations by their tag
``dagger_iteration``. A row of the sweep itself never matches a DAgger iteration's run.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf

from steerlab import CONF_DIR
from steerlab.compat.internals import hydra_set_aside
from steerlab.errors import ConfigError, check_choice
from steerlab.runs.contract import (
    DAGGER_PREFIX,
    NO_VALUE,
    TAG_DAGGER_ITERATION,
    dagger_run_names,
    run_name,
)

#: the groups a grid row can vary, and the config key that becomes the run's tag
ROW_GROUPS = {"loss": "name", "fusion": "at", "camera": "mode", "variant": "name"}
#: the row groups that are part of a run's name (``<dataset>-<loss>-<fusion>-s<seed>``); the
#: others (``variant``) are told apart by their tags alone
NAMED_GROUPS = ("loss", "fusion")
ROW_LABELS = {
    "loss": {
        "mae": "MAE",
        "mse": "MSE",
        "steeringloss": "SteeringLoss",
        "steeringloss2": "SteeringLoss2",
    },
    "fusion": {"none": "none (RGB)"},
    "camera": {"native": "native camera", "canonical": "canonical camera"},
    "variant": {
        "baseline": "baseline (today's default)",
        "more_data": "more data",
        "viewpoint": "+ viewpoint augmentation",
        "balanced": "+ balanced sampling",
        "orientations": "+ orientation maps (fusion=input)",
    },
}
#: the parts of a row label where a grid sweeps both loss and fusion ("RGB · SteeringLoss2")
COMBINED_LABELS = {
    "loss": ROW_LABELS["loss"],
    "fusion": {
        "none": "RGB",
        "input": "orientations at input",
        **{f"conv{k}": f"orientations after conv{k}" for k in range(1, 6)},
    },
    "camera": {"native": "native", "canonical": "canonical"},
}
#: the camera table's rows: the paper's input against the canonical camera
CAMERA_TABLE = {
    "none+native": "RGB",
    "input+native": "RGB + maps (the paper)",
    "none+canonical": "canonical RGB",
    "input+canonical": "canonical RGB + maps",
}
#: the rows of Table 2 and of Table 2 on the recipe
RGB_VS_MAPS = {"none": "RGB", "input": "RGB + orientations"}
EXPERIMENT_ROW_LABELS = {
    "table2": RGB_VS_MAPS,
    "recipe": RGB_VS_MAPS,  # Table 2 on the recipe
    "camera_shift": COMBINED_LABELS["fusion"],
    "camera_shift_wide": COMBINED_LABELS["fusion"],
    "camera": CAMERA_TABLE,
    "camera_quick": CAMERA_TABLE,
}
#: joins the parts of a two-key row: its label ("RGB · MAE") and its tag values ("none+mae")
LABEL_JOIN = " · "
ROW_JOIN = "+"


def list_experiments(conf_dir: Path = CONF_DIR) -> list[str]:
    """The experiments a report can be made for (``conf/experiment/*.yaml``)."""
    return sorted(p.stem for p in (Path(conf_dir) / "experiment").glob("*.yaml"))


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


@dataclass(frozen=True)
class ExpectedGrid:
    """An experiment's expected runs (``expected_grid``).

    ``experiment``: its name; ``mlflow_experiment``: its ``task_name``; ``title``: the
    experiment file's first comment. ``row_keys``: the swept groups, as written (["loss"],
    ["fusion"] or, for closed_loop, ["fusion", "loss"]); ``row_key`` joins them with ``+``.
    ``rows``: the row names in sweep order (the tag value, or the tag values joined by ``+`` for
    two keys, e.g. "none+steeringloss2"; the first key is the outer loop, as in Hydra's basic
    sweeper), then the DAgger rows. ``row_tags``: row -> {group: tag value}; ``labels``: row ->
    display name ("RGB · SteeringLoss2" for two keys). ``seeds``: ints. ``fixed``: the tag value
    of each group that is not swept and that every row's job has alike (e.g. {"fusion":
    "none"}: every run must carry it). ``row_fixed``: row -> the tags of the groups it does not
    sweep, as that row's job has them (a variant may set ``fusion.at``). ``row_overrides``: row
    -> the sweep's overrides that make its job (e.g. ["loss=mae"]; none for DAgger rows).
    ``datasets``: the data sets' tag values if the sweep names data sets, else None.
    ``dagger_rows``: the DAgger rows (the module docstring): ``dagger1``.. with row tags
    ``{"variant": <the last variant>, "dagger_iteration": "1"}`` and labels "+ DAgger, 1
    iteration"; [] unless the sweep has ``variant``.

    A run is in row ``r`` when all of ``row_tags[r]`` match, and it is a DAgger iteration's run
    (tag ``dagger_iteration``) exactly when ``r`` is a DAgger row.
    """

    experiment: str
    mlflow_experiment: str
    title: str
    row_keys: list[str]
    rows: list[str]
    row_tags: dict[str, dict[str, str]]
    labels: dict[str, str]
    seeds: list[int]
    fixed: dict[str, str]
    row_fixed: dict[str, dict[str, str]]
    row_overrides: dict[str, list[str]]
    datasets: list[str] | None
    dagger_rows: list[str]

    @property
    def row_key(self) -> str:
        """The swept groups joined by ``+``: "loss", "fusion", "fusion+loss"."""
        return ROW_JOIN.join(self.row_keys)


@dataclass
class _Rows:
    """What the rows of a sweep's jobs carry (``ExpectedGrid``'s fields of the same names)."""

    tags: dict[str, dict[str, str]]
    fixed: dict[str, dict[str, str]]
    overrides: dict[str, list[str]]
    labels: dict[str, str]
    dagger: list[str]


def expected_grid(
    experiment: str, conf_dir: Path = CONF_DIR, budget: str | None = None
) -> ExpectedGrid:
    """What ``python -m steerlab.train -m experiment=<experiment> [budget=<budget>]`` runs (a
    budget may set the seeds: ``budget=decisive`` sweeps five; ``budget`` None, ``-`` or not a
    ``conf/budget`` option: the experiment's own sweep); see ``ExpectedGrid``."""
    conf_dir = Path(conf_dir)
    check_choice("experiment", experiment, list_experiments(conf_dir))
    path = conf_dir / "experiment" / f"{experiment}.yaml"
    base_overrides = [f"experiment={experiment}"]
    if budget is not None and (conf_dir / "budget" / f"{budget}.yaml").is_file():
        base_overrides.append(f"budget={budget}")
    with _compose_api(conf_dir):
        base = _compose(path.name, base_overrides)
        seeds, datasets, values = _swept(path.name, base)
        rows = _sweep_rows(experiment, path.name, base_overrides, values)
        if "variant" in values:
            _add_dagger_rows(rows, path.name, base_overrides)
        if datasets is not None:
            datasets = [
                str(_compose(path.name, [*base_overrides, f"dataset={d}"]).dataset.name)
                for d in datasets
            ]
    # a group no row sweeps, with the same tag in every row's job: runs must carry it
    fixed = {
        g: str(base[g][key])
        for g, key in ROW_GROUPS.items()
        if g not in values and all(f.get(g) == str(base[g][key]) for f in rows.fixed.values())
    }
    return ExpectedGrid(
        experiment=experiment,
        mlflow_experiment=str(base.task_name),
        title=_title(path) or experiment,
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
    rows = _Rows({}, {}, {}, {}, [])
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
    rows.labels.update({r: _label(experiment, tags) for r, tags in rows.tags.items()})
    return rows


def _add_dagger_rows(rows: _Rows, where: str, base_overrides: list[str]) -> None:
    """Add the DAgger rows ``dagger1`` .. ``dagger<N>`` (N: ``dagger.iterations`` of the
    experiment's DAgger config) to ``rows``: the last row's tags plus the iteration."""
    last = list(rows.tags.values())[-1]
    dagger = _compose(where, base_overrides, "dagger").dagger
    for k in range(1, int(dagger.iterations) + 1):
        row = f"{DAGGER_PREFIX}{k}"
        rows.tags[row] = {**last, TAG_DAGGER_ITERATION: str(k)}
        rows.fixed[row] = rows.fixed[ROW_JOIN.join(last.values())]
        rows.labels[row] = f"+ DAgger, {k} iteration" + ("s" if k > 1 else "")
        rows.dagger.append(row)


def row_fingerprints(
    grid: ExpectedGrid,
    wanted: list[tuple[str, str]],
    budget: str | None,
    conf_dir: Path = CONF_DIR,
) -> dict[tuple[str, str], DictConfig]:
    """The composed training config of each ``(row, dataset)`` in ``wanted`` as the sweep's
    job composes it (``experiment=<name>``, the row's overrides, ``budget=`` unless None or
    ``-``, ``dataset=``), for ``steerlab.runs.fingerprints.results_fingerprint`` (set its ``seed``
    first). A row without overrides (a DAgger row) or a data set that is no ``conf/dataset``
    option is left out."""
    path = Path(conf_dir) / "experiment" / f"{grid.experiment}.yaml"
    base = [f"experiment={grid.experiment}"]
    if budget not in (None, NO_VALUE):
        base.append(f"budget={budget}")
    datasets = {p.stem for p in (Path(conf_dir) / "dataset").glob("*.yaml")}
    out = {}
    with _compose_api(Path(conf_dir)):
        for row, dataset in wanted:
            overrides = grid.row_overrides.get(row)
            if overrides is None or dataset not in datasets:
                continue
            out[(row, dataset)] = _compose(path.name, [*base, *overrides, f"dataset={dataset}"])
    return out


def _title(path: Path) -> str:
    """The first comment line of an experiment file (not Hydra's ``# @package`` line)."""
    for line in path.read_text().splitlines():
        if line.startswith("#") and "@package" not in line:
            return line.lstrip("#").strip()
    return ""


def _label(experiment: str, tags: dict[str, str]) -> str:
    if len(tags) == 1:
        ((key, value),) = tags.items()
        return EXPERIMENT_ROW_LABELS.get(experiment, {}).get(value) or (
            ROW_LABELS[key].get(value) or value
        )
    named = EXPERIMENT_ROW_LABELS.get(experiment, {}).get(ROW_JOIN.join(tags.values()))
    return named or LABEL_JOIN.join(COMBINED_LABELS[k].get(v) or v for k, v in tags.items())


def as_grid(experiment: str | ExpectedGrid) -> ExpectedGrid:
    """``experiment``'s grid (``expected_grid``), or ``experiment`` if it is one already."""
    return expected_grid(experiment) if isinstance(experiment, str) else experiment


def row_tags(grid: ExpectedGrid, row: str) -> dict[str, str]:
    """The tags a run of grid row ``row`` carries for the swept groups (``{"loss": "mae"}``,
    ``{"fusion": "none", "loss": "mae"}``; a DAgger row's also ``dagger_iteration``:
    ``{"variant": "balanced", "dagger_iteration": "2"}``)."""
    return dict(grid.row_tags[row])


def row_header(grid: ExpectedGrid) -> str:
    """The header of a table's row-label column: ``loss``, ``fusion``, ``fusion · loss``."""
    return LABEL_JOIN.join(grid.row_keys)


def run_label(grid: ExpectedGrid, dataset: str, row: str, seed: int) -> str:
    """The run name ``steerlab.train`` gives that run: ``<dataset>-<loss>-<fusion>-s<seed>``;
    for a DAgger row, its iteration's (``<that>-dagger<k>``)."""
    key = {**grid.fixed, **grid.row_fixed.get(row, {}), **row_tags(grid, row)}
    name = run_name(dataset, key.get("loss", "?"), key.get("fusion", "?"), seed)
    if TAG_DAGGER_ITERATION in key:
        return dagger_run_names(name, int(key[TAG_DAGGER_ITERATION]))
    return name


def run_title(grid: ExpectedGrid, dataset: str, row: str, seed: int) -> str:
    """How a report names that run: ``run_label``, followed by the row's tags that its name
    lacks where the grid sweeps one (``sim-steeringloss2-none-s0 (variant=more_data)``: the
    runs of every variant have that name)."""
    extra = {
        k: v
        for k, v in row_tags(grid, row).items()
        if k not in NAMED_GROUPS and k != TAG_DAGGER_ITERATION
    }
    label = run_label(grid, dataset, row, seed)
    return label + (f" ({', '.join(f'{k}={v}' for k, v in extra.items())})" if extra else "")
