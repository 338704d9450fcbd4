"""The pieces of a training run, built from its resolved config (``TrainingPlan.config``, plain
values: ``conf/train.yaml`` as composed and resolved): the data source and datamodule, the
``SteeringModule``, the loggers, callbacks and trainer, and what the run is named and tagged.
``steerlab.training.run`` puts them together.

A library class names its own parameters in a ``ConfigError``; each builder here places them
in the config (``config_scope``): ``SteeringModule``'s ``net.lstm_hidden`` is
``model.net.lstm_hidden``, the datamodule's ``seq_len`` is ``data.seq_len``."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from contextlib import AbstractContextManager
from typing import Any

import lightning as L
import numpy as np
from lightning.pytorch.callbacks import LearningRateMonitor
from lightning.pytorch.loggers import Logger
from mlflow import MlflowClient

from steerlab.catalog.datasets import source_from_config
from steerlab.data.canonical import (
    CANONICAL_KEYS,
    CameraWarp,
    CanonicalCamera,
    Mount,
)
from steerlab.data.datamodule import SteeringDataModule
from steerlab.data.dataset_sources import DatasetSource
from steerlab.data.frame_contract import FrameContract
from steerlab.errors import ConfigError, DataError, config_scope
from steerlab.runs.checkpoints import checked_checkpoint_io
from steerlab.runs.contract import (
    CHOICE_TAGS,
    TAG_CONFIG_FINGERPRINT,
    TAG_RUN_NAME,
    config_run_name,
    run_tags,
)
from steerlab.runs.datasets import SPLITS as LOGGED_SPLITS
from steerlab.runs.datasets import SplitCounts, SplitDataset
from steerlab.runs.fingerprints import finished_run_with
from steerlab.runs.resume import ResumePoint
from steerlab.runs.sweeps import HydraJob
from steerlab.runs.tracking import resolve_tracking_uri, run_exists
from steerlab.sim.config import SimConfig
from steerlab.sim.rig import extreme_cameras
from steerlab.training.compute import keep_freed_memory, set_threads
from steerlab.training.module import SteeringModule
from steerlab.training.plan import LightningParts

log = logging.getLogger("steerlab.train")
Config = Mapping[str, Any]  # a resolved training config (``TrainingPlan.config``)


def apply_compute(compute: Config) -> None:
    """Set torch's threads (``compute.threads``) and the allocator
    (``compute.keep_freed_memory``) of the ``compute`` node."""
    with config_scope("compute"):
        set_threads(compute.get("threads"))
    keep_freed_memory(bool(compute.get("keep_freed_memory")))


# --------------------------------------------------------------------------- data and model
def split_datasets(source: DatasetSource, dm: SteeringDataModule) -> list[SplitDataset]:
    """The run's splits as MLflow data set inputs (``steerlab.runs.datasets``): named by the
    source, its root as their source, digests from the frame cache's key, counts as profile."""
    cache, out = dm.cache, []
    for split in LOGGED_SPLITS:
        seqs = [cache.sequences[i] for i in dm.split_ids(split)]
        if not seqs:
            continue
        labels = np.concatenate([cache.steering_deg[s.start : s.start + s.length] for s in seqs])
        counts = SplitCounts(len(seqs), int(labels.size), int(np.isfinite(labels).sum()))
        shape = tuple(int(d) for d in cache.frames.shape[1:])
        out.append(SplitDataset(source.name, source.root, cache.path.name, split, counts, shape))
    return out


def build_source(config: Config) -> DatasetSource:
    """The ``DatasetSource`` of the ``dataset`` node (its ``name`` picks the reader)."""
    return source_from_config(dict(config["dataset"]))


def data_scope() -> AbstractContextManager[None]:
    """Where the datamodule's parameters are in the config, for its errors: when it is made,
    and when it prepares the data (``prepare_data``, ``setup``)."""
    return config_scope(
        "data",
        orientation_norm="fusion.norm",
        cache_dir="paths.cache_dir",
        progress="dataset.progress",
        source="dataset",
        camera="camera",
    )


