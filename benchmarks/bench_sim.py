"""Frame rate of the steerlab.sim renderer on ONE CPU core, at the raw resolution.

    python benchmarks/bench_sim.py [--frames 300] [--seeds 4] [--width 320 --height 160]

Prints machine info, then for several episodes (each its own road, rig and look):
``render`` = ``Renderer.render`` alone; ``pipeline`` = expert + vehicle step + render + JPEG
encoding, i.e. what data generation does per frame. Also times the per-episode set-up.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from steerlab.sim import ExpertDriver, SimConfig, SimWorld, sequence_seed  # noqa: E402
from steerlab.sim.appearance import ground_texture  # noqa: E402


def machine_info() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{cpu}; {os.cpu_count()} logical CPUs; Python {platform.python_version()}; "
        f"numpy {np.__version__}; opencv {cv2.__version__}; {platform.platform()}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=160)
    args = ap.parse_args()

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)
    cfg = SimConfig(width=args.width, height=args.height, frames_per_sequence=args.frames)
    print(machine_info())
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "?"
    print(
        f"one core (affinity {cores}), cv2 threads {cv2.getNumThreads()}, "
        f"raw {cfg.width}x{cfg.height}, {args.frames} frames/episode"
    )
    t = time.perf_counter()
    ground_texture()
    print(f"shared textures (once per process): {time.perf_counter() - t:.2f} s")

    render_fps, pipe_fps = [], []
    for i in range(args.seeds):
        t = time.perf_counter()
        world = SimWorld(cfg, sequence_seed(0, "train", i))
        _ = world.renderer
        setup = time.perf_counter() - t
        driver = ExpertDriver(world.driver_rng, world.model, cfg.dt_s)
        poses = []
        t = time.perf_counter()
        for _ in range(args.frames):
            st = world.state
            poses.append(st.pose)
            _, applied, _, _ = driver.act(world.expert_steering(), st.speed_mps)
            img = world.observe()
            ok, _buf = cv2.imencode(".jpg", img[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
            world.step(applied)
        pipe = args.frames / (time.perf_counter() - t)
        t = time.perf_counter()
        for pose in poses:
            world.renderer.render(pose)
        rend = args.frames / (time.perf_counter() - t)
        render_fps.append(rend)
        pipe_fps.append(pipe)
        rig = world.rig
        print(
            f"episode {i}: set-up {setup:.2f} s | render {rend:6.1f} frames/s | pipeline "
            f"{pipe:6.1f} frames/s | hfov {rig.hfov_deg:.1f} deg, ground rows "
            f"{world.renderer._layers.r1 - world.renderer._layers.r0}"
        )
    print(
        f"render: {np.mean(render_fps):.1f} frames/s (min {np.min(render_fps):.1f}); "
        f"pipeline incl. JPEG: {np.mean(pipe_fps):.1f} frames/s, on one core at "
        f"{cfg.width}x{cfg.height}"
    )


if __name__ == "__main__":
    main()
