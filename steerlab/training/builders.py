"""The pieces of a training run, built from its composed config (``conf/train.yaml``): the data
source and datamodule, the ``SteeringModule``, the loggers, callbacks and trainer, and what
the run is named and tagged. ``steerlab.training.run`` puts them together.

A library class names its own parameters in a ``ConfigError``; each builder here places them
in the config (``config_scope``): ``SteeringModule``'s ``net.lstm_hidden`` is
``model.net.lstm_hidden``, the datamodule's ``seq_len`` is ``data.seq_len``."""

from __future__ import annotations

import logging
from contextlib import AbstractContextManager
from pathlib import Path

import lightning as L
import numpy as np
from hydra.utils import instantiate
from lightning.pytorch.callbacks import LearningRateMonitor
from lightning.pytorch.loggers import Logger
from mlflow import MlflowClient
from omegaconf import DictConfig, OmegaConf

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
from steerlab.runs.resume import ResumePoint, find_resume_point
from steerlab.runs.sweeps import HydraJob
from steerlab.runs.tracking import resolve_tracking_uri, run_exists
from steerlab.sim.config import SimConfig
from steerlab.sim.rig import extreme_cameras
from steerlab.training.compute import keep_freed_memory, resolve_precision, set_threads
from steerlab.training.module import SteeringModule

log = logging.getLogger("steerlab.train")


def apply_compute(cfg: DictConfig) -> None:
    """Resolve ``trainer.precision: auto`` in the config (so the run logs what it used), set
    torch's threads (``compute.threads``) and the allocator (``compute.keep_freed_memory``)."""
    cfg.trainer.precision = resolve_precision(cfg.trainer.precision, cfg.trainer.accelerator)
    with config_scope("compute"):
        set_threads(cfg.compute.threads)
    keep_freed_memory(bool(cfg.compute.keep_freed_memory))


def find_resume(cfg: DictConfig, fingerprint: dict, job: HydraJob) -> ResumePoint | None:
    """The ``ResumePoint`` of ``resume=...`` (None for a fresh run); points ``paths.output_dir``
    at the resumed run's folder."""
    point = find_resume_point(
        cfg.get("resume"), Path(cfg.paths.outputs_dir), fingerprint, sweep=job.multirun
    )
    if point is not None:
        cfg.paths.output_dir = str(point.output_dir)
        log.info("resuming %s from %s", point.output_dir, point.checkpoint)
    return point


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


def build_source(cfg: DictConfig) -> DatasetSource:
    """The ``DatasetSource`` of ``cfg.dataset`` (its ``name`` picks the reader)."""
    return source_from_config(OmegaConf.to_container(cfg.dataset, resolve=True))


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


def build_datamodule(cfg: DictConfig, source: DatasetSource) -> SteeringDataModule:
    """The datamodule of ``cfg.data`` over ``source``; it builds the run's frame contract when
    it reads the data (``SteeringDataModule.contract``), with ``dataset.sim`` for the
    simulator (the camera the closed loop drives with)."""
    sim = cfg.dataset.get("sim") if cfg.dataset.get("name") == "sim" else None
    canonical = canonical_camera(cfg)
    with data_scope():
        return SteeringDataModule(
            source,
            cache_dir=cfg.paths.cache_dir,
            orientation_norm=cfg.fusion.norm,
            progress=source.progress,
            sim_config=None if sim is None else OmegaConf.to_container(sim, resolve=True),
            canonical=canonical,
            speed=bool(cfg.model.net.get("speed_input", False)),
            **OmegaConf.to_container(cfg.data, resolve=True),
        )


def canonical_camera(cfg: DictConfig) -> CanonicalCamera | None:
    """The ``CanonicalCamera`` of ``camera=canonical`` (``camera.fx`` ...), None for
    ``camera=native`` (or a config without the group). For ``dataset=sim`` every camera the
    simulator may draw must cover it: checked here, before any data is generated."""
    camera = cfg.get("camera")
    if camera is None or camera.get("mode", "native") == "native":
        return None
    with config_scope("camera"):
        canonical = CanonicalCamera(**{k: camera.get(k) for k in CANONICAL_KEYS})
    if cfg.dataset.get("name") == "sim":
        with config_scope("dataset.sim"):
            sim = SimConfig.from_dict(OmegaConf.to_container(cfg.dataset.sim, resolve=True))
        check_sim_cameras_cover(sim, canonical, cfg.data.width, cfg.data.height)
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


