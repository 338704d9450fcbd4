"""Typed checks of composed configs: a wrongly typed or out-of-range value stops with one
line naming the key, the value and what is expected, before any data is generated or MLflow
run is opened. (Filled in by the typed-config work; the scaffold already calls ``check``.)"""

from __future__ import annotations

from omegaconf import DictConfig


def check(cfg: DictConfig, config_name: str) -> None:
    """Raise ``ConfigError`` for the first value of ``cfg`` that its schema refuses."""
    return None
