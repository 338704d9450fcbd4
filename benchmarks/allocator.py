"""Page faults and speed of the training loop with glibc's allocator left as it is and with
``compute.keep_freed_memory`` (steerlab/training/compute.py), on the default data set.

    python benchmarks/allocator.py [--short 20] [--long 120] [--rounds 2]

Each variant trains the README's first command's network for ``--short`` and ``--long`` steps
(``trainer.limit_train_batches``; no test, no logger, the default data already generated and
cached by an earlier run under ``$STEERLAB_ROOT``), in its own process; the difference between
the two runs is the steady state of the loop: minor page faults per step (``ru_minflt`` of the
child, from ``os.wait4``), kernel and user CPU seconds per step, and labelled frames per second
of wall time. The variants are interleaved round by round, so a slow phase of a shared machine
hits both.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from statistics import median

FRAMES_PER_STEP = 4 * 16  # data.batch_size clips x data.seq_len frames (the defaults)


def run(steps: int, keep: bool, folder: str) -> tuple[float, float, float, int]:
    """(wall s, user s, sys s, minor faults) of one training process of ``steps`` steps."""
    cmd = [
        sys.executable, "-m", "steerlab.train", "logger=none", "test=false", "log_model=false",
        "trainer.max_epochs=1", f"+trainer.limit_train_batches={steps}",
        "+trainer.limit_val_batches=1", f"compute.keep_freed_memory={str(keep).lower()}",
        f"hydra.run.dir={folder}/{steps}-{keep}-{time.monotonic_ns()}",
    ]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {os.waitstatus_to_exitcode(status)}")
    return wall, usage.ru_utime, usage.ru_stime, usage.ru_minflt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--short", type=int, default=20)
    ap.add_argument("--long", type=int, default=120)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    steps = args.long - args.short
    found: dict[bool, list[tuple[float, ...]]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.rounds):
            for keep in (False, True):
                a, b = run(args.short, keep, folder), run(args.long, keep, folder)
                found[keep].append(tuple((y - x) / steps for x, y in zip(a, b, strict=True)))
    print(f"per training step (the {args.long}- minus the {args.short}-step run), "
          f"median of {args.rounds} rounds:")  # fmt: skip
    for keep, rows in found.items():
        wall, user, sys_s, faults = (median(r[i] for r in rows) for i in range(4))
        print(
            f"  keep_freed_memory={str(keep).lower():5s}: {faults:8.0f} minor faults, "
            f"user {user * 1e3:6.1f} ms, sys {sys_s * 1e3:6.1f} ms, "
            f"{FRAMES_PER_STEP / wall:6.1f} labelled frames/s of wall time"
        )


if __name__ == "__main__":
    main()