def build_module(cfg: DictConfig, contract: FrameContract) -> SteeringModule:
    """The ``SteeringModule`` of the config; its checkpoints store ``contract`` (the data's
    frame contract, as ``SteeringModule``'s ``preprocess``: ``FrameContract.to_dict``)."""
    model = OmegaConf.to_container(cfg.model, resolve=True)
    net = {
        **model["net"],
        "fusion": cfg.fusion.at,
        "input_height": cfg.data.height,
        "input_width": cfg.data.width,
    }
    with config_scope(parts=MODULE_KEYS):
        return SteeringModule(
            net=net,
            loss=OmegaConf.to_container(cfg.loss, resolve=True),
            optimizer=model.get("optimizer"),
            scheduler=model.get("scheduler"),
            eval_context=cfg.data.eval_context,
            preprocess=contract.to_dict(),
            channels_last=bool(cfg.compute.channels_last),
        )


# --------------------------------------------------------------------------- Lightning
def build_loggers(cfg: DictConfig, name: str, point: ResumePoint | None) -> list[Logger]:
    """The loggers of ``cfg.logger``; an MLflow logger gets the run name, and on resume the
    MLflow run the resumed run logged to (it must still be in the store)."""
    loggers = []
    for lcfg in (cfg.get("logger") or {}).values():
        extra = {}
        if "MLFlowLogger" in lcfg.get("_target_", ""):
            extra = {"run_name": name}
            if point is not None and point.mlflow_run_id:
                extra["run_id"] = _existing_mlflow_run(lcfg, point)
        loggers.append(instantiate(lcfg, **extra))
    return loggers


def _existing_mlflow_run(lcfg: DictConfig, point: ResumePoint) -> str:
    uri = resolve_tracking_uri(lcfg.get("tracking_uri"))
    if not run_exists(uri, point.mlflow_run_id):
        raise ConfigError(
            f"resume: the run in {point.output_dir} logged to MLflow run {point.mlflow_run_id}, "
            f"which is not in the store {uri} (deleted, or MLFLOW_TRACKING_URI changed)"
        )
    return point.mlflow_run_id


def build_trainer(cfg: DictConfig, loggers: list[Logger]) -> L.Trainer:
    """The trainer of ``cfg.trainer`` with the callbacks of ``cfg.callbacks`` and checkpoints
    whose failed writes name the file and the reason."""
    made = (instantiate(c) for c in (cfg.get("callbacks") or {}).values() if c is not None)
    callbacks = [c for c in made if c is not None]  # an entry that is off builds None
    if not loggers:  # nothing to monitor the learning rate into
        callbacks = [c for c in callbacks if not isinstance(c, LearningRateMonitor)]
    return instantiate(
        cfg.trainer, logger=loggers or False, callbacks=callbacks, plugins=[checked_checkpoint_io()]
    )


# --------------------------------------------------------------------------- names and tags
def training_run_tags(
    cfg: DictConfig, dataset: str, dataset_root, job: HydraJob, fingerprint: str | None = None
) -> dict[str, object]:
    """The MLflow tags that place a run in an experiment's grid (``steerlab.report``; the
    ``job``'s choices of ``budget`` and ``experiment``), and its results ``fingerprint`` where
    given (``training.composed.results_fingerprint`` of the config as composed, before
    ``apply_compute`` resolves ``trainer.precision: auto``)."""
    tags = run_tags(cfg, dataset, dataset_root, {g: job.choice(g) for g in CHOICE_TAGS})
    if fingerprint is not None:
        tags[TAG_CONFIG_FINGERPRINT] = fingerprint
    return tags


def reusable_run(cfg: DictConfig, fingerprint: str):
    """With ``reuse=true`` (and no resume), the FINISHED run of the config's MLflow store that
    has the results ``fingerprint`` (``steerlab.runs.fingerprints``), else None."""
    lcfg = (cfg.get("logger") or {}).get("mlflow")
    if not cfg.get("reuse") or cfg.get("resume") or lcfg is None:
        return None
    uri = resolve_tracking_uri(lcfg.get("tracking_uri"))
    return finished_run_with(MlflowClient(uri), fingerprint)


def failed_job_tags(cfg: DictConfig, job: HydraJob) -> dict[str, object]:
    """The tags of a sweep job that failed, perhaps before its data source was made."""
    name = str(cfg.dataset.name)
    tags = training_run_tags(cfg, name, cfg.dataset.root, job)
    tags[TAG_RUN_NAME] = config_run_name(cfg, name)
    return tags
