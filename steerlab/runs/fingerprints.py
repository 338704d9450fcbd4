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
from typing import Any

from mlflow import MlflowClient
from mlflow.entities import ViewType
from omegaconf import DictConfig, OmegaConf, open_dict

from steerlab.runs.contract import TAG_CONFIG_FINGERPRINT, resolved_config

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


def results_config(cfg: DictConfig, generator_version: int | None = None) -> dict[str, Any]:
    """The part of a training config that decides its results: resolved, without Hydra's node,
    ``NOT_RESULTS`` and ``paths`` (and ``dataset.root`` for a generated data set), with the
    generator's version of a generated data set (``catalog.datasets.generator_version``: the
    same config makes other data after a new generator)."""
    plain = OmegaConf.to_container(cfg, resolve=False)
    plain.pop("hydra", None)
    copy = OmegaConf.create(plain)  # a detached copy: the caller's config is left as it was
    with open_dict(copy):
        for key in NOT_RESULTS:
            parent, _, leaf = key.rpartition(".")
            node = OmegaConf.select(copy, parent) if parent else copy
            if isinstance(node, DictConfig) and leaf in node:
                del node[leaf]
        if OmegaConf.select(copy, "dataset.name") in GENERATED_DATASETS:
            del copy.dataset["root"]
        if "output_dir" in copy.get("paths", {}):  # Hydra's run folder: none when composed
            del copy.paths["output_dir"]
    resolved = OmegaConf.to_container(copy, resolve=True)
    resolved.pop("paths", None)
    if generator_version is not None:
        resolved["generator_version"] = int(generator_version)
    return resolved


def results_fingerprint(cfg: DictConfig, generator_version: int | None = None) -> str:
    """The hash of ``results_config(cfg, generator_version)``."""
    return fingerprint_hash(results_config(cfg, generator_version))


def fingerprint_hash(config: dict) -> str:
    """THE hash of a config (16 hex digits of the SHA-256 of its sorted JSON): of the results
    fingerprint's config, and of the resume fingerprint."""
    text = json.dumps(config, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------- resume
#: config keys that may differ between a run and its resumption
NOT_RESUMED = ("resume",)
#: the run folder in a resume fingerprint (a resumed run has its own folder until it is pointed
#: at the run's)
RUN_FOLDER = "<run folder>"


def config_fingerprint(config: dict) -> dict:
    """The part of a resolved config (``contract.resolved_config`` with ``paths.output_dir`` set
    to ``RUN_FOLDER``) that a resumed run must share with the run it continues."""
    return {k: v for k, v in config.items() if k not in NOT_RESUMED}


def run_fingerprint(cfg: DictConfig) -> dict:
    """The resume fingerprint of a training config: its resolved config with the run folder
    ``RUN_FOLDER`` (in a copy: ``cfg`` is left as it is)."""
    detached = copy.deepcopy(cfg)  # its interpolations resolve within the copy
    detached.paths.output_dir = RUN_FOLDER
    return config_fingerprint(resolved_config(detached))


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
