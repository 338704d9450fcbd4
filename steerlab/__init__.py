"""steerlab: end-to-end steering models (PilotNet + LSTM, pixel-wise orientations) as experiments.

Steering angles are in degrees everywhere inside steerlab.
"""

import os
from pathlib import Path

from omegaconf import OmegaConf

__version__ = "0.1.0"


def project_root() -> str:
    """Where ``outputs/`` goes: ``$STEERLAB_ROOT``, else the current directory.

    Registered as the config resolver ``${steerlab_root:}``: unlike ``${hydra:runtime.cwd}`` it
    also resolves where Hydra has no run yet (the sweep folder of a multirun).
    """
    return absolute_path(os.environ.get("STEERLAB_ROOT") or os.getcwd())


def absolute_path(path: str) -> str:
    """``path`` with ``~`` expanded, made absolute (relative to the current directory).
    Registered as the config resolver ``${steerlab_path:...}``."""
    return str(Path(str(path)).expanduser().resolve())


if not OmegaConf.has_resolver("steerlab_root"):
    OmegaConf.register_new_resolver("steerlab_root", project_root)
if not OmegaConf.has_resolver("steerlab_path"):
    OmegaConf.register_new_resolver("steerlab_path", absolute_path)
