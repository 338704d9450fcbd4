"""Weight averaging: an exponential moving average (EMA) of the weights, validated, checkpointed
and tested in place of the raw weights (``callbacks.weight_averaging``, off by default).

Lightning's ``EMAWeightAveraging`` keeps the average, swaps it in for each validation epoch and
saves it as a checkpoint's ``state_dict`` (the raw weights under ``current_model_state``).
Two of its hooks assume that every later use of the trainer is training: loading a checkpoint
restores the raw weights from ``current_model_state``, and validating swaps in whatever the
average held last. steerlab validates and tests ``best.ckpt`` with the same trainer after fit,
so ``EMAWeights`` keeps those hooks for fitting only: there, loading ``last.ckpt`` (resume)
restores both the raw weights and the average; after fit, a loaded checkpoint's averaged
``state_dict`` is what is evaluated.
"""

from __future__ import annotations

from typing import Any

import lightning as L
from lightning.pytorch.callbacks import EMAWeightAveraging
from lightning.pytorch.trainer.states import TrainerFn


class EMAWeights(EMAWeightAveraging):
    """EMA of the weights after every optimiser step (``decay`` per step; 0.999 averages over
    about the last 1,000 steps), used for validation, checkpoints and everything after fit."""

    def __init__(self, decay: float = 0.999) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"decay={decay} must be in (0, 1)")
        super().__init__(decay=decay)
        self.decay = decay

    @staticmethod
    def _fitting(trainer: L.Trainer) -> bool:
        return trainer.state.fn == TrainerFn.FITTING

    def on_load_checkpoint(
        self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict[str, Any]
    ) -> None:
        if self._fitting(trainer):
            super().on_load_checkpoint(trainer, pl_module, checkpoint)

    def on_validation_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self._fitting(trainer):
            super().on_validation_epoch_start(trainer, pl_module)

    def on_validation_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self._fitting(trainer):
            super().on_validation_epoch_end(trainer, pl_module)

    def on_save_checkpoint(
        self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict[str, Any]
    ) -> None:
        if self._average_model is not None:  # outside fit the module holds averaged weights
            super().on_save_checkpoint(trainer, pl_module, checkpoint)


def weight_averaging(decay: float | None = None) -> EMAWeights | None:
    """The ``callbacks.weight_averaging`` entry: ``EMAWeights(decay)``, or None (no callback)
    when ``decay`` is null."""
    return None if decay is None else EMAWeights(decay)
