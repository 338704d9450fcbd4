"""Losses against hand-computed values (see the comments for the arithmetic)."""

import math

import pytest
import torch

from steerlab.errors import ConfigError
from steerlab.training.losses import MAELoss, MSELoss, SteeringLoss, SteeringLoss2, build_loss

R = 180.0 / math.pi  # degrees per radian


def t(*xs):
    return torch.tensor(xs, dtype=torch.float64)


# y = [0, 2, -3] deg, y' = [0.5, 0, -3] deg: |err| = [0.5, 2, 0], weight (1 + |y|) = [1, 3, 4]
Y, P = t(0.0, 2.0, -3.0), t(0.5, 0.0, -3.0)


def test_steeringloss2_degrees():
    # smoothL1 = [0.125, 1.5, 0]; weighted sum = 0.125 + 4.5 = 4.625; mean = 4.625 / 3
    loss = SteeringLoss2(alpha=1, gamma=1, beta=1, unit="deg")(P, Y)
    assert loss.item() == pytest.approx(4.625 / 3)


def test_steeringloss_degrees_keeps_half():
    # weight * err^2 = [0.25, 12, 0] -> 12.25 / (2 * 3)
    assert SteeringLoss(1, 1, 1, unit="deg")(P, Y).item() == pytest.approx(12.25 / 6)
    # delta = 2: weights [1, 9, 16] -> (0.25 + 36) / 6
    assert SteeringLoss(1, 1, 2, unit="deg")(P, Y).item() == pytest.approx(36.25 / 6)
    # gamma = 2: weights [1, 5, 10] -> (0.25 + 20) / 6
    assert SteeringLoss(1, 2, 1, unit="deg")(P, Y).item() == pytest.approx(20.25 / 6)


def test_radian_unit_converts_before_the_formula():
    # y = [0, 1, -2] rad, y' = [0.5, 0, -2] rad: err = [0.5, 1, 0], weights [1, 2, 3]
    y, p = t(0.0, 1.0 * R, -2.0 * R), t(0.5 * R, 0.0, -2.0 * R)
    # smoothL1 = [0.125, 0.5, 0] -> (0.125 + 1.0) / 3
    assert SteeringLoss2(unit="rad")(p, y).item() == pytest.approx(1.125 / 3)
    # weight * err^2 = [0.25, 2, 0] -> 2.25 / 6
    assert SteeringLoss(unit="rad")(p, y).item() == pytest.approx(2.25 / 6)
    assert MAELoss(unit="rad")(p, y).item() == pytest.approx(0.5)
    assert MSELoss(unit="rad")(p, y).item() == pytest.approx(1.25 / 3)
    assert MAELoss(unit="deg")(p, y).item() == pytest.approx(0.5 * R)


def test_released_code_preset():
    # released: degrees, alpha = 1/180; y = 90, y' = 88: smoothL1(2) = 1.5, weight 1.5 -> 2.25
    loss = SteeringLoss2(alpha=1 / 180, gamma=1, beta=1, unit="deg")(t(88.0), t(90.0))
    assert loss.item() == pytest.approx(2.25)


def test_smooth_l1_quadratic_zone_is_beta():
    loss = SteeringLoss2(alpha=0, beta=2, unit="deg")
    assert loss(t(1.0), t(0.0)).item() == pytest.approx(0.25)  # 0.5 * 1^2 / 2
    assert loss(t(3.0), t(0.0)).item() == pytest.approx(2.0)  # 3 - 0.5 * 2


def test_gradients_flow_and_losses_are_means():
    p = P.clone().requires_grad_()
    SteeringLoss2(unit="deg")(p, Y).backward()
    # d/dp of w*smoothL1(|y-p|): inside the zone w*(p-y); outside w*sign(p-y)
    assert p.grad.tolist() == pytest.approx([0.5 / 3, -3 / 3, 0.0])


def test_build_loss_errors_name_the_option():
    # the library names its own parameters (the error's keys); a command places them
    # (``loss.name``: tests/test_train_integration.py)
    with pytest.raises(ConfigError, match="^name='huber'.*mae, mse, steeringloss, steeringloss2"):
        build_loss("huber")
    with pytest.raises(ConfigError, match="no option delta; its options: alpha, gamma, beta, unit"):
        build_loss("steeringloss2", delta=1)
    with pytest.raises(ConfigError, match="^unit='radian'.*rad, deg") as err:
        build_loss("mae", unit="radian")
    assert err.value.keys == ("unit",)
    with pytest.raises(ConfigError, match="beta"):
        SteeringLoss2(beta=0)
