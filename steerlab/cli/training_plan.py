"""A composed training config (``conf/train.yaml``, a ``DictConfig``) as the plain values the
layers below take: the whole run as a ``training.plan.TrainingPlan`` (``plan_training``, what
``training.run.train`` takes), resolved (``resolved_config``, what ``config.yaml`` holds; its
MLflow params are ``runs.contract.logged_params`` of it), the part that decides its results and
that part's hash (``results_config``, ``results_fingerprint``), and the resume fingerprint
(``run_fingerprint``), and the Lightning parts as factories (``lightning_parts``). This is the
command line's side of a training run: below ``cli/``, ``training/`` takes the plan and never
sees a composed config. ``runs/`` holds the names (``contract.NOT_LOGGED``,
``fingerprints.NOT_RESULTS``) and hashes dicts (``fingerprints.fingerprint_hash``)."""

from __future__ import annotations

import copy
import logging
from pathlib import Path
from typing import Any

from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf, open_dict

from steerlab.catalog.datasets import generator_version
from steerlab.runs.fingerprints import (
    GENERATED_DATASETS,
    NOT_RESULTS,
    RUN_FOLDER,
    config_fingerprint,
    fingerprint_hash,
    without_neutral_defaults,
)
from steerlab.runs.resume import find_resume_point
from steerlab.runs.sweeps import HydraJob
from steerlab.training.compute import resolve_precision
from steerlab.training.plan import LightningParts, TrainingPlan

log = logging.getLogger("steerlab.train")


def plan_training(cfg: DictConfig, job: HydraJob | None = None) -> TrainingPlan:
    """The ``TrainingPlan`` of a composed training config; ``cfg`` is left as it is.

    The results fingerprint is of the config as composed (``trainer.precision: auto`` as
    typed, and the data generator's version); then ``trainer.precision`` is resolved
    (``training.compute.resolve_precision``) in a copy, whose resume fingerprint
    ``resume=...`` looks up (``runs.resume.find_resume_point``: a ``ConfigError`` naming what
    is wrong), and whose ``paths.output_dir`` becomes the resumed run's folder."""
    job = job or HydraJob()
    results = results_fingerprint(cfg, generator_version(cfg.dataset.get("name")))
    decided = copy.deepcopy(cfg)
    decided.trainer.precision = resolve_precision(
        decided.trainer.precision, decided.trainer.accelerator
    )
    fingerprint = run_fingerprint(decided)
    point = find_resume_point(
        decided.get("resume"), Path(decided.paths.outputs_dir), fingerprint, sweep=job.multirun
    )
    if point is not None:
        decided.paths.output_dir = str(point.output_dir)
    config = resolved_config(decided)
    yaml = OmegaConf.to_yaml(config)
    return TrainingPlan(config, yaml, results, fingerprint, lightning_parts(config), point, job)


def lightning_parts(config: dict[str, Any]) -> LightningParts:
    """The factories of the resolved config's ``trainer``, ``logger`` and ``callbacks`` nodes
    (Hydra's ``instantiate`` with ``_partial_``: each ``_target_`` is imported now, and its
    object is made when the run starts)."""
    loggers = {k: instantiate(v, _partial_=True) for k, v in (config.get("logger") or {}).items()}
    callbacks = [
        instantiate(c, _partial_=True)
        for c in (config.get("callbacks") or {}).values()
        if c is not None
    ]
    return LightningParts(instantiate(config["trainer"], _partial_=True), loggers, callbacks)


def resolved_config(cfg: DictConfig) -> dict[str, Any]:
    """A run's configuration with every interpolation resolved, without Hydra's own node: what
    ``config.yaml`` holds, and what the params and the resume fingerprint are made of."""
    return {
        k: OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
        for k, v in cfg.items_ex(resolve=False)
        if k != "hydra"
    }


def results_config(cfg: DictConfig, generator_version: int | None = None) -> dict[str, Any]:
    """The part of a training config that decides its results: resolved, without Hydra's node,
    ``NOT_RESULTS``, ``paths`` (and ``dataset.root`` for a generated data set) and the
    options at their neutral value (``fingerprints.NEUTRAL_DEFAULTS``), with the
    generator's version of a generated data set (``catalog.datasets.generator_version``: the
    same config makes other data after a new generator). The keys go before the config is
    resolved: a config composed without a Hydra run (the report's) cannot resolve
    ``paths.output_dir``."""
    plain = OmegaConf.to_container(cfg, resolve=False)
    plain.pop("hydra", None)
    detached = OmegaConf.create(plain)  # a detached copy: the caller's config is left as it was
    with open_dict(detached):
        for key in NOT_RESULTS:
            parent, _, leaf = key.rpartition(".")
            node = OmegaConf.select(detached, parent) if parent else detached
            if isinstance(node, DictConfig) and leaf in node:
                del node[leaf]
        if OmegaConf.select(detached, "dataset.name") in GENERATED_DATASETS:
            del detached.dataset["root"]
        if "output_dir" in detached.get("paths", {}):  # Hydra's run folder: none when composed
            del detached.paths["output_dir"]
    resolved = without_neutral_defaults(OmegaConf.to_container(detached, resolve=True))
    resolved.pop("paths", None)
    if generator_version is not None:
        resolved["generator_version"] = int(generator_version)
    return resolved


def results_fingerprint(cfg: DictConfig, generator_version: int | None = None) -> str:
    """The hash of ``results_config(cfg, generator_version)``."""
    return fingerprint_hash(results_config(cfg, generator_version))


def run_fingerprint(cfg: DictConfig) -> dict:
    """The resume fingerprint of a training config: its resolved config with the run folder
    ``RUN_FOLDER`` (in a copy: ``cfg`` is left as it is)."""
    detached = copy.deepcopy(cfg)  # its interpolations resolve within the copy
    detached.paths.output_dir = RUN_FOLDER
    return config_fingerprint(resolved_config(detached))
