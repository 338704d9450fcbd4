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
import copy
import json
import sys

from lightning.fabric.utilities.exceptions import MisconfigurationException
from omegaconf import DictConfig, OmegaConf, open_dict

from steerlab.cli.hydra_runtime import hydra_job
from steerlab.cli.scaffold import command
from steerlab.cli.training_plan import plan_training, resolved_config, run_fingerprint
from steerlab.display.text_table import text_table
from steerlab.evaluation.drive_report import REPORT_KEYS, json_ready
from steerlab.imitation.loop import run_dagger
from steerlab.imitation.options import DaggerOptions
from steerlab.imitation.plan import DaggerPlan, IterationSpec
from steerlab.runs.contract import DAGGER_PREFIX, NO_VALUE
from steerlab.runs.sweeps import HydraJob
from steerlab.training.plan import TrainingPlan


def plan_dagger(cfg: DictConfig, job: HydraJob) -> DaggerPlan:
    """The ``DaggerPlan`` of the command's composed config (``cfg`` is left as it is): the
    MLflow experiment is ``dagger`` unless an ``experiment=`` names one; the fingerprint a
    resumed run must share leaves out ``output``; an iteration trains the config without its
    DAgger-only keys, in its own folder, on the aggregated drives, with the closed loop on."""
    decided = copy.deepcopy(cfg)
    if job.choice("experiment") == NO_VALUE:  # else the experiment's MLflow experiment
        decided.task_name = DAGGER_PREFIX
    options = DaggerOptions(**OmegaConf.to_container(decided.dagger, resolve=True))
    fingerprint = run_fingerprint(decided)
    fingerprint.pop("output", None)

    def plan_iteration(spec: IterationSpec) -> TrainingPlan:
        icfg = copy.deepcopy(decided)
        with open_dict(icfg):
            for key in ("dagger", "output"):
                icfg.pop(key, None)
            icfg.paths.output_dir = str(spec.run_dir)
            icfg.dataset.extra_train = list(spec.extra_train)
            icfg.closed_loop.enabled = True
            icfg.resume = False
            icfg.run_name = spec.run_name
            icfg.tags = dict(spec.tags)
            if spec.max_epochs is not None:
                icfg.trainer.max_epochs = spec.max_epochs
        return plan_training(icfg, job)

    return DaggerPlan(resolved_config(decided), options, fingerprint, plan_iteration, job)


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
        result = run_dagger(plan_dagger(cfg, hydra_job()))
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
