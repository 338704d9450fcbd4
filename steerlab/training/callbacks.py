"""Lightning callbacks of steerlab: the one log line per epoch, and the run's two checkpoints.

A training run keeps exactly two checkpoint files in ``<run folder>/checkpoints/``
(``steerlab.runs.contract``):

* ``last.ckpt`` (``LastCheckpoint``): the last finished epoch, rewritten at the end of every
  epoch; what ``resume=true`` continues from.
* ``best.ckpt`` (``BestCheckpoint``): the epoch with the best monitored metric (``val/acc@5``)
  so far, replaced at each improvement; the weights the run is validated, tested and driven
  with after training, and the MLflow tag ``best_checkpoint``.

Both are plain ``ModelCheckpoint`` instances with a fixed file name and no version counter, so
Lightning never writes ``best-v1.ckpt``. ``ModelCheckpoint(save_last=True)`` is not used: since
Lightning 2.6 it writes ``last.ckpt`` only when a top-k checkpoint is saved at the same step, so
with ``save_top_k=1`` it is a copy of the best epoch, not the last one. The trainer runs its
checkpoint callbacks last, in their config order, so ``last.ckpt`` (saved after
``best.ckpt``) holds the best checkpoint's updated state.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import lightning as L
from lightning.pytorch.callbacks import ModelCheckpoint

from steerlab.runs.contract import BEST_CHECKPOINT, LAST_CHECKPOINT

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


class LastCheckpoint(ModelCheckpoint):
    """``checkpoints/last.ckpt``: the last finished epoch, rewritten at every epoch's end."""

    def __init__(self, dirpath: str) -> None:
        super().__init__(
            dirpath=dirpath,
            filename=LAST_CHECKPOINT.stem,
            monitor=None,  # no metric: the newest epoch replaces the one before
            save_top_k=1,
            every_n_epochs=1,
            enable_version_counter=False,
        )


class BestCheckpoint(ModelCheckpoint):
    """``checkpoints/best.ckpt``: the best epoch by ``monitor`` (``mode``: max or min), replaced
    at each improvement. ``best_epoch`` is that epoch's index (0-based, the checkpoint's
    ``epoch``); it is kept in the callback's state, so a resumed run knows it too."""

    def __init__(self, dirpath: str, monitor: str = "val/acc@5", mode: str = "max") -> None:
        super().__init__(
            dirpath=dirpath,
            filename=BEST_CHECKPOINT.stem,
            monitor=monitor,
            mode=mode,
            save_top_k=1,
            enable_version_counter=False,
            auto_insert_metric_name=False,
        )
        self.best_epoch: int | None = None

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        before = self.best_model_score
        super().on_train_epoch_end(trainer, pl_module)
        self._note_improvement(trainer, before)

    def on_validation_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        before = self.best_model_score
        super().on_validation_end(trainer, pl_module)
        self._note_improvement(trainer, before)

    def _note_improvement(self, trainer: L.Trainer, before: Any) -> None:
        if self.best_model_score is not before:  # a new best was saved in this hook
            self.best_epoch = trainer.current_epoch

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "best_epoch": self.best_epoch}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        self.best_epoch = state_dict.get("best_epoch")


@dataclass(frozen=True)
class BestEpoch:
    """The best checkpoint of a finished fit: its file, epoch index, metric and value."""

    path: str
    epoch: int | None
    monitor: str
    score: float | None

    def describe(self, max_epochs: int | None = None) -> str:
        """``epoch 6 of 12, val/acc@5=0.7856`` (the epoch counted from 1, as in the epoch log)."""
        if self.epoch is None:
            return f"{self.monitor} never logged"
        of = f" of {max_epochs}" if max_epochs else ""
        score = "-" if self.score is None else f"{self.score:.4f}"
        return f"epoch {self.epoch + 1}{of}, {self.monitor}={score}"


def best_checkpoint(trainer: L.Trainer) -> BestEpoch | None:
    """The trainer's ``BestCheckpoint`` after fit, or None if it has none or it saved nothing."""
    cb = next((c for c in trainer.checkpoint_callbacks if isinstance(c, BestCheckpoint)), None)
    if cb is None or not cb.best_model_path:
        return None
    score = None if cb.best_model_score is None else float(cb.best_model_score)
    return BestEpoch(cb.best_model_path, cb.best_epoch, str(cb.monitor), score)


def last_checkpoint_path(trainer: Any) -> str:
    """The newest checkpoint file the trainer wrote (``last.ckpt``), "" before the first."""
    for cb in getattr(trainer, "checkpoint_callbacks", None) or []:
        if isinstance(cb, LastCheckpoint) and cb.best_model_path:
            return cb.best_model_path
    ckpt = getattr(trainer, "checkpoint_callback", None)  # another checkpoint callback
    return getattr(ckpt, "last_model_path", "") or getattr(ckpt, "best_model_path", "")
