"""A small ``SteeringNet`` saved as a checkpoint, for the tests of the commands that read one."""

from __future__ import annotations

import torch

from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import preprocess_from_config, save_steering_checkpoint
from steerlab.sim import SimConfig, recommended_crop

#: a small network: fast to export and to step
NET = {"lstm_hidden": 16, "fc_dim": 32}


def save_tiny_checkpoint(path, fusion: str, preprocess: dict) -> SteeringNet:
    """Save a seeded tiny network with ``fusion`` and ``preprocess``; returns it in eval mode."""
    torch.manual_seed(0)
    net = SteeringNet(fusion=fusion, **NET)
    save_steering_checkpoint(net, {"fusion": fusion, **NET}, preprocess, path)
    return net.eval()


def sim_trained_preprocess(width: int = 320, height: int = 160) -> dict:
    """The ``preprocess`` the training job records for simulator frames of ``width`` x
    ``height`` (the simulator's recommended crop, a 66x200 input, ``raw_size`` [width,
    height]): the main job's checkpoint at the default 320x160."""
    sim = {"width": width, "height": height}
    dataset = {"name": "sim", "sim": sim, "crop": recommended_crop(SimConfig(**sim))}
    cfg = {"dataset": dataset, "data": {"height": 66, "width": 200}}
    return preprocess_from_config(cfg, raw_size=(width, height))
