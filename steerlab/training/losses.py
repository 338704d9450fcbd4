"""Training losses. Every loss takes ``(pred, target)`` in **degrees** and returns the mean over
elements; ``unit`` says into which unit both are converted before the formula is applied
("rad" by default, as in the paper, which scales steering to [-pi, pi]).

The unit changes what the formulas mean: the weight ``(1 + alpha*|y|^gamma)`` and the quadratic
zone of smooth L1 (``|x| <= beta``) are read in that unit. The released TensorFlow code works in
degrees with ``alpha = 1/180`` (``SteeringLoss2(alpha=1/180, unit="deg")``); it also drops
SteeringLoss's 1/2, which only rescales the gradient (this module keeps the paper's 1/(2n)).
"""

from __future__ import annotations

import inspect

import torch
from torch import Tensor, nn

from steerlab.errors import ConfigError, check_choice
from steerlab.training.units import UNITS, degrees_to


class _SteeringLossBase(nn.Module):
    def __init__(self, unit: str = "rad") -> None:
        super().__init__()
        check_choice("unit", unit, UNITS)
        self.unit = unit
        self.scale = degrees_to(unit)

    def _convert(self, pred: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
        if pred.shape != target.shape:
            raise ValueError(f"pred {tuple(pred.shape)} and target {tuple(target.shape)} differ")
        return pred * self.scale, target * self.scale

    def extra_repr(self) -> str:
        return f"unit={self.unit!r}"


class MAELoss(_SteeringLossBase):
    """mean |y - y'|."""

    def forward(self, pred: Tensor, target: Tensor) -> Tensor:
        p, y = self._convert(pred, target)
        return (y - p).abs().mean()


class MSELoss(_SteeringLossBase):
    """mean (y - y')^2."""

    def forward(self, pred: Tensor, target: Tensor) -> Tensor:
        p, y = self._convert(pred, target)
        return (y - p).square().mean()


def _check_nonneg(name: str, value: float) -> float:
    value = float(value)
    if not value >= 0:
        raise ConfigError(f"{name}={value} must be >= 0", name)
    return value


class SteeringLoss(_SteeringLossBase):
    """Yuan et al.: ``1/(2n) * sum (1 + alpha*|y|^gamma)^delta * (y - y')^2``."""

    def __init__(
        self, alpha: float = 1.0, gamma: float = 1.0, delta: float = 1.0, unit: str = "rad"
    ) -> None:
        super().__init__(unit)
        self.alpha = _check_nonneg("alpha", alpha)
        self.gamma = _check_nonneg("gamma", gamma)
        self.delta = _check_nonneg("delta", delta)

    def forward(self, pred: Tensor, target: Tensor) -> Tensor:
        p, y = self._convert(pred, target)
        weight = (1.0 + self.alpha * y.abs().pow(self.gamma)).pow(self.delta)
        return 0.5 * (weight * (y - p).square()).mean()

    def extra_repr(self) -> str:
        return f"alpha={self.alpha}, gamma={self.gamma}, delta={self.delta}, {super().extra_repr()}"


class SteeringLoss2(_SteeringLossBase):
    """This paper: ``1/n * sum (1 + alpha*|y|^gamma) * smoothL1(|y - y'|)``.

    ``smoothL1(x) = 0.5*x^2/beta if |x| <= beta else |x| - 0.5*beta`` (PyTorch's convention; with
    the paper's ``beta = 1`` it is exactly the paper's ``0.5x^2 if |x| <= 1 else |x| - 0.5``).
    """

    def __init__(
        self, alpha: float = 1.0, gamma: float = 1.0, beta: float = 1.0, unit: str = "rad"
    ) -> None:
        super().__init__(unit)
        self.alpha = _check_nonneg("alpha", alpha)
        self.gamma = _check_nonneg("gamma", gamma)
        self.beta = float(beta)
        if not self.beta > 0:
            raise ConfigError(f"beta={beta} must be > 0 (the smooth L1 quadratic zone)", "beta")

    def forward(self, pred: Tensor, target: Tensor) -> Tensor:
        p, y = self._convert(pred, target)
        weight = 1.0 + self.alpha * y.abs().pow(self.gamma)
        err = (y - p).abs()
        smooth = torch.where(
            err <= self.beta, 0.5 * err.square() / self.beta, err - 0.5 * self.beta
        )
        return (weight * smooth).mean()

    def extra_repr(self) -> str:
        return f"alpha={self.alpha}, gamma={self.gamma}, beta={self.beta}, {super().extra_repr()}"


LOSSES: dict[str, type[_SteeringLossBase]] = {
    "mae": MAELoss,
    "mse": MSELoss,
    "steeringloss": SteeringLoss,
    "steeringloss2": SteeringLoss2,
}


def build_loss(name: str, **params) -> nn.Module:
    """A loss by its config name (``mae``, ``mse``, ``steeringloss``, ``steeringloss2``).
    A ``ConfigError`` names the parameter (``name``, ``unit``, ``alpha``, ...)."""
    check_choice("name", name, LOSSES)
    cls = LOSSES[name]
    valid = [p for p in inspect.signature(cls).parameters]
    unknown = sorted(set(params) - set(valid))
    if unknown:
        raise ConfigError(
            f"the {name} loss has no option {', '.join(unknown)}; its options: {', '.join(valid)}",
            unknown,
        )
    return cls(**params)
