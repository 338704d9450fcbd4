"""The closed-loop table: per grid row the open-loop accuracy and MAE beside how the model drove
(autonomy, interventions/km, lateral error, collisions, whiteness, the autonomy of each driven
scenario) and what it cost (wall time), with the expert driver, zero steering, the all-zeros
baseline and (where the runs logged it) the expert ceiling as reference rows; where the runs
logged it, the share of the zero-to-ceiling gap each model closes on test acc@5. The metric
names are the run contract's (``drive_metric_name``, ``split_metric_name``,
``gap_metric_name``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from steerlab.reporting.cells import (
    Cell,
    fmt,
    grid_cell,
    has_metric,
    is_percent,
    stats_cell,
    values,
)
from steerlab.reporting.grid import ExpectedGrid, row_header
from steerlab.reporting.mlflow_runs import WALL_TIME
from steerlab.reporting.paper import dataset_label
from steerlab.reporting.selection import Selection, select
from steerlab.reporting.tables import Column, ReportTable, Row, slug
from steerlab.runs.contract import (
    BASELINE_POLICIES,
    CEILING_REFERENCE,
    DRIVE_OVERALL,
    MODEL_POLICY,
    REFERENCE_LABELS,
    ZERO_REFERENCE,
    drive_interval_key,
    drive_interval_names,
    drive_metric_name,
    gap_metric_name,
    mlflow_metric_name,
    parse_drive_metric_name,
    split_metric_name,
)
from steerlab.sim.scenario import WORLDS

#: the metric whose presence makes a closed-loop table (``steerlab.train`` with
#: ``closed_loop.enabled=true`` logs it)
DRIVE_MARKER = drive_metric_name("autonomy")
#: the simulator's driving scenarios in the order of ``conf/closed_loop/default.yaml``
DRIVE_SCENARIOS = WORLDS
#: the open-loop columns: (key, split, metric, header)
CLOSED_LOOP_OPEN = (
    ("val:acc@5", "val", "acc@5", "val acc@5 (%)"),
    ("test:acc@5", "test", "acc@5", "test acc@5 (%)"),
    ("test:mae", "test", "mae", "test MAE (deg)"),
)
#: the share of the zero-to-ceiling gap closed on test acc@5 (``gap_metric_name``), shown
#: after the open-loop columns when the runs logged it: (key, metric, header)
GAP_COLUMN = ("test:gap_closed", gap_metric_name("acc@5"), "test acc@5 gap closed (%)")
#: the closed-loop columns over all scenarios: (metric, header)
CLOSED_LOOP_DRIVE = (
    ("autonomy", "autonomy (%)"),
    ("interventions_per_km", "interventions/km"),
    ("mean_abs_lateral_m", "mean |lateral| (m)"),
    ("max_abs_lateral_m", "max |lateral| (m)"),
    ("collisions", "collisions"),
    ("whiteness_deg_s", "whiteness (deg/s)"),
    ("on_policy_acc_5deg", "on-policy acc@5 (%)"),
    ("on_policy_acc_5deg_y20-inf", "on-policy acc@5, |expert| >= 20 (%)"),
)
#: the 95 % intervals bootstrapped over roads (``drive_interval_names``), shown over all
#: scenarios when the runs logged them: (metric, header)
CLOSED_LOOP_INTERVALS = (
    ("autonomy", "autonomy 95% CI (%)"),
    ("interventions_per_km", "interventions/km 95% CI"),
)
#: the key suffix of an interval column (``drive_interval_key``)
_CI = drive_interval_key("")
#: the last column: minutes from the start of the command to the end of the run
#: (``runs.WALL_TIME``), no reference values
WALL_TIME_COLUMN = ("run:wall_time", WALL_TIME, "wall time (min)")
#: the reference rows: (row key, label); ``baseline`` and ``ceiling`` are the open-loop
#: references on the test split (``OPEN_LOOP_REFERENCES``), the ceiling only where logged
REFERENCES = (
    ("expert", "expert driver"),
    ("zero", "zero steering"),
    ("baseline", REFERENCE_LABELS[ZERO_REFERENCE]),
    ("ceiling", REFERENCE_LABELS[CEILING_REFERENCE]),
)
#: the open-loop reference of each of those rows
_OPEN_LOOP_REFS = {"baseline": ZERO_REFERENCE, "ceiling": CEILING_REFERENCE}
CLOSED_LOOP_NOTE = (
    "Cells: mean ± std over seeds (sample std, ddof=1; no std when n=1), n = values averaged; "
    "'k/n seeds': only k of the n expected runs finished; 'missing': no run (see the list). "
    "Open loop: val acc@5 on the validation split (its cameras), test acc@5 and MAE on the test "
    "split (%: share of frames with |error| < 5 deg; deg). Closed loop, the tested weights "
    "driving held-out roads (through the test camera): autonomy = 1 - interventions x 6 s / "
    "elapsed time, in % (overall and per scenario); interventions (lane departures and "
    "collisions) per km driven; mean and max |distance from the planned path|, m; collisions "
    "per run (the count summed over its episodes), mean over seeds; whiteness: RMS rate of "
    "change of the steering, deg/s. Wall time: minutes of the whole run (time/wall_s: data, "
    "fit, test, drive; the data includes generating the simulator data set for the first run "
    "that needed it); for a DAgger row from the start of the DAgger run to the end of iteration "
    "k (time/dagger_wall_s: iteration 0 and the drives that collected the data included). "
    "Reference rows: the expert driver and zero steering on the same roads "
    "(drive/expert, drive/zero), the all-zeros baseline on the test split (baseline_zero), "
    "and where the runs logged it the expert ceiling: the expert's noise-free command scored "
    "against the label on the same test frames (baseline_ceiling); each averaged over all "
    "finished runs. Gap closed (when logged): (model - all-zeros) / (ceiling - all-zeros) of "
    "each run's test acc@5, in %, mean over seeds. 95% CI (when the drives logged it): "
    "each run's 95 % interval of its overall autonomy and interventions/km, bootstrapped "
    "over its roads (resampled within each scenario), as [mean lower bound, mean upper "
    "bound] over the seeds: how far one run's number could move on other roads of the same count."
)


def _drove(runs: pd.DataFrame) -> pd.Series:
    """Which of ``runs`` have the closed-loop marker metric."""
    col = mlflow_metric_name(DRIVE_MARKER)
    if col not in runs:
        return pd.Series(False, index=runs.index)
    return pd.to_numeric(runs[col], errors="coerce").notna()


def has_drive_metrics(runs: pd.DataFrame) -> bool:
    """Whether any of ``runs`` has a closed-loop metric (``drive/overall/autonomy``)."""
    return bool(_drove(runs).any())


def driven_scenarios(runs: pd.DataFrame) -> list[str]:
    """The scenarios the runs' models drove (``drive/<scenario>/autonomy``), the simulator's
    order first, others after in alphabetical order."""
    found = set()
    for col in runs.columns:
        name = parse_drive_metric_name(str(col))
        if (
            name is not None
            and (name.policy, name.metric) == (MODEL_POLICY, "autonomy")
            and name.scenario not in (DRIVE_OVERALL, *BASELINE_POLICIES)
            and runs[col].notna().any()
        ):
            found.add(name.scenario)
    return [s for s in DRIVE_SCENARIOS if s in found] + sorted(found - set(DRIVE_SCENARIOS))


def closed_loop_table(
    grid: ExpectedGrid,
    runs: pd.DataFrame,
    *,
    budget: str | None = None,
    datasets: Sequence[str] | None = None,
    partial: bool = False,
) -> ReportTable | None:
    """The closed-loop table (name ``closed_loop``), or None when none of the selected runs
    drove (no ``drive/overall/autonomy``, e.g. table1..3).

    Per data set whose runs drove: one row per grid row with the open-loop ``val acc@5 (%)``,
    ``test acc@5 (%)``, ``test MAE (deg)`` and the closed-loop ``autonomy (%)``,
    ``interventions/km``, ``mean |lateral| (m)``, ``max |lateral| (m)``, ``collisions`` (per
    run), ``whiteness (deg/s)``, ``autonomy <scenario> (%)`` of each driven scenario and
    ``wall time (min)`` (``runs.WALL_TIME``) (mean ± std over seeds, the paper table's cell
    rules); then the reference rows ``expert driver``
    (``drive/expert/...``), ``zero steering`` (``drive/zero/...``), the open-loop
    ``all-zeros baseline`` (``baseline_zero/...``) and, when the data set's runs logged it, the
    ``expert ceiling`` (``baseline_ceiling/...``), each over all finished runs. When the runs
    logged it, ``test acc@5 gap closed (%)`` (``gap_closed/test/acc@5``) follows the open-loop
    columns (no reference values).
    """
    return build_closed_loop_table(select(grid, runs, budget, datasets), partial)


def _columns(
    scenarios: list[str], intervals: bool, gap: bool = False
) -> list[tuple[Column, dict[str, str]]]:
    """Each column, with its metric in each reference row (``{row key: steerlab name}``); a
    grid row's cell is the column's own metric. ``intervals``: the 95 % interval columns
    (their metric is the interval's own metric, for its unit; their cells ``_interval_cell``).
    ``gap``: the gap-closed column (no reference values)."""
    specs = [
        (
            Column(key, split_metric_name(metric, split), header),
            {
                row: split_metric_name(metric, split, reference=r)
                for row, r in _OPEN_LOOP_REFS.items()
            },
        )
        for key, split, metric, header in CLOSED_LOOP_OPEN
    ]
    if gap:
        specs.append((Column(*GAP_COLUMN), {}))
    drive = [(m, h, DRIVE_OVERALL) for m, h in CLOSED_LOOP_DRIVE]
    drive += [(m, h, DRIVE_OVERALL, True) for m, h in CLOSED_LOOP_INTERVALS if intervals]
    drive += [("autonomy", f"autonomy {sc} (%)", sc) for sc in scenarios]
    for m, header, where, *interval in drive:
        refs = {p: drive_metric_name(m, where, p) for p in BASELINE_POLICIES}
        key = f"{where}:{drive_interval_key(m) if interval else m}"
        specs.append((Column(key, drive_metric_name(m, where), header), refs))
    specs.append((Column(*WALL_TIME_COLUMN), {}))
    return specs


def _logged_intervals(runs: pd.DataFrame) -> bool:
    """Whether any of ``runs`` logged the overall autonomy's interval."""
    col = mlflow_metric_name(drive_interval_names("autonomy")[0])
    return col in runs and bool(pd.to_numeric(runs[col], errors="coerce").notna().any())


def _interval_cell(column: Column, runs: pd.DataFrame, policy: str, status: Cell) -> Cell:
    """``[lo, hi] (n=k)``: the means over ``runs`` of each run's interval bounds of the
    column's metric (``policy``'s), in its displayed unit; ``status`` is the metric's own cell
    (``k/n seeds``, ``missing`` are kept)."""
    if status.status not in ("ok", "partial", "ref"):
        return status
    where = parse_drive_metric_name(column.metric)
    names = drive_interval_names(where.metric, where.scenario, policy)
    scale = 100.0 if is_percent(column.metric) else 1.0
    bounds = [[v * scale for v in values(runs, "", n)] for n in names]
    if not bounds[0] or len(bounds[0]) != len(bounds[1]):
        return Cell("-", "empty" if status.status == "ok" else status.status)
    lo, hi = (float(np.mean(b)) for b in bounds)
    text = f"[{fmt(column.metric, lo)}, {fmt(column.metric, hi)}] (n={len(bounds[0])})"
    if status.status == "partial":
        text += status.text[status.text.rindex(" [") :]
    return Cell(text, status.status, n=len(bounds[0]), expected=status.expected)


def build_closed_loop_table(sel: Selection, partial: bool) -> ReportTable | None:
    """``closed_loop_table`` of a selection made already."""
    if not has_drive_metrics(sel.runs):
        return None
    grid = sel.grid
    gap = has_metric(sel.runs, [GAP_COLUMN[1]])
    specs = _columns(driven_scenarios(sel.runs), _logged_intervals(sel.runs), gap)
    cols = [c for c, _ in specs]
    ceiling = [refs["ceiling"] for _, refs in specs if "ceiling" in refs]
    drove = sel.runs[_drove(sel.runs)]
    rows = []
    for d in [d for d in sel.datasets if (drove["dataset"] == d).any()]:
        for r in grid.rows:
            cells = {}
            for c in cols:
                cells[c.key] = grid_cell(sel, d, r, c.metric, partial, prefix="")
                if c.key.endswith(_CI):
                    chosen = sel.chosen(d, r)
                    cells[c.key] = _interval_cell(c, chosen, MODEL_POLICY, cells[c.key])
            labels = [dataset_label(d), grid.labels[r]]
            rows.append(Row(f"closed_loop-{slug(d)}-{slug(r)}", r, labels, "run", cells, d))
        done = sel.chosen(d)
        for ref, label in REFERENCES:
            if ref == "ceiling" and not has_metric(done, ceiling):
                continue  # runs from before the ceiling, or data without the expert's command
            cells = {}
            for c, refs in specs:
                cell = Cell("-", "ref")
                if ref in refs:
                    cell = stats_cell(c.metric, values(done, "", refs[ref]), "ref", 0)
                    if c.key.endswith(_CI) and cell.n:
                        cell = _interval_cell(c, done, ref, cell)
                cells[c.key] = cell
            row_id = f"closed_loop-{slug(d)}-{ref}"
            rows.append(Row(row_id, ref, [dataset_label(d), label], "baseline", cells, d))
    return ReportTable(
        "closed_loop",
        grid.experiment,
        grid.title,
        ["data set", row_header(grid)],
        cols,
        rows,
        [CLOSED_LOOP_NOTE],
        sel.problems,
    )