def build_datamodule(config: Config, source: DatasetSource) -> SteeringDataModule:
    """The datamodule of the ``data`` node over ``source``; it builds the run's frame contract
    when it reads the data (``SteeringDataModule.contract``), with ``dataset.sim`` for the
    simulator (the camera the closed loop drives with)."""
    dataset = config["dataset"]
    sim = dataset.get("sim") if dataset.get("name") == "sim" else None
    canonical = canonical_camera(config)
    with data_scope():
        return SteeringDataModule(
            source,
            cache_dir=config["paths"]["cache_dir"],
            orientation_norm=config["fusion"]["norm"],
            progress=source.progress,
            sim_config=None if sim is None else dict(sim),
            canonical=canonical,
            speed=bool(config["model"]["net"].get("speed_input", False)),
            **config["data"],
        )


def canonical_camera(config: Config) -> CanonicalCamera | None:
    """The ``CanonicalCamera`` of ``camera=canonical`` (``camera.fx`` ...), None for
    ``camera=native`` (or a config without the group). For ``dataset=sim`` every camera the
    simulator may draw must cover it: checked here, before any data is generated."""
    camera = config.get("camera")
    if camera is None or camera.get("mode", "native") == "native":
        return None
    with config_scope("camera"):
        canonical = CanonicalCamera(**{k: camera.get(k) for k in CANONICAL_KEYS})
    if config["dataset"].get("name") == "sim":
        with config_scope("dataset.sim"):
            sim = SimConfig.from_dict(dict(config["dataset"]["sim"]))
        data = config["data"]
        check_sim_cameras_cover(sim, canonical, data["width"], data["height"])
    return canonical


def check_sim_cameras_cover(
    sim: SimConfig, canonical: CanonicalCamera, width: int, height: int
) -> None:
    """A ``ConfigError`` naming ``dataset.sim``'s camera ranges when a camera it may draw (the
    corners of its ranges, its held-out test camera too) cannot cover ``canonical``."""
    ranges = [(sim.hfov_deg_range, None)]
    if sim.has_test_rig:
        ranges.append(
            (sim.test_hfov_deg_range or sim.hfov_deg_range, sim.test_principal_shift_frac)
        )
    for hfov, shift in ranges:
        corners = extreme_cameras(
            sim.width, sim.height, hfov, sim.principal_offset_frac, sim.pitch_deg_range, shift
        )
        for intrinsics, pitch in corners:
            try:
                CameraWarp.build(intrinsics, None, Mount(pitch_deg=pitch), canonical, width, height)
            except DataError:
                what = "test_hfov_deg_range" if shift is not None else "hfov_deg_range"
                view = canonical.intrinsics(width, height).field_of_view_deg()
                have = intrinsics.field_of_view_deg()
                raise ConfigError(
                    f"camera=canonical: dataset.sim.{what}={list(hfov)} (principal_offset_frac="
                    f"{sim.principal_offset_frac:g}, pitch_deg_range={list(sim.pitch_deg_range)}) "
                    f"draws cameras of {have[0]:.1f} x {have[1]:.1f} deg that cannot cover the "
                    f"canonical view of {view[0]:.1f} x {view[1]:.1f} deg; give a wider "
                    f"dataset.sim.{what} or a narrower canonical view (larger camera.fx, "
                    "camera.fy)",
                    "camera",
                ) from None


#: where ``SteeringModule``'s parameters (its error keys) are in the config
MODULE_KEYS = {
    "net": "model.net",
    "net.fusion": "fusion.at",
    "net.input_height": "data.height",
    "net.input_width": "data.width",
    "loss": "loss",
    "optimizer": "model.optimizer",
    "scheduler": "model.scheduler",
    "eval_context": "data.eval_context",
    "channels_last": "compute.channels_last",
}


