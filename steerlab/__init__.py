"""steerlab: end-to-end steering models (PilotNet + LSTM, pixel-wise orientations) as experiments.

Steering angles are in degrees everywhere inside steerlab.
"""

import os

from omegaconf import OmegaConf

__version__ = "0.1.0"


def project_root() -> str:
    """Where ``outputs/`` goes: ``$STEERLAB_ROOT``, else the current directory.

    Registered as the config resolver ``${steerlab_root:}``: unlike ``${hydra:runtime.cwd}`` it
    also resolves where Hydra has no run yet (the sweep folder of a multirun).
    """
    return os.environ.get("STEERLAB_ROOT") or os.getcwd()


if not OmegaConf.has_resolver("steerlab_root"):
    OmegaConf.register_new_resolver("steerlab_root", project_root)
