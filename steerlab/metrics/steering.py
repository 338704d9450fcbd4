"""Evaluation metrics as torchmetrics ``Metric`` classes; inputs in degrees.

States are sums (or a max) reduced across processes, so DDP gives the same numbers as one process.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torchmetrics import MeanAbsoluteError, MeanSquaredError, Metric, MetricCollection

#: |target| buckets (degrees) for the imbalance-aware accuracy: [lo, hi).
DEFAULT_BUCKETS_DEG: tuple[tuple[float, float], ...] = ((0.0, 5.0), (5.0, 20.0), (20.0, math.inf))


class ToleranceAccuracy(Metric):
    """Share of frames with ``|pred - target| < tolerance_deg`` (strict, as DBNet and the paper)."""

    higher_is_better = True
    is_differentiable = False
    full_state_update = False

    def __init__(self, tolerance_deg: float = 5.0, **kwargs) -> None:
        super().__init__(**kwargs)
        self.tolerance_deg = float(tolerance_deg)
        self.add_state("correct", default=torch.tensor(0, dtype=torch.long), dist_reduce_fx="sum")
        self.add_state("total", default=torch.tensor(0, dtype=torch.long), dist_reduce_fx="sum")

    def update(self, pred: Tensor, target: Tensor) -> None:
        err = (pred.detach() - target).abs()
        self.correct += (err < self.tolerance_deg).sum()
        self.total += err.numel()

    def compute(self) -> Tensor:
        return self.correct.double() / self.total.clamp(min=1)


class BucketAccuracy(Metric):
    """``ToleranceAccuracy`` restricted to frames with ``lo <= |target| < hi`` (degrees).

    NaN when the bucket is empty, so an empty bucket is never mistaken for 0% or 100%.
    """

    higher_is_better = True
    is_differentiable = False
    full_state_update = False

    def __init__(self, lo_deg: float, hi_deg: float, tolerance_deg: float = 5.0, **kwargs) -> None:
        super().__init__(**kwargs)
        self.lo_deg, self.hi_deg, self.tolerance_deg = float(lo_deg), float(hi_deg), tolerance_deg
        self.add_state("correct", default=torch.tensor(0, dtype=torch.long), dist_reduce_fx="sum")
        self.add_state("total", default=torch.tensor(0, dtype=torch.long), dist_reduce_fx="sum")

    def update(self, pred: Tensor, target: Tensor) -> None:
        mag = target.abs()
        inside = (mag >= self.lo_deg) & (mag < self.hi_deg)
        err = (pred.detach() - target).abs()
        self.correct += ((err < self.tolerance_deg) & inside).sum()
        self.total += inside.sum()

    def compute(self) -> Tensor:
        if self.total == 0:
            return torch.tensor(float("nan"), dtype=torch.float64, device=self.total.device)
        return self.correct.double() / self.total


class PredictionStd(Metric):
    """Population standard deviation of the predictions (``np.std``), the paper's SD (degrees)."""

    higher_is_better = None
    is_differentiable = False
    full_state_update = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        for name in ("count", "total", "total_sq"):
            self.add_state(
                name, default=torch.tensor(0.0, dtype=torch.float64), dist_reduce_fx="sum"
            )

    def update(self, pred: Tensor, target: Tensor | None = None) -> None:
        p = pred.detach().double()
        self.count += p.numel()
        self.total += p.sum()
        self.total_sq += p.square().sum()

    def compute(self) -> Tensor:
        n = self.count.clamp(min=1)
        mean = self.total / n
        return (self.total_sq / n - mean.square()).clamp(min=0).sqrt()


class MaxAbsError(Metric):
    """Largest absolute error in degrees."""

    higher_is_better = False
    full_state_update = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_state(
            "max_abs", default=torch.tensor(0.0, dtype=torch.float64), dist_reduce_fx="max"
        )

    def update(self, pred: Tensor, target: Tensor) -> None:
        if target.numel():
            err = (pred.detach().double() - target.double()).abs().max()
            self.max_abs = torch.maximum(self.max_abs, err)

    def compute(self) -> Tensor:
        return self.max_abs


def bucket_name(lo: float, hi: float) -> str:
    """A |steering| bucket's part of a metric name: ``y0-5``, ``y5-20``, ``y20-inf``."""
    return f"y{lo:g}-{hi:g}" if math.isfinite(hi) else f"y{lo:g}-inf"


def steering_metrics(
    tolerances_deg: tuple[float, ...] = (1, 2, 3, 4, 5),
    bucket_tolerance_deg: float = 5.0,
    buckets_deg: tuple[tuple[float, float], ...] = DEFAULT_BUCKETS_DEG,
    sync_on_compute: bool = True,
) -> MetricCollection:
    """The full set logged per stage: ``acc@1..5``, ``sd``, ``mae``, ``rmse``, ``max_err`` and
    bucketed accuracy ``acc@5_y0-5``, ``acc@5_y5-20``, ``acc@5_y20-inf`` (|target| in degrees).

    ``sync_on_compute=False``: ``compute`` uses this process's updates only, also inside a
    distributed run (``steerlab.evaluation.compute_metrics`` on rank 0)."""
    kw = {"sync_on_compute": sync_on_compute}
    metrics: dict[str, Metric] = {f"acc@{t:g}": ToleranceAccuracy(t, **kw) for t in tolerances_deg}
    metrics["sd"] = PredictionStd(**kw)
    metrics["mae"] = MeanAbsoluteError(**kw)
    metrics["rmse"] = MeanSquaredError(squared=False, **kw)
    metrics["max_err"] = MaxAbsError(**kw)
    for lo, hi in buckets_deg:
        key = f"acc@{bucket_tolerance_deg:g}_{bucket_name(lo, hi)}"
        metrics[key] = BucketAccuracy(lo, hi, bucket_tolerance_deg, **kw)
    # compute_groups=False: the tolerance metrics share a state layout and would be merged
    return MetricCollection(metrics, compute_groups=False)
