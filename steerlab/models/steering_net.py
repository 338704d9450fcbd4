"""PilotNet + LSTM steering network: image sequence in, steering-wheel angle (degrees) per frame.

Temporal contract
-----------------
* Training: ``forward`` on clips (B, T, 3, H, W); each frame is encoded once, the LSTM runs from
  a zero state over the clip and predicts at every step (many-to-many).
* Evaluation: ``predict_sequence`` gives every frame of a sequence exactly one causal prediction
  (from that frame and earlier ones), encoding each frame once. With ``context=T`` (default: the
  training clip length) the LSTM sees at most the last T frames from a zero state, as in
  training; with ``context=None`` it runs once over the whole sequence, carrying its state.
* Deployment: ``step`` takes one frame and the carried LSTM state and returns the new state.

Speed
-----
With ``speed_input=True`` the car's speed (m/s, one value per frame) joins each frame's
features before the LSTM, divided by ``SPEED_SCALE_MPS``: the same lateral error asks for a
smaller steering angle at speed, and the image alone does not say how fast the car goes. Every
call then takes ``speed`` (shaped as the frames without their pixels: (B, T) for clips, (B,)
for a step, (T,) for a sequence).

Numerics and speed
------------------
The LSTM and the head always run in float32, also under mixed precision (``torch.autocast``):
the recurrence accumulates over the whole sequence, and on CPU the float32 LSTM is also the
faster one. Only the convolutions and the FC layer take the autocast dtype. ``step`` computes
the one LSTM step with ``torch.lstm_cell`` (the same equations and weights as ``nn.LSTM``, a
test checks equality): a one-step call of ``nn.LSTM`` costs about 6x more on CPU.
The network runs in either memory format; ``net.to(memory_format=torch.channels_last)``
(what training and driving do by default, ``compute.channels_last``) makes the CPU and GPU
convolutions faster and changes results only by float rounding.
"""

from __future__ import annotations

import contextlib
from dataclasses import replace
from typing import Any

import torch
from torch import Tensor, nn

from steerlab.errors import ConfigError, check_choice
from steerlab.models.pilotnet import EncoderConfig, PilotNetEncoder

LSTMState = tuple[Tensor, Tensor]


def _float32(x: Tensor):
    """A context in which autocast is off for ``x``'s device (nothing to enter if it is off:
    entering an autocast context costs microseconds the batch-1 step notices)."""
    if torch.is_autocast_enabled(x.device.type):
        return torch.autocast(x.device.type, enabled=False)
    return contextlib.nullcontext()


FEATURE_NORMS = ("none", "layer")
#: the speed (m/s) that is 1.0 at the LSTM's input (``speed_input``)
SPEED_SCALE_MPS = 10.0


