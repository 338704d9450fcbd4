"""``python -m steerlab.drive ckpt=PATH``: let a trained model steer the simulator.

Drives ``closed_loop.episodes`` held-out roads of each scenario in ``closed_loop.scenarios``
for ``closed_loop.distance_m`` each, and the expert and zero steering on the same roads
(``steerlab.evaluation.driving``). Writes into the run folder ``report.json``,
``episodes.csv``, ``drive_<scenario>.mp4`` and ``trajectory_<scenario>.png``, and logs them
with the metrics (``drive/<scenario>/<metric>``, ``drive/overall/<metric>``,
``drive/expert/...``, ``drive/zero/...``) to an MLflow run. ``output=json`` prints the report
as one JSON object::

    {"scenarios": {name: {"km", "interventions", "interventions_per_km", "autonomy",
                          "mean_abs_lateral_m", "max_abs_lateral_m", "collisions", ...,
                          "autonomy_ci95": [lo, hi], "interventions_per_km_ci95": [lo, hi]}},
     "overall": {...}, "baselines": {"expert": {...}, "zero": {...}},
     "baseline_scenarios": {"expert": {name: {...}}, "zero": {name: {...}}}}
"""

from __future__ import annotations

import contextlib
import json
import logging
import sys
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from steerlab.cli.scaffold import command
from steerlab.errors import check_choice
from steerlab.evaluation.drive_options import ClosedLoopOptions
from steerlab.evaluation.drive_report import REPORT_KEYS, format_text, json_ready, log_drive_run
from steerlab.evaluation.driving import run_closed_loop
from steerlab.runs.checkpoints import load_steering_checkpoint

OUTPUTS = ("text", "json")
log = logging.getLogger("steerlab.drive")


def drive(cfg: DictConfig) -> dict:
    """Drive the checkpoint ``cfg.ckpt``; log the run to MLflow (``mlflow=true``); the report."""
    check_choice("output", cfg.output, OUTPUTS)
    ckpt = Path(str(cfg.ckpt)).expanduser()
    cl = OmegaConf.to_container(cfg.closed_loop, resolve=True)
    opts = ClosedLoopOptions.from_node(cl)
    net, contract = load_steering_checkpoint(ckpt, device=opts.device)
    out_dir = Path(cfg.paths.output_dir)
    report = run_closed_loop(net, contract, opts, out_dir)
    if cfg.mlflow:
        uri = cfg.paths.mlflow_uri
        rid = log_drive_run(
            uri,
            cfg.task_name,
            cfg.paths.mlflow_artifacts,
            report,
            ckpt,
            contract,
            closed_loop=cl,
            tags=cfg.get("tags"),
        )
        log.info("MLflow: run %s in %s", rid, uri)
    log.info("model drove %.0f frames/s (render + network)", report["model_frames_per_s"])
    log.info("run folder: %s", out_dir)
    return report


@command("drive")
def main(cfg: DictConfig) -> None:
    as_json = cfg.output == "json"
    logging.basicConfig(stream=sys.stderr, level=logging.INFO, format="%(message)s")
    quiet = contextlib.redirect_stdout(sys.stderr) if as_json else contextlib.nullcontext()
    with quiet:
        report = drive(cfg)
    if as_json:
        print(json.dumps(json_ready({k: report[k] for k in REPORT_KEYS}), allow_nan=False))
    else:
        print(format_text(report))


if __name__ == "__main__":
    main()
