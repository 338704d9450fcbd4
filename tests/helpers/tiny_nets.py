"""A small ``SteeringNet`` saved as a checkpoint, for the tests of the commands that read one."""

from __future__ import annotations

import torch

from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import save_steering_checkpoint

#: a small network: fast to export and to step
NET = {"lstm_hidden": 16, "fc_dim": 32}


def save_tiny_checkpoint(path, fusion: str, preprocess: dict) -> SteeringNet:
    """Save a seeded tiny network with ``fusion`` and ``preprocess``; returns it in eval mode."""
    torch.manual_seed(0)
    net = SteeringNet(fusion=fusion, **NET)
    save_steering_checkpoint(net, {"fusion": fusion, **NET}, preprocess, path)
    return net.eval()
