"""A drive's report as people and MLflow read it: JSON without NaN (``json_ready``), flat metric
names (``drive_metrics``: ``steerlab.runs.contract.drive_metric_name``, an interval's bounds
``<metric>_ci95_lo``/``_hi``), the console table (``format_text``) and the MLflow run of
``steerlab.drive`` (``log_drive_run``). The report itself is ``driving.run_closed_loop``'s."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from steerlab.data.frame_contract import FrameContract
from steerlab.display.numbers import formatted
from steerlab.display.text_table import text_table
from steerlab.runs.contract import (
    DRIVE_INTERVAL_METRICS,
    DRIVE_OVERALL,
    INHERITED_TAGS,
    MODEL_POLICY,
    TAG_CHECKPOINT,
    TAG_COMMAND,
    TAG_OUTPUT_DIR,
    TAG_TRAIN_RUN_ID,
    drive_interval_key,
    drive_interval_names,
    drive_metric_name,
    drive_run_name,
)
from steerlab.runs.tracking import find_run, tracked_run


def json_ready(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


#: the parts of the report printed as JSON (``steerlab.drive output=json``)
REPORT_KEYS = ("scenarios", "overall", "baselines", "baseline_scenarios")


def drive_metrics(report: dict) -> dict[str, float]:
    """The report as flat metric names (``steerlab.runs.contract.drive_metric_name``); the
    non-finite values left out."""
    out = {}
    for sc, m in report["scenarios"].items():
        out.update(_block_metrics(m, sc, MODEL_POLICY))
    out.update(_block_metrics(report["overall"], DRIVE_OVERALL, MODEL_POLICY))
    for p, m in report["baselines"].items():
        out.update(_block_metrics(m, DRIVE_OVERALL, p))
    for p, by_sc in report["baseline_scenarios"].items():
        for sc, m in by_sc.items():
            out.update(_block_metrics(m, sc, p))
    return {k: float(v) for k, v in out.items() if math.isfinite(float(v))}


def _block_metrics(block: dict, scenario: str, policy: str) -> dict[str, float]:
    """One report block's metrics by name; an interval ``[lo, hi]`` as its two bounds
    (``drive_interval_names``)."""
    intervals = {drive_interval_key(m): m for m in DRIVE_INTERVAL_METRICS}
    out = {}
    for k, v in block.items():
        if k in intervals:
            names = drive_interval_names(intervals[k], scenario, policy)
            out.update({n: b for n, b in zip(names, v, strict=True) if b is not None})
        else:
            out[drive_metric_name(k, scenario, policy)] = v
    return out


#: the console table's columns: (report key, header, format)
TEXT_COLUMNS = (
    ("km", "km", "{:.2f}"),
    ("interventions", "interv.", "{:.0f}"),
    ("interventions_per_km", "/km", "{:.2f}"),
    ("interventions_per_km_ci95", "/km 95% CI", "{:.2f}"),
    ("autonomy", "autonomy", "{:.1%}"),
    ("autonomy_ci95", "autonomy 95% CI", "{:.1%}"),
    ("mean_abs_lateral_m", "mean |lat| m", "{:.3f}"),
    ("max_abs_lateral_m", "max |lat| m", "{:.2f}"),
    ("collisions", "collisions", "{:.0f}"),
    ("whiteness_deg_s", "whiteness deg/s", "{:.1f}"),
    ("on_policy_acc_5deg", "on-policy acc@5", "{:.1%}"),
    ("on_policy_acc_5deg_y20-inf", "on-policy acc@5 |y|>=20", "{:.1%}"),
)


def format_text(report: dict) -> str:
    """The report as a plain-text table (model, then the baselines)."""
    rows = [(f"model: {sc}", m) for sc, m in report["scenarios"].items()]
    rows.append(("model: overall", report["overall"]))
    for p, m in report["baselines"].items():
        rows.append((f"{p}: overall", m))
    body = [[name, *(_cell(m.get(k), f) for k, _, f in TEXT_COLUMNS)] for name, m in rows]
    return text_table(["policy: scenario", *(c[1] for c in TEXT_COLUMNS)], body)


def _cell(value, form: str) -> str:
    """A number, or an interval ``[lo, hi]`` as ``lo-hi``, in ``form``; ``-`` when unknown."""
    if isinstance(value, (list, tuple)):
        bounds = [_cell(v, form) for v in value]
        return "-" if "-" in bounds else "-".join(bounds).replace("%-", "-")
    return formatted(value, form)


def log_drive_run(
    tracking_uri: str,
    experiment: str,
    artifact_location: str | None,
    report: dict,
    ckpt: Path,
    contract: FrameContract,
    closed_loop: dict,
    tags: dict | None = None,
) -> str:
    """Log a drive of checkpoint ``ckpt`` as a finished MLflow run of ``experiment``: its
    metrics (``drive_metrics``), the ``closed_loop`` config as a param, the artifacts under
    ``drive/``, and tags linking it to the training run that wrote ``ckpt`` (found by its run
    folder) with that run's grid tags. Returns the run id."""
    run_tags = {
        TAG_COMMAND: "drive",
        TAG_CHECKPOINT: str(ckpt),
        "dataset": str(contract.dataset),
        **{k: str(v) for k, v in (tags or {}).items()},
    }
    train = find_run(tracking_uri, TAG_OUTPUT_DIR, str(ckpt.resolve().parent.parent))
    if train is not None:
        run_tags[TAG_TRAIN_RUN_ID] = train.info.run_id
        run_tags.update({k: train.data.tags[k] for k in INHERITED_TAGS if k in train.data.tags})
    name = drive_run_name(ckpt.parent.parent)
    with tracked_run(tracking_uri, experiment, name, run_tags, artifact_location) as run:
        run.log_metrics(drive_metrics(report))
        run.log_params({"closed_loop": json.dumps(closed_loop)})
        for path in report["artifacts"]:
            run.log_artifact(path, "drive")
    return run.run_id
