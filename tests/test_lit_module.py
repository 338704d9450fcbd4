"""SteeringModule pieces that need no training run."""

import pytest
import torch

from steerlab.errors import ConfigError
from steerlab.training.module import SteeringModule, lr_factor


def test_lr_factor_released_schedule():
    # released code: x0.7 every 200k samples, floor 1e-5 (from lr 1e-3: factor floor 0.01);
    # 256 frames per step: 200k frames after step 781.25
    assert lr_factor(781, 256, 0.7, 200_000, 0.01) == 1.0
    assert lr_factor(782, 256, 0.7, 200_000, 0.01) == pytest.approx(0.7)
    assert lr_factor(3907, 256, 0.7, 200_000, 0.01) == pytest.approx(0.7**5)
    assert lr_factor(10**7, 256, 0.7, 200_000, 0.01) == 0.01
    assert lr_factor(10**7, 256, 0.7, None, 0.01) == 1.0


def test_lr_factor_warmup_is_linear():
    assert lr_factor(0, 64, 0.5, None, 0.0, warmup_steps=4) == pytest.approx(0.25)
    assert lr_factor(2, 64, 0.5, None, 0.0, warmup_steps=4) == pytest.approx(0.75)
    assert lr_factor(3, 64, 0.5, None, 0.0, warmup_steps=4) == 1.0
    # warm-up and decay multiply: step 1 -> warm-up (1+1)/4, 64 frames seen -> one decay x0.5
    assert lr_factor(1, 64, 0.5, 64, 0.0, warmup_steps=4) == pytest.approx(0.5 * 0.5)


def test_module_rebuilds_from_its_hyperparameters():
    module = SteeringModule(net={"fusion": "conv3", "lstm_hidden": 16}, loss={"name": "mae"})
    again = SteeringModule(**module.hparams)
    again.load_state_dict(module.state_dict())
    x = torch.randint(0, 256, (1, 4, 3, 66, 200), dtype=torch.uint8)
    maps = torch.randn(1, 2, 66, 200)
    module.eval()
    again.eval()
    assert torch.equal(module.net(x, maps), again.net(x, maps))
    assert again.loss_fn.unit == "rad"


@pytest.mark.parametrize("lr", [0, 0.0, -1e-3, float("nan"), "fast", None])
def test_a_learning_rate_that_is_not_positive_is_refused_by_name(lr):
    # the module's own parameter (the training command says model.optimizer.lr)
    with pytest.raises(ConfigError, match=r"^optimizer.lr=.* must be a number > 0") as err:
        SteeringModule(net={"lstm_hidden": 8, "fc_dim": 16}, optimizer={"lr": lr})
    assert err.value.keys == ("optimizer.lr",)
    module = SteeringModule(net={"lstm_hidden": 8, "fc_dim": 16}, optimizer={"lr": "2e-4"})
    assert module.optimizer_cfg["lr"] == 2e-4
