"""Where a library error's parameter lives in the config: ``config_scope``.

Library classes raise ``ConfigError``s that name their own parameters (``lstm_hidden=-1 must
be >= 1``, ``ConfigError.keys``). A command builds them from config nodes, so it says which node
each parameter came from, and the message leaves naming the config key::

    with config_scope("model.net", fusion="fusion.at", input_height="data.height"):
        net = SteeringNet(**cfg.model.net, fusion=cfg.fusion.at, input_height=cfg.data.height)
    # steerlab: error: model.net.lstm_hidden=-1 must be >= 1

A class that builds parts from its own parameters names them with their dotted path
(``SteeringModule(net=...)`` raising ``net.lstm_hidden=...``, via ``steerlab.errors.key_scope``);
``parts`` then places those (``config_scope(parts={"net": "model.net", "loss": "loss"})``).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager

from steerlab.errors import key_scope


@contextmanager
def config_scope(
    node: str = "", parts: Mapping[str, str] | None = None, **params: str
) -> Iterator[None]:
    """Rename the keys of a ``ConfigError`` raised inside to config keys: a parameter named in
    ``params`` (``fusion="fusion.at"``) or ``parts`` (dotted: ``{"net.fusion": "fusion.at"}``)
    by its entry (the longest matching one), every other one put under ``node``."""
    with key_scope({"": node, **(parts or {}), **params}):
        yield
