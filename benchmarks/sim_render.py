"""Simulator throughput per scenario at the default raw resolution, on one core.

    python benchmarks/sim_render.py [--frames 300] [--sequences 4]

Prints, per scenario, frames/s of rendering alone (the camera images of an expert drive) and of
the whole generation of a sequence (drive + render + JPEG + frames.csv), with one OpenCV
thread and one process; the goal (closed-loop issue) is at least 100 frames/s.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300, help="frames per sequence")
    ap.add_argument("--sequences", type=int, default=4, help="sequences per scenario")
    args = ap.parse_args()

    import cv2

    cv2.setNumThreads(1)
    from steerlab.sim import SimConfig
    from steerlab.sim.generate import simulate_sequence, write_simulated_sequence
    from steerlab.sim.scenario import SCENARIO_CHOICES

    print(
        f"machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, OpenCV {cv2.__version__}, 1 OpenCV thread"
    )
    cfg0 = SimConfig()
    print(
        f"raw resolution {cfg0.width}x{cfg0.height}, {args.sequences} sequences x "
        f"{args.frames} frames per scenario\n"
    )
    print(f"{'scenario':10s} {'render fps':>11s} {'generate fps':>13s} {'ratio to goal':>14s}")
    for name in SCENARIO_CHOICES:
        cfg = SimConfig(scenario=name, frames_per_sequence=args.frames)
        render_s = 0.0
        n = 0
        for seed in range(args.sequences):
            world, _, poses = simulate_sequence(cfg, seed)
            renderer = world.renderer
            renderer.render(poses[0])  # lookup tables built once per road
            t = time.perf_counter()
            for pose in poses:
                renderer.render(pose)
            render_s += time.perf_counter() - t
            n += len(poses)
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            for seed in range(args.sequences):
                write_simulated_sequence(cfg, seed, Path(tmp) / f"seq_{seed}")
            gen_s = time.perf_counter() - t
        gen_fps = n / gen_s
        print(f"{name:10s} {n / render_s:11.0f} {gen_fps:13.0f} {gen_fps / 100:13.1f}x")


if __name__ == "__main__":
    main()
