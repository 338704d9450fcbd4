"""``python -m steerlab.predict`` throughput on a 1280x720 dashcam-like video.

Results: benchmarks/README.md.

Renders a simulator drive at 1280x720 (the simulator's recommended crop for that size), writes it
as an MP4 with its calibration, saves default-architecture checkpoints (PilotNet + LSTM 256,
fusion none and conv3; random weights: the speed does not depend on them), and runs the real
command on it with and without the overlay video, printing the command's own throughput line.

    python benchmarks/predict_speed.py [--frames 300] [--repeats 2]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import torch

from steerlab.data.calibration import write_calibration
from steerlab.evaluation.closed_loop import drive_seed, drive_world
from steerlab.models import SteeringNet
from steerlab.runs.checkpoints import save_steering_checkpoint
from steerlab.sim import SimConfig, recommended_crop

W, H = 1280, 720
LINE = re.compile(r"predict: .* frames/s")


def write_recording(folder: Path, frames: int) -> tuple[Path, Path]:
    world = drive_world(SimConfig(width=W, height=H), drive_seed(0, "rural", 1), 2000.0)
    video = folder / "dashcam.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10, (W, H))
    for _ in range(frames):
        writer.write(world.observe()[..., ::-1].copy())
        world.step(world.expert_steering())
    writer.release()
    write_calibration(folder / "camera.yaml", world.rig.intrinsics)
    return video, folder / "camera.yaml"


def write_checkpoint(path: Path, fusion: str) -> Path:
    torch.manual_seed(0)
    crop = recommended_crop(SimConfig(width=W, height=H))
    preprocess = {
        "crop": crop,
        "height": 66,
        "width": 200,
        "interpolation": "area",
        "raw_size": [W, H],  # trained on frames of the recording's size: the crop is for them
    }
    return save_steering_checkpoint(
        SteeringNet(fusion=fusion), {"fusion": fusion}, preprocess, path
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        video, calibration = write_recording(folder, args.frames)
        env = {**os.environ, "STEERLAB_ROOT": str(folder)}
        for fusion in ("none", "conv3"):
            ckpt = write_checkpoint(folder / f"{fusion}.ckpt", fusion)
            for overlay in ("true", "false"):
                for _ in range(args.repeats):
                    cmd = [
                        sys.executable,
                        "-m",
                        "steerlab.predict",
                        f"ckpt={ckpt}",
                        f"source={video}",
                        f"calibration={calibration}",
                        f"overlay={overlay}",
                    ]
                    run = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
                    found = LINE.search(run.stdout + run.stderr)
                    print(f"fusion={fusion} overlay={overlay}: {found.group(0) if found else '?'}")


if __name__ == "__main__":
    main()
