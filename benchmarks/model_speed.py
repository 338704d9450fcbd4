"""Model throughput and latency, as ratios measured side by side in one process.

    python benchmarks/model_speed.py [--repeats 5] [--steps 5] [--threads N]

1. Training throughput (labelled frames/s; forward + backward + Adam step; default model,
   seq_len 16, 4 clips per batch, fusion none and conv3): steerlab's clip training (every frame
   encoded once, the loss at every step of the clip) vs a naive sliding-window trainer that
   encodes a whole 16-frame window for each labelled frame (the same 64 frames encoded per step,
   4 of them labelled). Goal >= 8x.
2. The LSTM's overhead: steerlab's CNN-LSTM clip training vs the same CNN alone predicting each
   frame from itself (a linear head on the features, 64 frames per step). Goal >= 0.8.
3. Deployment latency per frame (batch 1): the streaming step (LSTM state carried) vs
   recomputing a 16-frame window every frame. Goal >= 8x; p50 and p99 reported.

Every figure is the median over ``--repeats`` timed blocks (each ``--steps`` steps, after warm-up).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import torch
from torch import nn

from steerlab.losses import build_loss
from steerlab.models import SteeringNet

SEQ_LEN = 16
CLIPS = 4
H, W = 66, 200
DEVICE = torch.device("cpu")


def _sync() -> None:
    if DEVICE.type == "cuda":
        torch.cuda.synchronize()


def machine() -> str:
    gpu = f", {torch.cuda.get_device_name(DEVICE)}" if DEVICE.type == "cuda" else ""
    return (
        f"{os.cpu_count()} cores ({platform.machine()}), torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads, Python {platform.python_version()}, "
        f"device {DEVICE}{gpu}"
    )


def _median_rate(step, items_per_step: int, repeats: int, steps: int) -> float:
    for _ in range(2):  # warm-up (allocator, kernels)
        step()
    rates = []
    for _ in range(repeats):
        _sync()
        t = time.perf_counter()
        for _ in range(steps):
            step()
        _sync()
        rates.append(items_per_step * steps / (time.perf_counter() - t))
    return statistics.median(rates)


def _batch(fusion: str, n_clips: int, t: int):
    g = torch.Generator().manual_seed(0)
    frames = torch.randint(0, 256, (n_clips, t, 3, H, W), dtype=torch.uint8, generator=g)
    maps = torch.rand(n_clips, 2, H, W, generator=g) if fusion != "none" else None
    target = torch.randn(n_clips, t, generator=g) * 10
    maps = maps.to(DEVICE) if maps is not None else None
    return frames.to(DEVICE), maps, target.to(DEVICE)


def _training_rate(model: nn.Module, fusion: str, last_only: bool, repeats: int, steps: int):
    """Labelled frames/s of Adam steps on one (4, 16) batch; ``last_only``: the loss on the last
    frame of each window only (the sliding-window trainer), else on every frame."""
    torch.manual_seed(0)
    model = model.to(DEVICE).train()
    opt = torch.optim.Adam(model.parameters(), lr=3e-4)
    loss_fn = build_loss("steeringloss2")
    frames, maps, target = _batch(fusion, CLIPS, SEQ_LEN)
    if last_only:
        target = target[:, -1]

    def step():
        opt.zero_grad(set_to_none=True)
        pred = model(frames, maps)
        loss = loss_fn(pred[:, -1] if last_only else pred, target)
        loss.backward()
        opt.step()

    return _median_rate(step, target.numel(), repeats, steps)


class _SingleFrame(nn.Module):
    """The same encoder with a linear head: one prediction per frame, no temporal model."""

    def __init__(self, fusion: str):
        super().__init__()
        self.net = SteeringNet(fusion=fusion)
        self.head = nn.Linear(self.net.encoder.feature_dim, 1)

    def forward(self, frames, maps):
        b, t = frames.shape[:2]
        feats = self.net.encode(frames.flatten(0, 1), maps)
        return self.head(feats).view(b, t) * 10.0


def clip_training(fusion: str, repeats: int, steps: int) -> float:
    """steerlab: (4, 16) clips, each frame encoded once, the loss at all 64 steps."""
    torch.manual_seed(0)
    return _training_rate(SteeringNet(fusion=fusion), fusion, False, repeats, steps)


def sliding_window_training(fusion: str, repeats: int, steps: int) -> float:
    """Naive: 4 windows of 16 frames, each encoded for its own label (the last frame)."""
    torch.manual_seed(0)
    return _training_rate(SteeringNet(fusion=fusion), fusion, True, repeats, steps)


def single_frame_training(fusion: str, repeats: int, steps: int) -> float:
    """The CNN alone: 64 frames, each predicted from itself."""
    torch.manual_seed(0)
    return _training_rate(_SingleFrame(fusion), fusion, False, repeats, steps)


def _latencies(fn, n: int) -> list[float]:
    for _ in range(5):
        fn()
    out = []
    for _ in range(n):
        _sync()
        t = time.perf_counter()
        fn()
        _sync()
        out.append(time.perf_counter() - t)
    return out


def deployment_latency(fusion: str, frames_n: int) -> tuple[list[float], list[float]]:
    torch.manual_seed(0)
    net = SteeringNet(fusion=fusion).to(DEVICE).eval()
    frame, maps, _ = _batch(fusion, 1, 1)
    frame = frame[:, 0]
    window, _, _ = _batch(fusion, 1, SEQ_LEN)
    state = [None]

    def streaming():
        with torch.inference_mode():
            _, state[0] = net.step(frame, maps, state[0])

    def recompute():
        with torch.inference_mode():
            net(window, maps)[:, -1]

    return _latencies(streaming, frames_n), _latencies(recompute, frames_n)


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--latency-frames", type=int, default=200)
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    ap.add_argument("--device", default="cpu", help="cpu | cuda")
    args = ap.parse_args()
    global DEVICE
    DEVICE = torch.device(args.device)
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"machine: {machine()}")
    print(
        f"batch: {CLIPS} clips x {SEQ_LEN} frames of 3x{H}x{W}; median of {args.repeats} blocks\n"
    )
    for fusion in ("none", "conv3"):
        clip = clip_training(fusion, args.repeats, args.steps)
        naive = sliding_window_training(fusion, args.repeats, args.steps)
        single = single_frame_training(fusion, args.repeats, args.steps)
        print(f"[fusion={fusion}] training, labelled frames/s:")
        print(
            f"  1. clip training {clip:8.1f}  vs sliding window {naive:7.1f}  "
            f"ratio {clip / naive:5.1f}x (goal >= 8x)"
        )
        print(
            f"  2. CNN-LSTM      {clip:8.1f}  vs single-frame CNN {single:6.1f}  "
            f"ratio {clip / single:5.2f} (goal >= 0.8)"
        )
        stream, recompute = deployment_latency(fusion, args.latency_frames)
        p50s, p99s = _pct(stream, 0.5) * 1e3, _pct(stream, 0.99) * 1e3
        p50r, p99r = _pct(recompute, 0.5) * 1e3, _pct(recompute, 0.99) * 1e3
        print(
            f"  3. per-frame latency: streaming p50 {p50s:.2f} ms p99 {p99s:.2f} ms vs "
            f"16-frame recompute p50 {p50r:.2f} ms p99 {p99r:.2f} ms; "
            f"ratio {p50r / p50s:5.1f}x (goal >= 8x)\n"
        )


if __name__ == "__main__":
    main()
