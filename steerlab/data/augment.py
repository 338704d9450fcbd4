"""Training-clip augmentation: horizontal mirroring with negated steering, brightness jitter.

A mirrored clip is what a mirrored camera would record in a mirrored world: the frames are
flipped left-right, every steering angle changes sign, and the orientation maps become those
of the mirrored camera (HA of pixel u is minus the original HA of pixel W-1-u; VA is unchanged
by the flip). Maps are mirrored in radians, before their normalisation, so both ``scale`` and
``minmax`` normalisations stay correct.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from steerlab.errors import ConfigError


def mirror_orientation_maps(maps_rad: np.ndarray) -> np.ndarray:
    """(2, H, W) radians -> the maps of the left-right mirrored camera."""
    out = maps_rad[:, :, ::-1].copy()
    out[0] = -out[0]
    return out


@dataclass(frozen=True)
class ClipAugment:
    """``flip_prob``: chance a clip is mirrored; ``brightness``: pixel values of a clip are
    scaled by a factor drawn from [1 - brightness, 1 + brightness]."""

    flip_prob: float = 0.0
    brightness: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.flip_prob <= 1.0:
            raise ConfigError(f"flip_prob={self.flip_prob} must be in [0, 1]", "flip_prob")
        if not 0.0 <= self.brightness < 1.0:
            raise ConfigError(f"brightness={self.brightness} must be in [0, 1)", "brightness")

    @property
    def active(self) -> bool:
        return self.flip_prob > 0 or self.brightness > 0

    def draw_flip(self) -> bool:
        return self.flip_prob > 0 and bool(torch.rand(()) < self.flip_prob)

    def apply(
        self, frames: np.ndarray, target: np.ndarray, flip: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """Augment one clip: frames (T, 3, H, W) uint8, target (T,) degrees."""
        if flip:
            frames = frames[..., ::-1]
            target = -target
        if self.brightness > 0:
            factor = 1.0 + self.brightness * (2.0 * float(torch.rand(())) - 1.0)
            frames = np.clip(frames.astype(np.float32) * factor, 0, 255).astype(np.uint8)
        return np.ascontiguousarray(frames), target