class SteeringNet(nn.Module):
    """``PilotNetEncoder`` -> ``nn.LSTM`` -> linear head, output in degrees.

    The encoder's options are ``EncoderConfig``'s, given as ``encoder`` or as keywords
    (``SteeringNet(fusion="input", lstm_hidden=32)``: the form checkpoints store their ``net``
    hyper-parameters in; keywords replace the config's values). The head's output is
    multiplied by ``output_scale_deg``, so the layers work with numbers of order one while
    predictions span tens of degrees.
    """

    def __init__(
        self,
        encoder: EncoderConfig | None = None,
        /,
        *,
        lstm_hidden: int = 256,
        lstm_layers: int = 1,
        output_scale_deg: float = 10.0,
        feature_norm: str = "none",
        speed_input: bool = False,
        **encoder_options: Any,
    ) -> None:
        super().__init__()
        encoder = replace(encoder or EncoderConfig(), **encoder_options)
        for name, value in (("lstm_hidden", lstm_hidden), ("lstm_layers", lstm_layers)):
            if value < 1:
                raise ConfigError(f"{name}={value} must be >= 1", name)
        if not output_scale_deg > 0:
            raise ConfigError(
                f"output_scale_deg={output_scale_deg} must be > 0", "output_scale_deg"
            )
        self.encoder = PilotNetEncoder(encoder)
        check_choice("feature_norm", feature_norm, FEATURE_NORMS)
        self.feature_norm = (
            nn.LayerNorm(self.encoder.feature_dim) if feature_norm == "layer" else nn.Identity()
        )
        if not isinstance(speed_input, bool):
            raise ConfigError(f"speed_input={speed_input!r} must be true or false", "speed_input")
        self.speed_input = speed_input
        self.lstm = nn.LSTM(
            self.encoder.feature_dim + int(speed_input),
            lstm_hidden,
            num_layers=lstm_layers,
            batch_first=True,
        )
        self.head = nn.Linear(lstm_hidden, 1)
        self.output_scale_deg = float(output_scale_deg)

    @property
    def fusion(self) -> str:
        return self.encoder.fusion

    @property
    def uses_orientations(self) -> bool:
        return self.encoder.uses_orientations

    # ------------------------------------------------------------------ building blocks
    def encode(self, frames: Tensor, maps: Tensor | None = None) -> Tensor:
        """(N, 3, H, W) frames -> (N, F) features; ``maps`` as in ``PilotNetEncoder.forward``."""
        return self.feature_norm(self.encoder(frames, maps))

    def with_speed(self, features: Tensor, speed: Tensor | None) -> Tensor:
        """(..., F) features -> (..., F + 1) with the speed (...) in m/s when the network reads
        it (``speed_input``); the features unchanged otherwise."""
        if not self.speed_input:
            return features
        if speed is None:
            raise ValueError("this network reads the car's speed (speed_input=True): give speed")
        scaled = speed.to(device=features.device, dtype=features.dtype) / SPEED_SCALE_MPS
        return torch.cat([features, scaled.unsqueeze(-1)], dim=-1)

    def temporal(
        self, features: Tensor, state: LSTMState | None = None
    ) -> tuple[Tensor, LSTMState]:
        """(B, T, F) features -> ((B, T) degrees, final LSTM state), in float32."""
        with _float32(features):
            out, state = self.lstm(features.float(), state)
            return self.head(out).squeeze(-1) * self.output_scale_deg, state

    def lstm_step(
        self, features: Tensor, state: LSTMState | None = None
    ) -> tuple[Tensor, LSTMState]:
        """One LSTM step: (B, F) features -> ((B, hidden) top-layer output, new state).

        The state is ``nn.LSTM``'s: ``(h, c)``, each (layers, B, hidden).
        """
        lstm = self.lstm
        with _float32(features):
            x = features.float()
            if state is None:
                zeros = x.new_zeros(lstm.num_layers, x.shape[0], lstm.hidden_size)
                state = (zeros, zeros)
            hs, cs = [], []
            for k in range(lstm.num_layers):
                h, c = torch.lstm_cell(
                    x,
                    (state[0][k], state[1][k]),
                    getattr(lstm, f"weight_ih_l{k}"),
                    getattr(lstm, f"weight_hh_l{k}"),
                    getattr(lstm, f"bias_ih_l{k}"),
                    getattr(lstm, f"bias_hh_l{k}"),
                )
                hs.append(h)
                cs.append(c)
                x = h
            if len(hs) == 1:
                return x, (hs[0].unsqueeze(0), cs[0].unsqueeze(0))
            return x, (torch.stack(hs), torch.stack(cs))

    # ------------------------------------------------------------------ training
    def forward(
        self,
        clips: Tensor,
        maps: Tensor | None = None,
        state: LSTMState | None = None,
        speed: Tensor | None = None,
    ) -> Tensor:
        """(B, T, 3, H, W) clips, (B, 2, H, W) maps (one camera per clip), (B, T) speed in m/s
        (``speed_input``) -> (B, T) degrees."""
        b, t = clips.shape[:2]
        feats = self.encode(clips.flatten(0, 1), maps).view(b, t, -1)
        return self.temporal(self.with_speed(feats, speed), state)[0]

    # ------------------------------------------------------------------ deployment
    def step(
        self,
        frame: Tensor,
        maps: Tensor | None = None,
        state: LSTMState | None = None,
        speed: Tensor | None = None,
    ) -> tuple[Tensor, LSTMState]:
        """One frame per stream: (B, 3, H, W), (B,) speed (``speed_input``) -> ((B,) degrees,
        new state)."""
        out, state = self.lstm_step(self.with_speed(self.encode(frame, maps), speed), state)
        with _float32(frame):
            return self.head(out).squeeze(-1) * self.output_scale_deg, state

    # ------------------------------------------------------------------ evaluation
    @torch.no_grad()
    def predict_sequence(
        self,
        frames: Tensor,
        maps: Tensor | None = None,
        context: int | None = 16,
        chunk: int = 256,
        speed: Tensor | None = None,
    ) -> Tensor:
        """Causal predictions (T,) in degrees for one sequence of frames (T, 3, H, W).

        ``maps`` is the sequence camera's (2, H, W) map, ``speed`` its (T,) speed in m/s (a
        network with ``speed_input``). Every frame is encoded exactly once.
        """
        n = frames.shape[0]
        if n == 0:
            return frames.new_zeros(0, dtype=torch.float32)
        cam = None if maps is None else maps.unsqueeze(0)
        feats = torch.cat(
            [self.encode(frames[i : i + chunk], cam) for i in range(0, n, chunk)], dim=0
        )
        return self.predict_from_features(self.with_speed(feats, speed), context, chunk)

    def predict_from_features(
        self, feats: Tensor, context: int | None = 16, chunk: int = 256
    ) -> Tensor:
        """Causal predictions (T,) from per-frame features (T, F) of one sequence (the speed
        joined already: ``with_speed``)."""
        n = feats.shape[0]
        if context is None or n <= context:
            return self.temporal(feats.unsqueeze(0))[0][0]
        if context < 1:
            raise ConfigError(f"context={context} must be >= 1 or None", "context")
        # Frames 0..context-2 have less history than the window: one pass from a zero state.
        head = self.temporal(feats[: context - 1].unsqueeze(0))[0][0]
        windows = feats.unfold(0, context, 1).permute(0, 2, 1)  # (n-context+1, context, F)
        tail = [
            self.temporal(windows[i : i + chunk])[0][:, -1]
            for i in range(0, windows.shape[0], chunk)
        ]
        return torch.cat([head, *tail])
