"""Loading a trained ``SteeringNet`` from a Lightning checkpoint, safely.

``torch.load(..., weights_only=True)`` unpickles tensors and plain containers only, so a
checkpoint file cannot run code when it is opened. The network's architecture and the data
preparation (``preprocess``: crop, input size, interpolation, orientation normalisation, the
simulator config) come from the checkpoint's hyper-parameters; checkpoints written before
they were stored fall back to the run folder's ``config.yaml``.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import torch
import yaml

from steerlab.errors import ConfigError, is_write_error, write_error
from steerlab.models import SteeringNet
from steerlab.sim.config import SimConfig


def load_steering_checkpoint(path: str | Path, device: str = "cpu"):
    """``(SteeringNet in eval mode, preprocess dict)`` of a steerlab training checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"ckpt={path}: no such checkpoint file")
    try:
        ckpt = torch.load(path, map_location=device, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, KeyError) as e:
        raise ConfigError(f"ckpt={path}: {_refusal(e)}") from None
    hp = ckpt.get("hyper_parameters") if isinstance(ckpt, dict) else None
    if not isinstance(hp, dict) or "net" not in hp or "state_dict" not in ckpt:
        raise ConfigError(
            f"ckpt={path}: not a steerlab training checkpoint (no net hyper-parameters)"
        )
    net = SteeringNet(**(hp.get("net") or {}))
    state = {k[len("net.") :]: v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    net.load_state_dict(state)
    preprocess = hp.get("preprocess") or _preprocess_from_run_folder(path, net)
    return net.eval().to(device), preprocess


def _refusal(exc: BaseException) -> str:
    """Why ``torch.load(weights_only=True)`` refused a file, in one line: the object it would
    not build, or that the file is no PyTorch checkpoint (never torch's advice to retry with
    ``weights_only=False``, which would run the file's code)."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    blocked = next((ln for ln in lines if "GLOBAL" in ln or "Unsupported" in ln), None)
    if blocked:
        return (
            "refused: the file holds Python objects, not only weights, and loading it could run "
            f"code ({blocked.rstrip('.')}); steerlab opens checkpoints with weights_only=True only"
        )
    return (
        "not a PyTorch checkpoint file (truncated, or another format: "
        f"{type(exc).__name__}{': ' + lines[0][:120] if lines else ''})"
    )


def save_steering_checkpoint(net, net_kwargs: dict, preprocess: dict, path: str | Path) -> Path:
    """Save a bare ``SteeringNet`` (built with ``SteeringNet(**net_kwargs)``) as a checkpoint that
    ``load_steering_checkpoint`` reads (drive, export, predict): its weights under ``net.``, and
    ``net_kwargs`` and ``preprocess`` as the hyper-parameters a training checkpoint has. For
    networks trained outside steerlab's training job, and for tests and benchmarks."""
    path = Path(path)
    state = {f"net.{k}": v for k, v in net.state_dict().items()}
    hp = {"net": dict(net_kwargs), "preprocess": dict(preprocess)}
    torch.save({"state_dict": state, "hyper_parameters": hp}, path)
    return path


def preprocess_from_config(cfg: dict, raw_size: tuple[int, int] | None = None) -> dict:
    """The ``preprocess`` of a run from its resolved config (``config.yaml``'s content, or the
    training job's ``dataset``/``data``/``fusion`` nodes as plain dicts).

    ``raw_size``: ``(width, height)`` of the training data's raw frames, the size ``crop`` (raw
    pixels) was given for (``data.sequence.raw_frame_size``); for the simulator it follows from
    its config when not given."""
    ds, data = cfg.get("dataset") or {}, cfg.get("data") or {}
    sim = ds.get("sim") if ds.get("name") == "sim" else None
    if raw_size is None and sim is not None:
        raw_size = sim_raw_size(sim)
    return {
        "raw_size": None if raw_size is None else [int(raw_size[0]), int(raw_size[1])],
        "dataset": ds.get("name"),
        "crop": ds.get("crop"),
        "height": int(data.get("height", 66)),
        "width": int(data.get("width", 200)),
        "interpolation": str(data.get("interpolation", "area")),
        "orientation_norm": str((cfg.get("fusion") or {}).get("norm", "scale")),
        "sim": sim,
    }


def sim_raw_size(sim: dict) -> tuple[int, int]:
    """``(width, height)`` of the frames a simulator config (a ``dataset.sim`` node) renders."""
    return (int(sim.get("width", SimConfig.width)), int(sim.get("height", SimConfig.height)))


def raw_size_of(preprocess: dict) -> tuple[int, int] | None:
    """``(width, height)`` of the raw frames a checkpoint's ``crop`` (raw pixels) was given for:
    ``preprocess["raw_size"]``; for a checkpoint written before it was recorded, the simulator
    config's size when it was trained on the simulator (``dataset: sim``, ``preprocess["sim"]``),
    else None (unknown)."""
    size = (preprocess or {}).get("raw_size")
    if size:
        return int(size[0]), int(size[1])
    if (preprocess or {}).get("dataset") == "sim":
        return sim_raw_size(preprocess.get("sim") or {})
    return None


def _preprocess_from_run_folder(ckpt: Path, net) -> dict:
    for folder in (ckpt.parent, ckpt.parent.parent):
        cfg_file = folder / "config.yaml"
        if cfg_file.is_file():
            return preprocess_from_config(yaml.safe_load(cfg_file.read_text()) or {})
    h, w = net.encoder.input_size
    return {"dataset": None, "crop": None, "height": h, "width": w}


def checked_checkpoint_io():
    """Lightning's ``TorchCheckpointIO`` (which writes each checkpoint to a temporary file and
    renames it when complete) whose failed writes name the checkpoint and the reason
    (``OutputWriteError``: disk full, read-only folder, ...) instead of a bare ``OSError``."""
    # Lightning only here: predict, export and drive load checkpoints without it (about 2.4 s
    # of import time at their start)
    from lightning.pytorch.plugins.io import TorchCheckpointIO

    class CheckedCheckpointIO(TorchCheckpointIO):
        def save_checkpoint(self, checkpoint, path, storage_options=None) -> None:
            try:
                super().save_checkpoint(checkpoint, path, storage_options=storage_options)
            except OSError as exc:
                if not is_write_error(exc):
                    raise
                raise write_error(
                    exc,
                    path,
                    "the checkpoint",
                    "; the previous checkpoints are intact: make room, then continue the run "
                    "with resume=true",
                ) from None

    return CheckedCheckpointIO()
