"""Lightning callbacks of steerlab."""

from __future__ import annotations

import logging
import time

import lightning as L

log = logging.getLogger("steerlab")


class EpochSummary(L.Callback):
    """One log line per epoch: train loss, validation accuracy and SD, learning rate, wall time.

    Readable in a log file or a CI console, where the progress bar is not.
    """

    def __init__(self, keys: tuple[str, ...] = ("train/loss_epoch", "val/acc@5", "val/sd")) -> None:
        self.keys = tuple(keys)
        self._t0 = 0.0

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._t0 = time.perf_counter()

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if not trainer.is_global_zero:
            return
        m = trainer.callback_metrics
        parts = [f"{k}={float(m[k]):.4f}" for k in self.keys if k in m]
        lr = trainer.optimizers[0].param_groups[0]["lr"] if trainer.optimizers else float("nan")
        log.info(
            "epoch %d/%d: %s lr=%.2e (%.1fs)",
            trainer.current_epoch + 1,
            trainer.max_epochs,
            " ".join(parts),
            lr,
            time.perf_counter() - self._t0,
        )
