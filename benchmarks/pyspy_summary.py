"""Where a run's time goes, from a py-spy ``--format raw`` profile (collapsed stacks).

    python benchmarks/pyspy_summary.py PROFILE.txt [--top 20]

Prints the share of samples per phase of a steerlab training run (data preparation, the
training step's forward / backward / optimiser, validation and test, logging) and the
functions with the most samples of their own.
"""

from __future__ import annotations

import argparse
import re
from collections import Counter

#: (phase, a pattern for the frames that mark it). A sample belongs to the phase of the frame
#: nearest its leaf that matches one (the optimiser step calls the training step's closure, so
#: the innermost phase is the one doing the work).
PHASES = (
    ("data: simulator", r"steerlab/sim/|generate_dataset"),
    ("data: cache build", r"build_cache|crop_resize_bgr|read_checked_image|prepare_data"),
    ("train: backward", r"_engine_run_backward"),
    (
        "train: optimiser (Adam, clipping)",
        r"_single_tensor_adam|_multi_tensor_adam|_fused_adam|clip_grad",
    ),
    ("train: forward + loss", r"training_step"),
    ("validation + test", r"validation_step|test_step|_EvaluationLoop"),
    ("data loader", r"_next_data|__getitem__|collate"),
    ("artifacts + MLflow", r"_write_artifacts|mlflow|log_hyperparams"),
    ("imports + start-up", r"_find_and_load"),
)
COMPILED = [(phase, re.compile(pattern)) for phase, pattern in PHASES]


def phase_of(frames: list[str]) -> str:
    for frame in reversed(frames):
        for phase, pattern in COMPILED:
            if pattern.search(frame):
                return phase
    return "other (Lightning loop, threads waiting, ...)"


def summarise(path: str, top: int) -> None:
    phases: Counter[str] = Counter()
    own: Counter[str] = Counter()
    total = 0
    with open(path, encoding="utf-8") as f:
        lines = f.read().splitlines()
    for line in lines:
        if " " not in line:
            continue
        stack, count = line.rsplit(" ", 1)
        n = int(count)
        total += n
        frames = stack.split(";")
        own[re.sub(r":\d+\)$", ")", frames[-1])] += n
        phases[phase_of(frames)] += n
    print(f"{total} samples")
    print(f"{'phase':48s} share")
    for phase, n in phases.most_common():
        print(f"  {phase:46s} {n / total:6.1%}")
    print(f"functions with the most samples of their own (top {top}):")
    for name, n in own.most_common(top):
        print(f"  {n / total:6.1%}  {name[:110]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("profile")
    ap.add_argument("--top", type=int, default=20)
    args = ap.parse_args()
    summarise(args.profile, args.top)


if __name__ == "__main__":
    main()
