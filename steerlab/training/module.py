"""LightningModule: trains a ``SteeringNet`` with one of the steering losses, evaluates whole
sequences causally, and keeps per-frame predictions for the MLflow artifacts."""

from __future__ import annotations

import math

import lightning as L
import numpy as np
import torch
from torch import Tensor
from torchmetrics import MeanMetric

from steerlab.data.datamodule import PADDING, interleave_shards
from steerlab.errors import ConfigError, TrainingDivergedError, key_scope
from steerlab.metrics.steering import steering_metrics
from steerlab.models import SteeringNet
from steerlab.training.callbacks import last_checkpoint_path
from steerlab.training.losses import build_loss

STAGES = ("train", "val", "test")
#: devices with a fused Adam kernel (torch >= 2.4)
FUSED_ADAM_DEVICES = ("cpu", "cuda")


def lr_factor(
    step: int,
    frames_per_step: int,
    gamma: float,
    every_frames: int | None,
    min_factor: float,
    warmup_steps: int = 0,
) -> float:
    """Learning-rate factor at optimiser ``step``: a linear warm-up over ``warmup_steps``, times a
    step decay ``gamma ** floor(frames / every_frames)`` of the labelled frames seen (none when
    ``every_frames`` is ``None``), never below ``min_factor``."""
    warm = min(1.0, (step + 1) / warmup_steps) if warmup_steps else 1.0
    decay = gamma ** math.floor(step * frames_per_step / every_frames) if every_frames else 1.0
    return max(min_factor, decay) * warm


#: ``optimizer``'s and ``scheduler``'s options where a caller leaves one out (``conf/model/``'s)
OPTIMIZER_DEFAULTS = {"lr": 3e-4, "weight_decay": 0.0}
SCHEDULER_DEFAULTS = {"gamma": 0.5, "every_frames": 40_000, "min_lr": 1e-5, "warmup_steps": 300}


def _positive_lr(lr) -> float:
    """``optimizer.lr`` as a float; ``ConfigError`` unless it is a number > 0."""
    try:
        value = float(lr)
    except (TypeError, ValueError):
        value = float("nan")
    if not value > 0:  # also NaN; lr=0 would train nothing (and divides min_lr by it)
        raise ConfigError(
            f"optimizer.lr={lr} must be a number > 0 (Adam's learning rate, e.g. 1e-3)",
            "optimizer.lr",
        )
    return value


def _checked_scheduler(cfg: dict) -> dict:
    every, warmup = cfg["every_frames"], int(cfg["warmup_steps"] or 0)
    if every is not None and every < 1:
        raise ConfigError(
            f"scheduler.every_frames={every} must be >= 1 or null", "scheduler.every_frames"
        )
    if warmup < 0:
        raise ConfigError(f"scheduler.warmup_steps={warmup} must be >= 0", "scheduler.warmup_steps")
    return cfg


