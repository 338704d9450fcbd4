"""An experiment's expected runs, what ``python -m steerlab.train -m experiment=<name>``
launches, as values: an ``ExpectedGrid``, its rows' labels and the names its runs carry.

The grid is made from the experiment's configs (``ExperimentConfigs``): the command line's
``steerlab.cli.experiment_grid.ComposedExperiment`` composes them with Hydra, exactly as the
sweep composes its jobs, and the report library takes what it made.

A grid that sweeps ``variant`` (the drive ablation) also expects what
``python -m steerlab.dagger experiment=<name> variant=<the last variant>`` logs: rows
``dagger1`` .. ``dagger<N>`` (N = ``dagger.iterations`` of ``conf/dagger.yaml`` composed with the
experiment), matched to the training runs of those DAgger iterations by their tag
``dagger_iteration``. A row of the sweep itself never matches a DAgger iteration's run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from steerlab import CONF_DIR
from steerlab.runs.contract import (
    DAGGER_PREFIX,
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


@dataclass(frozen=True)
class ExpectedGrid:
    """An experiment's expected runs (``ExperimentConfigs.grid``).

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


#: ``(row, dataset)`` -> the results fingerprint of that row's run of a seed
#: (``steerlab.runs.fingerprints``: what ``reuse=true`` and a report's borrowed runs match)
RowFingerprints = dict[tuple[str, str], Callable[[int], str]]


class ExperimentConfigs(Protocol):
    """An experiment's configs, as the report reads them: ``name`` (``conf/experiment/<name>``),
    its ``grid`` (the seeds of ``budget`` where it sets them), and the results fingerprint of
    each wanted ``(row, dataset)`` run (a DAgger row, or a data set that is no
    ``conf/dataset`` option, has none)."""

    name: str

    def grid(self, budget: str | None = None) -> ExpectedGrid: ...

    def row_fingerprints(
        self, grid: ExpectedGrid, wanted: list[tuple[str, str]], budget: str | None
    ) -> RowFingerprints: ...


def dagger_row(k: int) -> tuple[str, str]:
    """The name and label of DAgger iteration ``k``'s grid row: ``dagger2``, "+ DAgger, 2
    iterations"."""
    return f"{DAGGER_PREFIX}{k}", f"+ DAgger, {k} iteration" + ("s" if k > 1 else "")


def row_label(experiment: str, tags: dict[str, str]) -> str:
    """The display name of the grid row whose runs carry ``tags`` (the experiment's own label
    where it has one: "RGB + maps (the paper)"; else "MAE", "RGB · SteeringLoss2")."""
    if len(tags) == 1:
        ((key, value),) = tags.items()
        return EXPERIMENT_ROW_LABELS.get(experiment, {}).get(value) or (
            ROW_LABELS[key].get(value) or value
        )
    named = EXPERIMENT_ROW_LABELS.get(experiment, {}).get(ROW_JOIN.join(tags.values()))
    return named or LABEL_JOIN.join(COMBINED_LABELS[k].get(v) or v for k, v in tags.items())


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
