"""Where every command finds its Hydra configs.

The configs live in the repository's top-level ``conf/``. A wheel ships the same files inside
the package as ``steerlab/conf`` (``setup.py`` maps the one onto the other), so a
non-editable install finds them beside the code; an editable install or a checkout finds the
repository's ``conf/``.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]


def find_conf_dir() -> Path:
    """``steerlab/conf`` of an installed wheel, else the checkout's top-level ``conf/``."""
    for candidate in (_PACKAGE / "conf", _PACKAGE.parent / "conf"):
        if (candidate / "train.yaml").is_file():
            return candidate
    raise FileNotFoundError(
        f"steerlab's configs are missing: neither {_PACKAGE / 'conf'} (installed wheel) nor "
        f"{_PACKAGE.parent / 'conf'} (checkout) holds train.yaml; reinstall steerlab"
    )


CONF_DIR = find_conf_dir()


def group_options(group: str) -> list[str]:
    """The options of config group ``group`` (``conf/<group>/*.yaml``), sorted."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