class SteeringModule(L.LightningModule):
    """``net`` are ``SteeringNet`` keyword arguments, ``loss`` is ``{"name": ..., **params}``.

    ``optimizer``: Adam ``lr`` and ``weight_decay``. ``scheduler``: step decay by labelled frames
    seen, ``lr = max(min_lr, lr0 * gamma ** floor(frames / every_frames))`` (the released code:
    ``gamma=0.7, every_frames=200000, min_lr=1e-5``; ``every_frames: null`` keeps lr constant),
    after a linear warm-up over ``warmup_steps`` optimiser steps (0: none), which keeps Adam's
    first large steps from collapsing the un-normalised network to a constant prediction.
    ``eval_context``: LSTM context (frames) of evaluation predictions, or ``None`` for stateful.
    ``preprocess``: how frames were prepared for the network (data set, crop, size,
    interpolation, orientation normalisation, simulator config); stored in the checkpoint so
    that ``steerlab.drive`` feeds a model exactly what it was trained on.
    ``channels_last``: run the convolutions in NHWC memory format (faster on CPU and GPU; the
    numbers change only by float rounding). Adam uses its fused kernel where the parameters'
    device has one (CPU, CUDA): one pass over the parameters instead of a dozen.
    A ``ConfigError`` names the parameter by its path here (``net.lstm_hidden``,
    ``loss.unit``, ``optimizer.lr``, ``scheduler.every_frames``).
    """

    def __init__(
        self,
        net: dict | None = None,
        loss: dict | None = None,
        optimizer: dict | None = None,
        scheduler: dict | None = None,
        eval_context: int | None = 16,
        preprocess: dict | None = None,
        channels_last: bool = False,
    ) -> None:
        super().__init__()
        self.save_hyperparameters(logger=False)
        with key_scope("net"):
            self.net = SteeringNet(**(net or {}))
        if channels_last:
            self.net.to(memory_format=torch.channels_last)
        loss = dict(loss or {"name": "steeringloss2"})
        with key_scope("loss"):
            self.loss_fn = build_loss(loss.pop("name"), **loss)
        self.optimizer_cfg = {**OPTIMIZER_DEFAULTS, **(optimizer or {})}
        self.optimizer_cfg["lr"] = _positive_lr(self.optimizer_cfg["lr"])
        self.scheduler_cfg = _checked_scheduler({**SCHEDULER_DEFAULTS, **(scheduler or {})})
        self.eval_context = eval_context
        # ModuleDict keys may not shadow nn.Module attributes such as ``train``
        self.metrics = torch.nn.ModuleDict({f"{s}_": steering_metrics() for s in STAGES})
        # the evaluation loss as a frame-weighted mean over all processes
        self.eval_loss = torch.nn.ModuleDict({f"{s}_": MeanMetric() for s in ("val", "test")})
        self._eval_frames: dict[str, int] = {}
        self.predictions: dict[str, list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]] = {}

    # ------------------------------------------------------------------ helpers
    def _maps(self, batch: dict) -> Tensor | None:
        return batch["maps"] if self.net.uses_orientations else None

    def _speed(self, batch: dict) -> Tensor | None:
        return batch["speed"] if self.net.speed_input else None

    def _log_train(self, loss: Tensor, batch_size: int) -> None:
        self.log(
            "train/loss", loss, on_step=True, on_epoch=True, batch_size=batch_size, prog_bar=True
        )
        self.log("train/acc@5", self.metrics["train_"]["acc@5"], on_step=False, on_epoch=True)

    def _log_eval(self, stage: str) -> None:
        """The evaluation metrics of the epoch, over every process's frames (torchmetrics
        states are summed across processes), logged only if some frame was labelled."""
        mine = torch.tensor(float(self._eval_frames.get(stage, 0)), device=self.device)
        labelled = self.trainer.strategy.reduce(mine, reduce_op="sum")
        self._eval_frames[stage] = 0
        loss, metrics = self.eval_loss[f"{stage}_"], self.metrics[f"{stage}_"]
        if int(labelled.sum()) == 0:
            loss.reset()
            metrics.reset()
            return
        values = {f"{stage}/loss": loss.compute()}
        values.update({f"{stage}/{k}": v for k, v in metrics.compute().items()})
        loss.reset()
        metrics.reset()
        for name, value in values.items():
            # the values are global already; sync_dist averages equal numbers
            self.log(
                name,
                value.float(),
                on_epoch=True,
                sync_dist=True,
                prog_bar=name == f"{stage}/acc@5" and stage != "test",
            )

    # ------------------------------------------------------------------ training
    def training_step(self, batch: dict, batch_idx: int) -> Tensor:
        pred = self.net(batch["frames"], self._maps(batch), speed=self._speed(batch))
        target = batch["target"]
        loss = self.loss_fn(pred, target)
        if not torch.isfinite(loss):
            raise TrainingDivergedError(self._diverged_message(float(loss.detach())))
        self.metrics["train_"]["acc@5"].update(pred, target)
        self._log_train(loss, target.numel())
        return loss

    def _diverged_message(self, loss: float) -> str:
        trainer = self._trainer
        last = last_checkpoint_path(trainer) if trainer else ""
        epoch = trainer.current_epoch if trainer else 0
        kept = f"the last good checkpoint is kept: {last}" if last else "no checkpoint yet"
        return (
            f"training loss is {loss} at global step {self.global_step} (epoch {epoch}); the run "
            f"stopped and is marked failed, {kept}. Lower model.optimizer.lr or check the data "
            "(python -m steerlab.inspect)"
        )

    # ------------------------------------------------------------------ evaluation
    def _eval_step(self, stage: str, batch: dict) -> None:
        if int(batch["seq"]) == PADDING:  # a process's share of a distributed evaluation ran out
            return
        pred = self.net.predict_sequence(
            batch["frames"], self._maps(batch), context=self.eval_context, speed=self._speed(batch)
        )
        warm = int(batch["warmup"])
        pred, target = pred[warm:], batch["target"][warm:]
        if bool(torch.isfinite(target).all()):  # an unlabelled sequence only gets predictions
            loss = self.loss_fn(pred, target)
            self.metrics[f"{stage}_"].update(pred, target)
            self.eval_loss[f"{stage}_"].update(loss.detach().float(), weight=target.numel())
            self._eval_frames[stage] = self._eval_frames.get(stage, 0) + target.numel()
        frames = np.arange(target.numel()) + int(batch["frame0"]) + warm
        self.predictions.setdefault(stage, []).append(
            (int(batch["seq"]), frames, target.cpu().numpy(), pred.float().cpu().numpy())
        )

    def on_validation_epoch_start(self) -> None:
        self.predictions["val"] = []

    def on_test_epoch_start(self) -> None:
        self.predictions["test"] = []

    def on_validation_epoch_end(self) -> None:
        self._gather_predictions("val")
        self._log_eval("val")

    def on_test_epoch_end(self) -> None:
        self._gather_predictions("test")
        self._log_eval("test")

    def _gather_predictions(self, stage: str) -> None:
        """Every process's per-frame predictions, in the data set's order, on every process."""
        if self.trainer.world_size <= 1:
            return
        shards: list = [None] * self.trainer.world_size
        torch.distributed.all_gather_object(shards, self.predictions.get(stage, []))
        self.predictions[stage] = interleave_shards(shards)

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._eval_step("val", batch)

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._eval_step("test", batch)

    # ------------------------------------------------------------------ optimisation
    def configure_optimizers(self):
        params = list(self.parameters())
        opt = torch.optim.Adam(
            params,
            lr=float(self.optimizer_cfg["lr"]),
            weight_decay=float(self.optimizer_cfg["weight_decay"]),
            fused=self._fused_adam_ok(params) or None,
        )
        every = self.scheduler_cfg["every_frames"]
        warmup = int(self.scheduler_cfg["warmup_steps"] or 0)
        if not every and not warmup:
            return opt
        gamma, min_lr = float(self.scheduler_cfg["gamma"]), float(self.scheduler_cfg["min_lr"])
        min_factor = min_lr / float(self.optimizer_cfg["lr"])
        frames_per_step = self.frames_per_step

        def factor(step: int) -> float:
            return lr_factor(step, frames_per_step, gamma, every, min_factor, warmup)

        sched = torch.optim.lr_scheduler.LambdaLR(opt, factor)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}

    def _fused_adam_ok(self, params: list[Tensor]) -> bool:
        """Fused Adam where the device has it, except with a loss scaler (``16-mixed``): the
        gradients must be unscaled before clipping, which a fused step does internally."""
        trainer = self._trainer
        scaler = getattr(trainer.precision_plugin, "scaler", None) if trainer else None
        return scaler is None and all(p.device.type in FUSED_ADAM_DEVICES for p in params)

    def configure_gradient_clipping(
        self, optimizer, gradient_clip_val=None, gradient_clip_algorithm=None
    ) -> None:
        """Lightning's clipping, done here for a fused optimiser: Lightning's mixed-precision
        plugin refuses to clip for any fused optimiser, though without a loss scaler (bf16,
        float32) the gradients are already unscaled."""
        if not optimizer.defaults.get("fused"):
            return super().configure_gradient_clipping(
                optimizer, gradient_clip_val, gradient_clip_algorithm
            )
        if not gradient_clip_val:
            return None
        params = [p for group in optimizer.param_groups for p in group["params"]]
        if gradient_clip_algorithm == "value":
            torch.nn.utils.clip_grad_value_(params, gradient_clip_val)
        else:
            torch.nn.utils.clip_grad_norm_(params, gradient_clip_val)
        return None

    @property
    def frames_per_step(self) -> int:
        dm = getattr(self.trainer, "datamodule", None)
        per_batch = dm.batch_size * dm.seq_len if dm is not None else 1
        return per_batch * max(1, self.trainer.world_size) * self.trainer.accumulate_grad_batches
