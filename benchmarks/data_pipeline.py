"""The data pipeline: cache vs per-sample decoding, loader vs training, and cost growth.

    python benchmarks/data_pipeline.py [--work DIR] [--skip-growth]

3. Frames/s the DataModule's training loader delivers from its cache (default settings:
   ``data.num_workers: 0``, 4 clips x 16 frames; also with 1 worker process) vs decoding,
   cropping and resizing 1280x720 JPEGs per sample (what a trainer without a cache does); and
   the loader's rate vs the training step's consumption (goal: >= 5x, the loader never limits
   training).
7. Cost growth: cache build time and one training epoch (forward + backward + Adam over every
   clip; the median of 3 epochs) at 1x, 2x and 4x the data set size; time per frame should stay
   flat (linear cost).

Data: simulator sequences rendered at 1280x720 (like a dashcam) into ``--work`` (default: a
temporary folder), read back through the folder reader as any user's recordings would be.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from steerlab.data.datamodule import SteeringDataModule
from steerlab.data.dataset_sources import FolderSource
from steerlab.models import SteeringNet
from steerlab.sim import SimConfig, generate_dataset
from steerlab.training.losses import build_loss

CROP = {"top": 252, "bottom": 576, "left": 0, "right": 1280}  # the sim crop scaled to 720p


def make_data(root: Path, n_train: int, frames: int = 80) -> Path:
    if not (root / "dataset.yaml").is_file():
        cfg = SimConfig(
            n_train=n_train,
            n_val=1,
            n_test=1,
            frames_per_sequence=frames,
            width=1280,
            height=720,
            workers=2,
            jpeg_quality=90,
        )
        generate_dataset(cfg, root, progress=False)
    return root


def datamodule(root: Path, cache: Path, num_workers: int = 0) -> SteeringDataModule:
    return SteeringDataModule(
        FolderSource(root, crop=CROP), cache, progress=False, batch_size=4, num_workers=num_workers
    )


def loader_rate(dm: SteeringDataModule, batches: int = 60) -> float:
    it = iter(dm.train_dataloader())
    next(it)  # worker start-up
    t = time.perf_counter()
    n = 0
    for _ in range(batches):
        try:
            b = next(it)
        except StopIteration:
            it = iter(dm.train_dataloader())
            b = next(it)
        n += b["frames"].shape[0] * b["frames"].shape[1]
    return n / (time.perf_counter() - t)


def decode_rate(dm: SteeringDataModule, clips: int = 20, seq_len: int = 16) -> float:
    """Per sample: read, crop, resize every frame of a clip from its JPEG (one process)."""
    seqs = dm.source.scan().splits["train"]
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    n = 0
    for _ in range(clips):
        seq = seqs[int(rng.integers(len(seqs)))]
        start = int(rng.integers(len(seq) - seq_len))
        for p in seq.image_paths[start : start + seq_len]:
            img = cv2.imread(str(p))
            img = img[CROP["top"] : CROP["bottom"], CROP["left"] : CROP["right"]]
            img = cv2.resize(img, (200, 66), interpolation=cv2.INTER_AREA)
            np.ascontiguousarray(img[..., ::-1].transpose(2, 0, 1))
            n += 1
    return n / (time.perf_counter() - t)


def training_rate() -> float:
    """Labelled frames/s the default training step consumes (``model_speed``'s clip training)."""
    from model_speed import clip_training  # benchmarks/ is on sys.path when run as a script

    return clip_training("none", repeats=3, steps=4)


def epoch_time(dm: SteeringDataModule) -> tuple[float, int]:
    """One epoch of the default training step (``model_speed``'s steerlab engine)."""
    from model_speed import steerlab_engine

    eng = steerlab_engine()
    torch.manual_seed(0)
    net, opt, forward = eng.prepare(SteeringNet())
    loss_fn = build_loss("steeringloss2")
    t = time.perf_counter()
    n = 0
    for b in dm.train_dataloader():
        opt.zero_grad(set_to_none=True)
        with eng.autocast():
            pred = forward(b["frames"])
        loss_fn(pred, b["target"]).backward()
        opt.step()
        n += b["target"].numel()
    return time.perf_counter() - t, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=None, help="keep the data here (reused)")
    ap.add_argument("--skip-growth", action="store_true")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="steerlab_bench_"))
    print(
        f"machine: {torch.get_num_threads()} torch threads, torch {torch.__version__}, "
        f"OpenCV {cv2.__version__}; data in {work}\n"
    )

    root = make_data(work / "data_x1", 8)
    dm = datamodule(root, work / "cache")
    dm.prepare_data()
    dm.setup("fit")
    dm1 = datamodule(root, work / "cache", num_workers=1)
    dm1.setup("fit")
    rates = {"in process": [], "1 worker": []}
    for _ in range(3):  # alternate: a slow phase of the machine hits both
        rates["in process"].append(loader_rate(dm))
        rates["1 worker"].append(loader_rate(dm1))
    cached, worker = (statistics.median(r) for r in rates.values())
    decoded = decode_rate(dm)
    train = training_rate()
    print("3. data, frames/s (1280x720 JPEG -> 200x66):")
    print(
        f"   loader from the cache {cached:8.0f}  vs decode+crop+resize per sample "
        f"{decoded:6.0f}  ratio {cached / decoded:6.1f}x"
    )
    print(
        f"   loader {cached:8.0f}  vs training consumption {train:6.0f}  "
        f"ratio {cached / train:6.1f}x (goal >= 5x)"
    )
    print(
        f"   (the same loader through 1 worker process: {worker:8.0f}; the batches cross "
        f"processes through shared memory)\n"
    )
    if args.skip_growth:
        return
    print("7. cost growth (1x = 8 train sequences x 80 frames at 1280x720):")
    print(
        f"   {'size':>4s} {'frames':>7s} {'cache build s':>14s} {'ms/frame':>9s} "
        f"{'epoch s':>8s} {'ms/frame':>9s}"
    )
    for k in (1, 2, 4):
        data = make_data(work / f"data_x{k}", 8 * k)
        shutil.rmtree(work / f"cache_x{k}", ignore_errors=True)  # time a cold build
        dm = datamodule(data, work / f"cache_x{k}")
        t = time.perf_counter()
        dm.prepare_data()
        build = time.perf_counter() - t
        dm.setup("fit")
        total = len(dm.cache.frames)
        runs = [epoch_time(dm) for _ in range(3)]  # median of 3 epochs (the first warms up)
        ep, n = sorted(runs)[1]
        print(
            f"   {k:3d}x {total:7d} {build:14.1f} {1e3 * build / total:9.2f} "
            f"{ep:8.1f} {1e3 * ep / n:9.2f}"
        )


if __name__ == "__main__":
    main()
