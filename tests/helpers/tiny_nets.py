"""A small ``SteeringNet`` saved as a checkpoint, for the tests of the commands that read one."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from steerlab.data.camera import Crop
from steerlab.data.frame_contract import FrameContract
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import save_steering_checkpoint
from steerlab.sim import SimConfig, recommended_crop

#: a small network: fast to export and to step
NET = {"lstm_hidden": 16, "fc_dim": 32}


def tiny_net(fusion: str) -> SteeringNet:
    """The seeded tiny network with ``fusion``, in eval mode (the same weights every call)."""
    torch.manual_seed(0)
    return SteeringNet(fusion=fusion, **NET).eval()


def save_tiny_checkpoint(path, fusion: str, preprocess: FrameContract | dict) -> SteeringNet:
    """Save ``tiny_net(fusion)`` with its frame contract ``preprocess`` (a ``FrameContract``, or
    a checkpoint's stored ``preprocess`` dict, as an older checkpoint holds it); returns the
    network."""
    net = tiny_net(fusion)
    save_steering_checkpoint(net, {"fusion": fusion, **NET}, preprocess, path)
    return net


def sim_trained_preprocess(width: int = 320, height: int = 160) -> FrameContract:
    """The frame contract the training job builds for simulator frames of ``width`` x
    ``height`` (the simulator's recommended crop, a 66x200 input, ``raw_size`` (width,
    height)): the main job's checkpoint at the default 320x160."""
    sim = {"width": width, "height": height}
    crop = Crop(**recommended_crop(SimConfig(**sim)))
    return FrameContract(crop, 66, 200, raw_size=(width, height), dataset="sim", sim=sim)


class TinyCheckpoints:
    """Tiny checkpoints saved once into ``folder`` (the session's): ``get(fusion, preprocess)``
    gives the file of that pair and a fresh copy of its network (a test may change it)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self._saved: dict[tuple[str, str], Path] = {}

    def get(
        self, fusion: str, preprocess: FrameContract | dict | None = None
    ) -> tuple[Path, SteeringNet]:
        """``preprocess`` (a ``FrameContract`` or a stored ``preprocess`` dict) defaults to
        ``sim_trained_preprocess()`` (320x160 simulator frames)."""
        preprocess = sim_trained_preprocess() if preprocess is None else preprocess
        stored = preprocess.to_dict() if isinstance(preprocess, FrameContract) else preprocess
        key = (fusion, json.dumps(stored, sort_keys=True))
        if key not in self._saved:
            path = self.folder / f"{fusion}_{len(self._saved)}.ckpt"
            save_tiny_checkpoint(path, fusion, preprocess)
            self._saved[key] = path
        return self._saved[key], tiny_net(fusion)
