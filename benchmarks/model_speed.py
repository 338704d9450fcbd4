"""Model throughput and latency, as ratios measured side by side in one process.

    python benchmarks/model_speed.py [--repeats 7] [--steps 5] [--threads N] [--device cuda]
                                     [--only 1,2,5,8]

Every training figure runs the network the way ``python -m steerlab.train`` does by default
(the ``steerlab`` engine: channels_last, ``trainer.precision: auto`` resolved on this machine,
fused Adam) unless it says otherwise; both sides of a ratio use the same engine.

1. Training throughput (labelled frames/s; forward + backward + Adam step; default model,
   seq_len 16, 4 clips per batch, fusion none and conv3): steerlab's clip training (every frame
   encoded once, the loss at every step of the clip) vs a naive sliding-window trainer that
   encodes a whole 16-frame window for each labelled frame (the same 64 frames encoded per step,
   4 of them labelled). Goal >= 8x.
2. The LSTM's overhead: steerlab's CNN-LSTM clip training vs the same CNN alone predicting each
   frame from itself (a linear head on the features, 64 frames per step). Goal >= 0.8.
5. Deployment latency per frame (batch 1, float32, channels_last): the streaming step (LSTM
   state carried, one ``torch.lstm_cell``) vs recomputing a 16-frame window every frame. Goal
   >= 8x; p50 and p99 reported. Also the streaming step through ``nn.LSTM`` (before issue 6).
   Each is timed in blocks of 50 back-to-back calls, the blocks alternating.
8. The speed options, clip training, fusion none: PyTorch's defaults (float32, NCHW, Adam's
   per-tensor loop; steerlab before issue 6) vs each option alone and together, and
   ``torch.compile`` (its compile time reported) and the thread count.

Every rate is the median over ``--repeats`` rounds; in each round every variant of a figure
times one block of ``--steps`` steps, so a slow phase of a shared machine hits all variants.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import torch
from torch import Tensor, nn

from steerlab.models import SteeringNet
from steerlab.training.compute import resolve_precision
from steerlab.training.losses import build_loss

SEQ_LEN = 16
CLIPS = 4
H, W = 66, 200
DEVICE = torch.device("cpu")
AUTOCAST_DTYPES = {"bf16-mixed": torch.bfloat16, "16-mixed": torch.float16}


@dataclass(frozen=True)
class Engine:
    """How a benchmark runs the network."""

    channels_last: bool = False
    autocast_dtype: torch.dtype | None = None
    fused_adam: bool = False
    compile: bool = False
    float32_lstm: bool = True  # False: the LSTM under autocast too (not what steerlab does)

    def prepare(self, model: nn.Module):
        """``(model, Adam, forward)`` set up this way: on DEVICE, training mode, the memory
        format, the Adam kind, and ``forward`` compiled if asked."""
        model = model.to(DEVICE).train()
        if self.channels_last:
            model = model.to(memory_format=torch.channels_last)
        opt = torch.optim.Adam(model.parameters(), lr=3e-4, fused=self.fused_adam or None)
        return model, opt, torch.compile(model) if self.compile else model

    def autocast(self):
        if self.autocast_dtype is None:
            return contextlib.nullcontext()
        return torch.autocast(DEVICE.type, dtype=self.autocast_dtype)

    def describe(self) -> str:
        parts = ["channels_last" if self.channels_last else "NCHW"]
        dtype = str(self.autocast_dtype).replace("torch.", "")
        parts.append(f"{dtype} autocast" if self.autocast_dtype else "float32")
        parts.append("fused Adam" if self.fused_adam else "Adam loop")
        if self.compile:
            parts.append("torch.compile")
        return ", ".join(parts)


PYTORCH_DEFAULTS = Engine()


def steerlab_engine() -> Engine:
    """What ``python -m steerlab.train`` uses on this device by default."""
    precision = resolve_precision("auto", DEVICE.type)
    return Engine(
        channels_last=True, autocast_dtype=AUTOCAST_DTYPES.get(precision), fused_adam=True
    )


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


def interleaved_rates(
    steps: dict[str, Callable[[], None]], items_per_step: int, repeats: int, n: int
) -> dict[str, float]:
    """Median items/s of each step function; each round times one block of every function."""
    for step in steps.values():  # warm-up (allocator, kernels, oneDNN primitives)
        for _ in range(2):
            step()
    rates: dict[str, list[float]] = {name: [] for name in steps}
    for _ in range(repeats):
        for name, step in steps.items():
            _sync()
            t = time.perf_counter()
            for _ in range(n):
                step()
            _sync()
            rates[name].append(items_per_step * n / (time.perf_counter() - t))
    return {name: statistics.median(r) for name, r in rates.items()}


def _batch(fusion: str, n_clips: int, t: int):
    g = torch.Generator().manual_seed(0)
    frames = torch.randint(0, 256, (n_clips, t, 3, H, W), dtype=torch.uint8, generator=g)
    maps = torch.rand(n_clips, 2, H, W, generator=g) if fusion != "none" else None
    target = torch.randn(n_clips, t, generator=g) * 10
    maps = maps.to(DEVICE) if maps is not None else None
    return frames.to(DEVICE), maps, target.to(DEVICE)


class _MixedLSTMNet(SteeringNet):
    """SteeringNet with its LSTM under autocast too (steerlab keeps it in float32)."""

    def temporal(self, features: Tensor, state=None):
        out, state = self.lstm(features, state)
        return self.head(out).squeeze(-1) * self.output_scale_deg, state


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


def _model(kind: str, fusion: str, engine: Engine) -> nn.Module:
    torch.manual_seed(0)
    if kind == "single":
        return _SingleFrame(fusion)
    cls = SteeringNet if engine.float32_lstm else _MixedLSTMNet
    return cls(fusion=fusion)


def training_step(kind: str, fusion: str, engine: Engine) -> tuple[Callable[[], None], int]:
    """One Adam step on a (4, 16) batch, and the labelled frames it trains on.

    ``kind``: ``clip`` (steerlab: loss at every step of the clip), ``window`` (the
    sliding-window trainer: each clip is one window, the loss on its last frame only) or
    ``single`` (the CNN alone, every frame predicted from itself).
    """
    _, opt, forward = engine.prepare(_model(kind, fusion, engine))
    loss_fn = build_loss("steeringloss2")
    frames, maps, target = _batch(fusion, CLIPS, SEQ_LEN)
    last_only = kind == "window"
    if last_only:
        target = target[:, -1]

    def step() -> None:
        opt.zero_grad(set_to_none=True)
        with engine.autocast():
            pred = forward(frames, maps)
        loss = loss_fn((pred[:, -1] if last_only else pred).float(), target)
        loss.backward()
        opt.step()

    return step, target.numel()


def training_rates(
    variants: dict[str, tuple[str, str, Engine]], repeats: int, steps: int
) -> dict[str, float]:
    """Labelled frames/s of each ``name: (kind, fusion, engine)``, measured interleaved."""
    fns, labels = {}, {}
    for name, (kind, fusion, engine) in variants.items():
        fns[name], labels[name] = training_step(kind, fusion, engine)
    steps_per_s = interleaved_rates(fns, 1, repeats, steps)
    return {name: rate * labels[name] for name, rate in steps_per_s.items()}


def clip_training(fusion: str, repeats: int, steps: int, engine: Engine | None = None) -> float:
    """steerlab's clip training rate (labelled frames/s) with ``engine`` (default: steerlab's)."""
    engine = engine or steerlab_engine()
    return training_rates({"clip": ("clip", fusion, engine)}, repeats, steps)["clip"]


def _latencies(fns: dict[str, Callable[[], None]], n: int, block: int = 50) -> dict[str, list]:
    """Per-call seconds of each function: blocks of ``block`` back-to-back calls (a deployed
    loop runs one of them every frame), the functions' blocks alternating."""
    for fn in fns.values():
        for _ in range(10):
            fn()
    out: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(max(1, n // block)):
        for name, fn in fns.items():
            for _ in range(block):
                _sync()
                t = time.perf_counter()
                fn()
                _sync()
                out[name].append(time.perf_counter() - t)
    return out


def deployment_latency(fusion: str, frames_n: int) -> dict[str, list[float]]:
    torch.manual_seed(0)
    net = SteeringNet(fusion=fusion).to(DEVICE).eval().to(memory_format=torch.channels_last)
    frame, maps, _ = _batch(fusion, 1, 1)
    frame = frame[:, 0]
    window, _, _ = _batch(fusion, 1, SEQ_LEN)
    state = {"step": None, "lstm": None}

    def streaming():
        with torch.inference_mode():
            _, state["step"] = net.step(frame, maps, state["step"])

    def streaming_nn_lstm():  # the one-step nn.LSTM call steerlab used before issue 6
        with torch.inference_mode():
            feats = net.encode(frame, maps).unsqueeze(1)
            _, state["lstm"] = net.temporal(feats, state["lstm"])

    def recompute():
        with torch.inference_mode():
            net(window, maps)[:, -1]

    return _latencies(
        {"streaming": streaming, "nn_lstm": streaming_nn_lstm, "recompute": recompute}, frames_n
    )


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def figures_1_2(fusion: str, repeats: int, steps: int) -> None:
    eng = steerlab_engine()
    r = training_rates(
        {
            "clip": ("clip", fusion, eng),
            "window": ("window", fusion, eng),
            "single": ("single", fusion, eng),
        },
        repeats,
        steps,
    )
    print(f"[fusion={fusion}] training, labelled frames/s ({eng.describe()}):")
    print(
        f"  1. clip training {r['clip']:8.1f}  vs sliding window {r['window']:7.1f}  "
        f"ratio {r['clip'] / r['window']:5.1f}x (goal >= 8x)"
    )
    print(
        f"  2. CNN-LSTM      {r['clip']:8.1f}  vs single-frame CNN {r['single']:6.1f}  "
        f"ratio {r['clip'] / r['single']:5.2f} (goal >= 0.8)"
    )


def figure_5(fusion: str, frames_n: int) -> None:
    lat = deployment_latency(fusion, frames_n)
    p = {k: (_pct(v, 0.5) * 1e3, _pct(v, 0.99) * 1e3) for k, v in lat.items()}
    s, r, old = p["streaming"], p["recompute"], p["nn_lstm"]
    print(f"[fusion={fusion}] 5. per-frame latency, batch 1, float32, channels_last:")
    print(
        f"  streaming step p50 {s[0]:.2f} ms p99 {s[1]:.2f} ms vs 16-frame recompute "
        f"p50 {r[0]:.2f} ms p99 {r[1]:.2f} ms; ratio {r[0] / s[0]:5.1f}x (goal >= 8x)"
    )
    print(
        f"  (the step through nn.LSTM, before issue 6: p50 {old[0]:.2f} ms p99 {old[1]:.2f} ms,"
        f" ratio {r[0] / old[0]:4.1f}x)"
    )


def figure_8(repeats: int, steps: int, compile_: bool) -> None:
    base = PYTORCH_DEFAULTS
    eng = steerlab_engine()
    variants = {
        "PyTorch defaults (float32, NCHW, Adam loop)": base,
        "+ fused Adam": replace(base, fused_adam=True),
        "+ channels_last": replace(base, channels_last=True),
        "+ channels_last + fused Adam": replace(base, channels_last=True, fused_adam=True),
    }
    if eng.autocast_dtype is not None:
        variants[f"+ {eng.describe()} (steerlab)"] = eng
        variants["  the same with the LSTM under autocast too"] = replace(eng, float32_lstm=False)
        variants["  autocast alone (NCHW, Adam loop)"] = replace(
            base, autocast_dtype=eng.autocast_dtype
        )
    else:
        variants[f"{eng.describe()} (steerlab)"] = eng
    rates = training_rates(
        {name: ("clip", "none", e) for name, e in variants.items()}, repeats, steps
    )
    ref = rates[next(iter(rates))]
    print("8. speed options, clip training, fusion none, labelled frames/s:")
    for name, rate in rates.items():
        print(f"  {name:52s} {rate:8.1f}  {rate / ref:5.2f}x")
    if compile_:
        t = time.perf_counter()
        step, _ = training_step("clip", "none", replace(eng, compile=True))
        step()
        compile_s = time.perf_counter() - t
        plain, _ = training_step("clip", "none", eng)
        r = interleaved_rates({"compiled": step, "eager": plain}, CLIPS * SEQ_LEN, repeats, steps)
        print(
            f"  torch.compile on top: {r['compiled']:.1f} vs {r['eager']:.1f} "
            f"({r['compiled'] / r['eager']:.2f}x), first step (compile) {compile_s:.1f} s"
        )
    n = torch.get_num_threads()
    if n > 1:
        rates_t = {}
        for threads in (n, 1):
            torch.set_num_threads(threads)
            rates_t[threads] = clip_training("none", repeats, steps, eng)
        torch.set_num_threads(n)
        print(
            f"  threads: {n} -> {rates_t[n]:.1f}, 1 -> {rates_t[1]:.1f} "
            f"({rates_t[n] / rates_t[1]:.2f}x for {n} threads)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--latency-frames", type=int, default=300)
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    ap.add_argument("--device", default="cpu", help="cpu | cuda")
    ap.add_argument("--only", default="1,2,5,8", help="figures to run, e.g. 5,8")
    ap.add_argument("--no-compile", action="store_true", help="skip the torch.compile row")
    args = ap.parse_args()
    global DEVICE
    DEVICE = torch.device(args.device)
    if args.threads:
        torch.set_num_threads(args.threads)
    only = {int(x) for x in args.only.split(",")}
    print(f"machine: {machine()}")
    print(
        f"batch: {CLIPS} clips x {SEQ_LEN} frames of 3x{H}x{W}; median of {args.repeats} "
        f"interleaved rounds\n"
    )
    for fusion in ("none", "conv3"):
        if only & {1, 2}:
            figures_1_2(fusion, args.repeats, args.steps)
        if 5 in only:
            figure_5(fusion, args.latency_frames)
        print()
    if 8 in only:
        figure_8(args.repeats, args.steps, compile_=not args.no_compile)


if __name__ == "__main__":
    main()
