"""Loading a trained ``SteeringNet`` from a Lightning checkpoint, safely.

``torch.load(..., weights_only=True)`` unpickles tensors and plain containers only, so a
checkpoint file cannot run code when it is opened. The network's architecture and its frame
contract (``data.frame_contract.FrameContract``: crop, input size, raw size, colour order,
interpolation, orientation normalisation, the simulator config) come from the checkpoint's
hyper-parameters (``net``; ``preprocess``, the contract's ``to_dict``). A checkpoint whose
``preprocess`` lacks fields gets their defaults (``FrameContract.from_dict``); one without any
is refused.
"""

from __future__ import annotations

import io
import pickle
from collections.abc import Mapping
from pathlib import Path

import torch

from steerlab.data.frame_contract import FrameContract
from steerlab.errors import ConfigError
from steerlab.files import write_bytes
from steerlab.models import SteeringNet


def load_steering_checkpoint(
    path: str | Path, device: str = "cpu"
) -> tuple[SteeringNet, FrameContract]:
    """``(SteeringNet in eval mode, its FrameContract)`` of a steerlab training checkpoint."""
    path = Path(path)
    ckpt = read_checkpoint_file(path, device)
    hp = ckpt.get("hyper_parameters") if isinstance(ckpt, dict) else None
    if not isinstance(hp, dict) or "net" not in hp or "state_dict" not in ckpt:
        raise ConfigError(
            f"ckpt={path}: not a steerlab training checkpoint (no net hyper-parameters)"
        )
    state = {k[len("net.") :]: v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    check_finite_weights(path, state)
    try:
        net = SteeringNet(**(hp.get("net") or {}))
        net.load_state_dict(state)
    except (TypeError, ValueError, RuntimeError) as exc:  # ConfigError is a ValueError
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        # a state-dict mismatch's first line is a heading; its second says which weight
        first = next((ln for ln in lines if not ln.endswith(":")), type(exc).__name__)[:200]
        raise ConfigError(
            f"ckpt={path}: its net hyper-parameters and weights do not make a SteeringNet "
            f"({first}); it was not saved by this steerlab, or was edited"
        ) from None
    return net.eval().to(device), _contract(path, hp.get("preprocess"), net)


#: the first bytes of the files ``torch.save`` writes: a zip archive, or a pickle (protocol 2+)
CHECKPOINT_MAGIC = (b"PK\x03\x04", b"\x80")


def read_checkpoint_file(path: Path, device: str = "cpu", option: str = "ckpt") -> object:
    """The content of a checkpoint file, opened with ``weights_only=True`` (no code runs); a
    missing file, a file of another kind (random bytes, a video, a YAML file), a truncated one
    or one holding Python objects is a one-line ``ConfigError`` saying which, naming
    ``option=path``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{option}={path}: no such checkpoint file")
    with open(path, "rb") as f:
        head = f.read(4)
    if not head.startswith(CHECKPOINT_MAGIC):
        raise ConfigError(
            f"{option}={path}: not a PyTorch checkpoint file (it starts with {head!r}, not a "
            "zip archive or a pickle); give a checkpoints/*.ckpt of a steerlab run"
        )
    try:
        return torch.load(path, map_location=device, weights_only=True)
    except (
        pickle.UnpicklingError,
        RuntimeError,
        EOFError,
        ValueError,
        KeyError,
        IndexError,
        OSError,
    ) as e:
        raise ConfigError(f"{option}={path}: {_refusal(e)}") from None


def check_finite_weights(path: Path, state: Mapping[str, torch.Tensor]) -> None:
    """Refuse weights holding NaN or infinity, naming the first such tensor and how many."""
    for name, tensor in state.items():
        if torch.is_tensor(tensor) and tensor.is_floating_point():
            bad = int((~torch.isfinite(tensor)).sum())
            if bad:
                raise ConfigError(
                    f"ckpt={path}: weight {name} holds {bad} NaN or infinite values of "
                    f"{tensor.numel()}: the training diverged before this checkpoint was saved; "
                    "use an earlier checkpoint or train again with a lower lr"
                )


def _contract(path: Path, stored: object, net: SteeringNet) -> FrameContract:
    """The checkpoint's frame contract, checked against its network's input size."""
    if not isinstance(stored, Mapping) or not stored:
        raise ConfigError(
            f"ckpt={path}: the checkpoint records no frame contract (hyper-parameter "
            "preprocess), so the crop and size of its frames are unknown; save it with "
            "steerlab.runs.checkpoints.save_steering_checkpoint and a FrameContract"
        )
    try:
        contract = FrameContract.from_dict(stored, net.encoder.input_size)
    except ConfigError as exc:
        raise ConfigError(f"ckpt={path}: {exc}") from None
    if (contract.height, contract.width) != tuple(net.encoder.input_size):
        h, w = net.encoder.input_size
        raise ConfigError(
            f"ckpt={path}: its frame contract's network input is {contract.width}x"
            f"{contract.height} but the network takes {w}x{h}"
        )
    return contract


def _refusal(exc: BaseException) -> str:
    """Why ``torch.load(weights_only=True)`` refused a file, in one line: the object it would
    not build, or that the file is no PyTorch checkpoint (never torch's advice to retry with
    ``weights_only=False``, which would run the file's code)."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    blocked = next((ln for ln in lines if "GLOBAL" in ln or "Unsupported global" in ln), None)
    if blocked:
        return (
            "refused: the file holds Python objects, not only weights, and loading it could run "
            f"code ({blocked.rstrip('.')}); steerlab opens checkpoints with weights_only=True only"
        )
    return (
        "not a PyTorch checkpoint file (truncated, or another format: "
        f"{type(exc).__name__}{': ' + lines[0][:120] if lines else ''})"
    )


def save_steering_checkpoint(
    net, net_kwargs: dict, contract: FrameContract | Mapping, path: str | Path
) -> Path:
    """Save a bare ``SteeringNet`` (built with ``SteeringNet(**net_kwargs)``) as a checkpoint that
    ``load_steering_checkpoint`` reads (drive, export, predict): its weights under ``net.``, and
    ``net_kwargs`` and the frame ``contract`` (``to_dict``) as the hyper-parameters a training
    checkpoint has. A mapping is stored as it is, once ``FrameContract.from_dict`` reads it (an
    older checkpoint's form). For networks trained outside steerlab's training job, and for
    tests and benchmarks."""
    path = Path(path)
    if isinstance(contract, FrameContract):
        stored = contract.to_dict()
    else:
        FrameContract.from_dict(contract, net.encoder.input_size)  # readable, or ConfigError
        stored = dict(contract)
    state = {f"net.{k}": v for k, v in net.state_dict().items()}
    hp = {"net": dict(net_kwargs), "preprocess": stored}
    save_whole({"state_dict": state, "hyper_parameters": hp}, path, "the checkpoint")
    return path


def save_whole(obj, path: str | Path, what: str = "", hint: str = "") -> Path:
    """``torch.save(obj)`` to ``path`` whole or not at all: serialised in memory, then written
    under a temporary name beside ``path`` and renamed (``steerlab.files``); a full disk is an
    ``OutputWriteError`` naming ``path``, never a truncated file under its name."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write_bytes(path, buffer.getbuffer(), what, hint)


def checked_checkpoint_io():
    """Lightning's ``TorchCheckpointIO`` writing each checkpoint whole or not at all, under a
    temporary name in the checkpoint's own folder (``save_whole``; Lightning's own goes through
    ``$TMPDIR``, another file system, and can leave a truncated file under the final name), its
    failed writes naming the checkpoint and the reason (``OutputWriteError``)."""
    # Lightning only here: predict, export and drive load checkpoints without it (about 2.4 s
    # of import time at their start)
    from lightning.pytorch.plugins.io import TorchCheckpointIO

    class CheckedCheckpointIO(TorchCheckpointIO):
        def save_checkpoint(self, checkpoint, path, storage_options=None) -> None:
            save_whole(
                checkpoint,
                path,
                "the checkpoint",
                "; the previous checkpoints are intact: make room, then continue the run "
                "with resume=true",
            )

    return CheckedCheckpointIO()