def build_module(config: Config, contract: FrameContract) -> SteeringModule:
    """The ``SteeringModule`` of the config; its checkpoints store ``contract`` (the data's
    frame contract, as ``SteeringModule``'s ``preprocess``: ``FrameContract.to_dict``)."""
    model, data = config["model"], config["data"]
    net = {
        **model["net"],
        "fusion": config["fusion"]["at"],
        "input_height": data["height"],
        "input_width": data["width"],
    }
    with config_scope(parts=MODULE_KEYS):
        return SteeringModule(
            net=net,
            loss=dict(config["loss"]),
            optimizer=model.get("optimizer"),
            scheduler=model.get("scheduler"),
            eval_context=data["eval_context"],
            preprocess=contract.to_dict(),
            channels_last=bool(config["compute"]["channels_last"]),
        )


# --------------------------------------------------------------------------- Lightning
def build_loggers(
    parts: LightningParts, config: Config, name: str, point: ResumePoint | None
) -> list[Logger]:
    """The loggers of the ``logger`` node (``parts.loggers``); an MLflow logger gets the run
    name, and on resume the MLflow run the resumed run logged to (it must still be in the
    store)."""
    loggers = []
    for key, make in parts.loggers.items():
        lcfg = config["logger"][key]
        extra = {}
        if "MLFlowLogger" in lcfg.get("_target_", ""):
            extra = {"run_name": name}
            if point is not None and point.mlflow_run_id:
                extra["run_id"] = _existing_mlflow_run(lcfg, point)
        loggers.append(make(**extra))
    return loggers


def _existing_mlflow_run(lcfg: Config, point: ResumePoint) -> str:
    uri = resolve_tracking_uri(lcfg.get("tracking_uri"))
    if not run_exists(uri, point.mlflow_run_id):
        raise ConfigError(
            f"resume: the run in {point.output_dir} logged to MLflow run {point.mlflow_run_id}, "
            f"which is not in the store {uri} (deleted, or MLFLOW_TRACKING_URI changed)"
        )
    return point.mlflow_run_id


def build_trainer(parts: LightningParts, loggers: list[Logger]) -> L.Trainer:
    """The trainer of the ``trainer`` node with the callbacks of ``callbacks`` and checkpoints
    whose failed writes name the file and the reason."""
    made = (make() for make in parts.callbacks)
    callbacks = [c for c in made if c is not None]  # an entry that is off builds None
    if not loggers:  # nothing to monitor the learning rate into
        callbacks = [c for c in callbacks if not isinstance(c, LearningRateMonitor)]
    return parts.trainer(
        logger=loggers or False,
        callbacks=callbacks,
        plugins=[checked_checkpoint_io()],
    )


# --------------------------------------------------------------------------- names and tags
def training_run_tags(
    config: Config, dataset: str, dataset_root, job: HydraJob, fingerprint: str | None = None
) -> dict[str, object]:
    """The MLflow tags that place a run in an experiment's grid (``steerlab.report``; the
    ``job``'s choices of ``budget`` and ``experiment``), and its results ``fingerprint`` where
    given (``TrainingPlan.results_fingerprint``: of the config as composed, before
    ``trainer.precision: auto`` is resolved)."""
    tags = run_tags(config, dataset, dataset_root, {g: job.choice(g) for g in CHOICE_TAGS})
    if fingerprint is not None:
        tags[TAG_CONFIG_FINGERPRINT] = fingerprint
    return tags


def reusable_run(config: Config, fingerprint: str):
    """With ``reuse=true`` (and no resume), the FINISHED run of the config's MLflow store that
    has the results ``fingerprint`` (``steerlab.runs.fingerprints``), else None."""
    lcfg = (config.get("logger") or {}).get("mlflow")
    if not config.get("reuse") or config.get("resume") or lcfg is None:
        return None
    uri = resolve_tracking_uri(lcfg.get("tracking_uri"))
    return finished_run_with(MlflowClient(uri), fingerprint)


def failed_job_tags(config: Config, job: HydraJob) -> dict[str, object]:
    """The tags of a sweep job that failed, perhaps before its data source was made."""
    name = str(config["dataset"]["name"])
    tags = training_run_tags(config, name, config["dataset"]["root"], job)
    tags[TAG_RUN_NAME] = config_run_name(config, name)
    return tags
