"""How a run uses the hardware: numeric precision, memory format, CPU threads.

``trainer.precision: auto`` (the default) is resolved here, once per run, from what the
machine can do fast; the resolved value is what the run logs (MLflow param
``trainer/precision`` and tag ``precision``), so a table never mixes precisions unseen:

* CPU with native bfloat16 (AMX or AVX512-BF16: Intel Sapphire Rapids and later, AMD Zen 4
  and later): ``bf16-mixed``, 2.5-3x faster training than float32 on such a machine
  (benchmarks/README.md) at the same accuracy;
* other CPUs: ``32-true`` (bfloat16 is emulated there and slower than float32);
* CUDA GPUs: ``bf16-mixed`` where supported (Ampere and later), else ``16-mixed``.

Any Lightning precision (``32-true``, ``bf16-mixed``, ``16-mixed``, ``64-true``, ...) can be
set instead; ``32-true`` reproduces float32 numbers on every machine.
"""

from __future__ import annotations

import torch

from steerlab.errors import ConfigError

AUTO = "auto"
CPU_ACCELERATORS = ("cpu",)
GPU_ACCELERATORS = ("gpu", "cuda")


def cpu_has_native_bf16() -> bool:
    """True if this CPU computes bfloat16 matrix products in hardware (AMX or AVX512-BF16)."""
    checks = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    return any(bool(getattr(torch.cpu, name, lambda: False)()) for name in checks)


def resolve_precision(precision: str | int, accelerator: str) -> str:
    """The Lightning precision for ``trainer.precision`` (``auto`` resolved, others kept)."""
    value = str(precision)
    if value != AUTO:
        return value
    acc = str(accelerator).lower()
    if acc == "auto":
        acc = "cuda" if torch.cuda.is_available() else "cpu"
    if acc in CPU_ACCELERATORS:
        return "bf16-mixed" if cpu_has_native_bf16() else "32-true"
    if acc in GPU_ACCELERATORS:
        if not torch.cuda.is_available():
            return "32-true"  # Lightning reports the missing GPU with its own message
        return "bf16-mixed" if torch.cuda.is_bf16_supported() else "16-mixed"
    return "32-true"


def set_threads(threads: int | None, option: str = "threads") -> int:
    """Set torch's intra-op threads (``None``: keep torch's default, one per core); returns
    the number in use. ``option`` names the setting in the error for a bad value (the
    ``ConfigError``'s key: a command's ``config_scope`` places it, ``compute.threads``)."""
    if threads is not None:
        if int(threads) < 1:
            raise ConfigError(f"{option}={threads} must be >= 1 or null (one per core)", option)
        torch.set_num_threads(int(threads))
    return torch.get_num_threads()
