"""steerlab: end-to-end steering models (PilotNet + LSTM, pixel-wise orientations) as experiments.

Steering angles are in degrees everywhere inside steerlab.

The root package holds the facts every layer may read: the version, the config resolvers
(``${steerlab_root:}``, ``${steerlab_path:...}``) and where the Hydra configs are
(``CONF_DIR``, ``group_options``). It imports nothing of steerlab.
"""

import functools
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


_PACKAGE = Path(__file__).resolve().parent


@functools.cache
def find_conf_dir() -> Path:
    """Where every command finds its Hydra configs: ``steerlab/conf`` of an installed wheel
    (``setup.py`` maps the repository's ``conf/`` onto it), else the checkout's top-level
    ``conf/`` (an editable install or a checkout)."""
    for candidate in (_PACKAGE / "conf", _PACKAGE.parent / "conf"):
        if (candidate / "train.yaml").is_file():
            return candidate
    raise FileNotFoundError(
        f"steerlab's configs are missing: neither {_PACKAGE / 'conf'} (installed wheel) nor "
        f"{_PACKAGE.parent / 'conf'} (checkout) holds train.yaml; reinstall steerlab"
    )


def group_options(group: str, config_dir: Path | None = None) -> list[str]:
    """The options of config group ``group`` (``<config_dir>/<group>/*.yaml``; ``CONF_DIR`` by
    default), sorted; none for a group that has no folder there."""
    return sorted(p.stem for p in ((config_dir or find_conf_dir()) / group).glob("*.yaml"))


def __getattr__(name: str):
    # CONF_DIR is looked up on first use, so that importing the library in a notebook never
    # depends on the configs being installed.
    if name == "CONF_DIR":
        return find_conf_dir()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
