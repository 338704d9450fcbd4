"""``python -m steerlab.dagger``: DAgger on the built-in simulator (``steerlab.imitation.loop``).

Iteration 0 trains on the simulator's expert data; each of ``dagger.iterations`` later
iterations drives the current model (a beta-mixture with the expert) on fresh roads, records
the visited frames with the expert's labels, aggregates them with the earlier data and trains
again. Every iteration is driven on the held-out closed-loop roads. ``output=json`` prints one
JSON object::

    {"iterations": [{"iteration", "train_frames", "autonomy", "interventions_per_km",
                     "mlflow_run_id"}, ...],
     "final": <steerlab.drive's output=json report of the last iteration's model>,
     "mlflow_parent_run_id": str}

``resume=true`` continues a killed run from its last complete iteration.
"""

from __future__ import annotations

import contextlib
import json
import sys

from lightning.fabric.utilities.exceptions import MisconfigurationException
from omegaconf import DictConfig

from steerlab.cli.hydra_runtime import hydra_job
from steerlab.cli.scaffold import command
from steerlab.display.text_table import text_table
from steerlab.evaluation.drive_report import REPORT_KEYS, json_ready
from steerlab.imitation.loop import run_dagger


def format_text(result: dict) -> str:
    """The learning curve as a table, and where the run is."""
    rows = [
        [
            str(it["iteration"]),
            str(it["train_frames"]),
            f"{100 * it['autonomy']:.1f}",
            f"{it['interventions_per_km']:.2f}",
            it["mlflow_run_id"],
        ]
        for it in result["iterations"]
    ]
    table = text_table(
        ["iteration", "train frames", "autonomy %", "interventions/km", "MLflow run"], rows
    )
    return (
        f"DAgger ({result['folder']}; MLflow parent run {result['mlflow_parent_run_id']}):\n"
        + table
    )


@command("dagger", user_errors=(MisconfigurationException,))
def main(cfg: DictConfig) -> None:
    as_json = cfg.output == "json"
    quiet = contextlib.redirect_stdout(sys.stderr) if as_json else contextlib.nullcontext()
    with quiet:
        result = run_dagger(cfg, job=hydra_job())
    if as_json:
        out = {
            "iterations": result["iterations"],
            "final": {k: result["final"][k] for k in REPORT_KEYS},
            "mlflow_parent_run_id": result["mlflow_parent_run_id"],
        }
        print(json.dumps(json_ready(out), allow_nan=False))
    else:
        print(format_text(result))


if __name__ == "__main__":
    main()
