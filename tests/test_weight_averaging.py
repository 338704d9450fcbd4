"""``callbacks.weight_averaging`` (``steerlab.training.averaging``): the EMA of the weights is what
is validated, checkpointed and evaluated after fit, also when the same trainer then validates
and tests the best checkpoint (as ``steerlab.train`` does)."""

from __future__ import annotations

import lightning as L
import pytest
import torch
from torch.utils.data import DataLoader, TensorDataset

from steerlab.training.averaging import EMAWeights, weight_averaging
from steerlab.training.callbacks import BestCheckpoint


class Line(L.LightningModule):
    def __init__(self) -> None:
        super().__init__()
        self.layer = torch.nn.Linear(1, 1)
        self.seen: list[torch.Tensor] = []  # the weight each evaluation ran with

    def training_step(self, batch, _):
        x, y = batch
        return torch.nn.functional.mse_loss(self.layer(x), y)

    def validation_step(self, batch, _):
        self.seen.append(self.layer.weight.detach().clone())
        x, y = batch
        self.log("val/loss", torch.nn.functional.mse_loss(self.layer(x), y))

    test_step = validation_step

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


def loader() -> DataLoader:
    x = torch.linspace(-1, 1, 32).unsqueeze(1)
    return DataLoader(TensorDataset(x, 3 * x), batch_size=8)


def test_the_averaged_weights_are_validated_saved_and_tested(tmp_path):
    torch.manual_seed(0)
    module = Line()
    ema = EMAWeights(decay=0.5)
    best = BestCheckpoint(str(tmp_path), monitor="val/loss", mode="min")
    trainer = L.Trainer(
        max_epochs=3,
        callbacks=[ema, best],
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        num_sanity_val_steps=0,
    )
    trainer.fit(module, loader(), loader())
    saved = torch.load(best.best_model_path, weights_only=True)
    averaged = saved["state_dict"]["layer.weight"]
    raw = saved["current_model_state"]["layer.weight"]
    assert not torch.equal(averaged, raw)  # the average lags the raw weights
    # the epoch the checkpoint holds was validated with the averaged weights
    assert any(torch.equal(w, averaged) for w in module.seen)

    module.seen.clear()
    trainer.validate(module, loader(), ckpt_path=best.best_model_path, weights_only=True)
    trainer.test(module, loader(), ckpt_path=best.best_model_path, weights_only=True)
    assert len(module.seen) == 8 and all(torch.equal(w, averaged) for w in module.seen)
    assert torch.equal(module.layer.weight.detach(), averaged)


def test_decay_null_is_no_callback_and_bad_decays_are_refused():
    assert weight_averaging(None) is None
    assert isinstance(weight_averaging(0.99), EMAWeights)
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match=f"decay={bad} must be in"):
            EMAWeights(bad)
