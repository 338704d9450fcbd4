"""A run's results fingerprint, and finding a finished run that already has a config's results.

Two training configs whose **results fingerprint** is equal train the same network on the same
data in the same way, whichever experiment (MLflow experiment, ``task_name``) they belong to:
Table 2's RGB row is Table 1's SteeringLoss2 row, Table 3's input row is Table 2's orientation
row. The fingerprint is a hash of the resolved training config without the keys that name,
place or display a run and cannot change its numbers (``NOT_RESULTS``): its names and tags,
every path, the loggers, the thread and memory-format settings (same numbers up to rounding),
how often it logs, its progress bars, the video of a drive, how many processes drive it, and
for the simulator the data folder (the generated data is the simulator config's, wherever it
is written). Everything else counts, the seed, the data set's config, the budget's epochs and
the closed loop included.

``steerlab.train`` tags every training run with its fingerprint (``TAG_CONFIG_FINGERPRINT``);
with ``reuse=true`` (the paper-table experiments) a job whose fingerprint a FINISHED run of the
same store already has is not trained again, and ``steerlab.report`` fills an expected run that
its experiment lacks with that run (``steerlab.reporting.selection``).
"""

from __future__ import annotations

import copy
import hashlib
import json

from mlflow import MlflowClient
from mlflow.entities import ViewType

from steerlab.runs.contract import TAG_CONFIG_FINGERPRINT

#: dotted config keys that cannot change a run's results (see the module docstring)
NOT_RESULTS = (
    "task_name",
    "run_name",
    "tags",
    "resume",
    "reuse",
    "optimized_metric",
    "log_model",
    "register_as",
    "logger",
    "compute",
    "dataset.progress",
    "dataset.sim.workers",
    "trainer.default_root_dir",
    "trainer.log_every_n_steps",
    "trainer.enable_model_summary",
    "trainer.profiler",
    "callbacks.model_checkpoint.dirpath",
    "callbacks.last_checkpoint",
    "callbacks.lr_monitor",
    "callbacks.progress_bar",
    "callbacks.epoch_summary",
    "callbacks.rng_state",
    "closed_loop.video",
    "closed_loop.video_max_frames",
    "closed_loop.device",
    "closed_loop.workers",  # how many processes drive, not what they drive
    "closed_loop.baseline_cache",  # where the baselines' drives are kept, not what they are
)
#: the data sets whose data folder does not name the data (generated from their own config)
GENERATED_DATASETS = ("sim",)
#: options added after runs were fingerprinted, each with the value that does what every run
#: before it did: at that value an option is left out of both fingerprints, so the runs from
#: before keep theirs (``reuse``, ``resume`` and the report's borrowed runs still find them)
NEUTRAL_DEFAULTS = {"model.net.speed_input": False}


def without_neutral_defaults(config: dict) -> dict:
    """``config`` (a resolved config, or its results part) without the ``NEUTRAL_DEFAULTS``
    that hold their neutral value (a copy; ``config`` is left as it is)."""
    out = copy.deepcopy(config)
    for key, neutral in NEUTRAL_DEFAULTS.items():
        *parents, leaf = key.split(".")
        node = out
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict) and leaf in node and node[leaf] == neutral:
            del node[leaf]
    return out


def fingerprint_hash(config: dict) -> str:
    """THE hash of a config (16 hex digits of the SHA-256 of its sorted JSON): of the results
    fingerprint's config (``cli.training_plan.results_fingerprint``), and of the resume
    fingerprint."""
    text = json.dumps(config, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------- resume
#: config keys that may differ between a run and its resumption
NOT_RESUMED = ("resume",)
#: the run folder in a resume fingerprint (a resumed run has its own folder until it is pointed
#: at the run's)
RUN_FOLDER = "<run folder>"


def config_fingerprint(config: dict) -> dict:
    """The part of a resolved config (``cli.training_plan.resolved_config`` with
    ``paths.output_dir`` set to ``RUN_FOLDER``) that a resumed run must share with the run it
    continues (``NEUTRAL_DEFAULTS`` at their neutral value left out)."""
    return {k: v for k, v in without_neutral_defaults(config).items() if k not in NOT_RESUMED}


def finished_run_with(client: MlflowClient, fingerprint: str):
    """The newest FINISHED run of any experiment in the store tagged with ``fingerprint``, or
    None."""
    ids = [e.experiment_id for e in client.search_experiments(view_type=ViewType.ACTIVE_ONLY)]
    if not ids:
        return None
    found = client.search_runs(
        ids,
        filter_string=(
            f"tags.{TAG_CONFIG_FINGERPRINT} = '{fingerprint}' and attributes.status = 'FINISHED'"
        ),
        run_view_type=ViewType.ACTIVE_ONLY,
        order_by=["attributes.start_time DESC"],
        max_results=1,
    )
    return found[0] if found else None
