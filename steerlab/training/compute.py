"""How a run uses the hardware: numeric precision, memory format, CPU threads, the allocator.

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

``keep_freed_memory`` (``compute.keep_freed_memory``, on by default): glibc's allocator serves
every block above its mmap threshold (128 KiB, rising with use to at most 32 MiB) with a fresh
``mmap`` and gives it back on ``free``, and trims the heap top past 128 KiB, so the activations
of each training step (tens of MB) are mapped, faulted in page by page and unmapped again:
about 13,000 minor page faults a step on the default network (measured with ``/usr/bin/time``,
120 against 20 steps). Raising the mmap threshold to its 32 MiB ceiling and the trim threshold
out of reach (``mallopt``, what ``MALLOC_MMAP_THRESHOLD_`` / ``MALLOC_TRIM_THRESHOLD_`` set)
keeps the freed memory in the process for the next step: about 16 faults a step.
Numbers do not change. Other C libraries (musl, macOS) are left as they are.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging

import torch

from steerlab.errors import ConfigError

log = logging.getLogger("steerlab.train")

AUTO = "auto"
#: glibc's ``mallopt`` parameters (malloc.h) and the values ``keep_freed_memory`` sets
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD_MAX = 32 * 1024 * 1024  # glibc's ceiling on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX)
TRIM_THRESHOLD_OFF = 2**31 - 1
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


def keep_freed_memory(enabled: bool = True) -> bool:
    """Tell glibc's allocator to keep freed memory for reuse instead of unmapping and trimming
    it after every step (see the module docstring); returns whether the settings took (False
    off glibc or when ``enabled`` is False)."""
    if not enabled:
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else None
        mallopt = libc.mallopt if libc is not None else None
    except (OSError, AttributeError):
        mallopt = None
    if mallopt is None:
        return False
    ok = mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_MAX) == 1
    ok = mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_OFF) == 1 and ok
    if not ok:
        log.warning("compute.keep_freed_memory: this C library refused mallopt; left as it is")
    return ok
