"""PilotNet feature encoder with optional pixel-wise orientation fusion.

Layers (VALID padding): conv1 24@5x5/2, conv2 36@5x5/2, conv3 48@5x5/2, conv4 64@3x3/1,
conv5 64@3x3/1, then (paper) FC 1024. For a 66x200 input the feature maps are conv1 31x98,
conv2 14x47, conv3 5x22, conv4 3x20, conv5 1x18.

``fusion`` says where the two orientation channels (HA, VA) join:
* ``none``: RGB only;
* ``input``: concatenated to the RGB input (5 channels into conv1);
* ``conv1`` ... ``conv5``: resized to that layer's output and concatenated to it, so the next
  layer (conv5: the FC / flattened features) sees 2 extra channels.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from steerlab.errors import ConfigError, check_choice, key_scope

FUSIONS = ("none", "input", "conv1", "conv2", "conv3", "conv4", "conv5")
ACTIVATIONS = {"relu": nn.ReLU, "elu": nn.ELU}
INITS = ("kaiming", "torch")
#: (out_channels, kernel, stride) of conv1..conv5.
CONV_LAYERS = ((24, 5, 2), (36, 5, 2), (48, 5, 2), (64, 3, 1), (64, 3, 1))
ORIENTATION_CHANNELS = 2


def conv_output_sizes(height: int, width: int) -> list[tuple[int, int]]:
    """(H, W) after each of conv1..conv5 for an input of ``height`` x ``width`` (VALID)."""
    sizes = []
    h, w = height, width
    for _, k, s in CONV_LAYERS:
        h, w = (h - k) // s + 1, (w - k) // s + 1
        if h < 1 or w < 1:
            raise ConfigError(
                f"height x width = {height}x{width} is too small for PilotNet's five "
                "VALID convolutions (the paper uses 66x200)",
                ("height", "width"),
            )
        sizes.append((h, w))
    return sizes


@dataclass(frozen=True)
class EncoderConfig:
    """The options of ``PilotNetEncoder`` (and the encoder options of ``SteeringNet``), their
    one home. ``fusion``: where the orientation maps join (``FUSIONS``, module docstring);
    ``input_height`` x ``input_width``: the network's input; ``batch_norm``: BN after each conv
    (then without bias); ``activation``: ``ACTIVATIONS``; ``fc_dim``: width of the FC layer
    (None: the flattened conv5 features are the output); ``dropout``: before (and after) the
    FC layer, in [0, 1); ``init``: ``INITS``. Checked when the encoder is built."""

    fusion: str = "none"
    input_height: int = 66
    input_width: int = 200
    batch_norm: bool = False
    activation: str = "relu"
    fc_dim: int | None = 1024
    dropout: float = 0.0
    init: str = "kaiming"


class PilotNetEncoder(nn.Module):
    """Per-frame features of a (N, 3, H, W) image batch in [0, 255] (uint8 or float).

    Built from an ``EncoderConfig`` or its options as keywords (``PilotNetEncoder(fusion=
    "input")``; keywords replace the config's values). ``batch_norm=True, fc_dim=None`` is the
    authors' released variant (BN + ReLU after each conv, no FC 1024). ``init="kaiming"``
    (default) uses He initialisation; ``"torch"`` keeps PyTorch's default layer
    initialisation. Pixel values are normalised inside the network as ``x / 127.5 - 1``;
    orientation maps come already normalised (``steerlab.data.camera``).
    """

    def __init__(self, config: EncoderConfig | None = None, /, **options: Any) -> None:
        super().__init__()
        config = replace(config or EncoderConfig(), **options)
        self.config = config
        check_choice("fusion", config.fusion, FUSIONS)
        check_choice("activation", config.activation, ACTIVATIONS)
        check_choice("init", config.init, INITS)
        if not 0.0 <= config.dropout < 1.0:
            raise ConfigError(f"dropout={config.dropout} must be in [0, 1)", "dropout")
        self.fusion = config.fusion
        self.input_size = (config.input_height, config.input_width)
        self.fuse_after = FUSIONS.index(config.fusion) - 1  # -1: none, 0: input, k: after conv k
        with key_scope({"height": "input_height", "width": "input_width"}):
            self.sizes = conv_output_sizes(config.input_height, config.input_width)
        self._build(config)
        if config.init == "kaiming":
            self._kaiming_init()

    def _build(self, config: EncoderConfig) -> None:
        """conv1..conv5 (the maps' channels added where they join) and the head."""
        batch_norm, fc_dim, dropout = config.batch_norm, config.fc_dim, config.dropout
        act = ACTIVATIONS[config.activation]
        self.convs = nn.ModuleList()
        in_ch = 3
        for i, (out_ch, k, s) in enumerate(CONV_LAYERS):
            if self.fuse_after == i:  # maps join this layer's input
                in_ch += ORIENTATION_CHANNELS
            layers: list[nn.Module] = [nn.Conv2d(in_ch, out_ch, k, stride=s, bias=not batch_norm)]
            if batch_norm:
                layers.append(nn.BatchNorm2d(out_ch))
            layers.append(act())
            self.convs.append(nn.Sequential(*layers))
            in_ch = out_ch
        if self.fuse_after == 5:
            in_ch += ORIENTATION_CHANNELS
        h5, w5 = self.sizes[-1]
        flat = in_ch * h5 * w5
        head: list[nn.Module] = [nn.Flatten()]
        if dropout:
            head.append(nn.Dropout(dropout))
        if fc_dim:
            head += [nn.Linear(flat, fc_dim), act()]
            if dropout:
                head.append(nn.Dropout(dropout))
        self.head = nn.Sequential(*head)
        self.feature_dim = fc_dim or flat

    def _kaiming_init(self) -> None:
        """He initialisation (fan-in, ReLU gain), zero biases.

        PyTorch's default layer initialisation shrinks the activations of this un-normalised
        stack by about 15x over conv1..FC, so features of different frames start almost
        identical and the network first learns to predict a constant.
        """
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    @property
    def uses_orientations(self) -> bool:
        return self.fusion != "none"

    def forward(self, images: Tensor, maps: Tensor | None = None) -> Tensor:
        """Features (N, feature_dim) of ``images`` (N, 3, H, W).

        ``maps`` (M, 2, H, W) are the orientation maps of M cameras, frames grouped by camera:
        frames ``[i*N/M, (i+1)*N/M)`` use map ``i`` (M = N for one map per frame; M = batch size
        for a clip batch). Each map is resized once, not once per frame.

        Concatenating the maps before a convolution is computed without building the
        concatenated tensor: the layer is linear in its input channels, so
        ``conv(cat(x, m)) = conv_x(x) + conv_m(m)``, and the map term is computed once per
        camera and broadcast over its frames (same weights, same result, less work).
        """
        if images.shape[-2:] != self.input_size:
            raise ValueError(
                f"images are {tuple(images.shape[-2:])} (H, W); the encoder was built for "
                f"{self.input_size}"
            )
        x = images.float() / 127.5 - 1.0
        if self.uses_orientations:
            if maps is None:
                raise ValueError(f"fusion={self.fusion!r} needs orientation maps")
            if x.shape[0] % maps.shape[0]:
                raise ValueError(f"{x.shape[0]} frames do not group into {maps.shape[0]} maps")
            maps = maps.to(x.dtype)
            repeat = x.shape[0] // maps.shape[0]
        for i, block in enumerate(self.convs):
            if self.fuse_after == i:
                m = self._resized(maps, x)
                if repeat == 1:  # one map per frame: nothing to share, the plain concatenation
                    x = block(torch.cat([x, m], dim=1))
                else:
                    x = self._fused_block(block, x, m, repeat)
            else:
                x = block(x)
        if self.fuse_after == 5:
            m = self._resized(maps, x)
            x = torch.cat([x, m.repeat_interleave(repeat, dim=0) if repeat > 1 else m], dim=1)
        return self.head(x)

    @staticmethod
    def _resized(maps: Tensor, x: Tensor) -> Tensor:
        """The maps at the spatial size of the feature map ``x`` (bilinear, pixel centres)."""
        if maps.shape[-2:] == x.shape[-2:]:
            return maps
        return F.interpolate(maps, size=x.shape[-2:], mode="bilinear", align_corners=False)

    @staticmethod
    def _fused_block(block: nn.Sequential, x: Tensor, maps: Tensor, repeat: int) -> Tensor:
        """``block(cat(x, maps per frame))`` with the maps' share of the conv once per camera."""
        conv = block[0]
        c = x.shape[1]
        y = F.conv2d(x, conv.weight[:, :c], conv.bias, conv.stride)
        ym = F.conv2d(maps, conv.weight[:, c:], None, conv.stride)  # (M, out, h, w)
        y = (y.view(ym.shape[0], repeat, *y.shape[1:]) + ym.unsqueeze(1)).view(y.shape)
        for layer in block[1:]:
            y = layer(y)
        return y
