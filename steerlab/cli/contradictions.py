"""Options that each pass their type check but contradict each other: the run would do less
than it was asked without a word, or fail hours later. Checked after the types
(``steerlab.cli.schema.check``), on the config as plain Python, before any data or run:

- ``register_as=NAME`` needs a logged model: ``log_model=true``, ``test=true`` (the tested
  network is what is logged) and the MLflow logger;
- ``trainer.min_epochs`` above ``trainer.max_epochs``: Lightning stops at the maximum;
- ``closed_loop.video`` must be one of ``closed_loop.scenarios`` where the closed loop is
  driven (``closed_loop.enabled`` after training; always by ``drive`` and ``dagger``): else no
  episode of it is driven and the drive fails when it starts, after the training.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from steerlab.errors import ConfigError

Data = Mapping[str, Any]


def check_contradictions(data: Data, config_name: str) -> None:
    """Raise ``ConfigError`` for the first contradiction of ``config_name``'s ``data``."""
    for rule in RULES.get(config_name, ()):
        rule(data)


def register_needs_a_logged_model(data: Data) -> None:
    name = data.get("register_as")
    if name is None:
        return
    given = f"register_as={name!r} registers the run's logged model"
    if data.get("log_model") is False:
        raise ConfigError(
            f"{given}, but log_model=false logs none: set log_model=true or drop register_as",
            ("register_as", "log_model"),
        )
    if data.get("test") is False:
        raise ConfigError(
            f"{given}, but test=false logs none (the tested network is logged): set test=true "
            "or drop register_as",
            ("register_as", "test"),
        )
    loggers = data.get("logger")
    if isinstance(loggers, Mapping) and "mlflow" not in loggers:
        raise ConfigError(
            f"{given}, but without the MLflow logger (logger=mlflow) nothing is logged: "
            "set logger=mlflow or drop register_as",
            ("register_as", "logger"),
        )


def epochs_in_order(data: Data) -> None:
    trainer = data.get("trainer")
    if not isinstance(trainer, Mapping):
        return
    low, high = trainer.get("min_epochs"), trainer.get("max_epochs")
    if isinstance(low, int) and isinstance(high, int) and 0 < high < low:
        raise ConfigError(
            f"trainer.min_epochs={low} is more than trainer.max_epochs={high}: Lightning stops "
            "at the maximum; lower min_epochs or raise max_epochs",
            ("trainer.min_epochs", "trainer.max_epochs"),
        )


def video_is_driven(data: Data, *, always: bool = False) -> None:
    loop = data.get("closed_loop")
    if not isinstance(loop, Mapping) or not (always or loop.get("enabled") is True):
        return
    video, scenarios = loop.get("video"), loop.get("scenarios")
    if video is None or not isinstance(scenarios, list) or video in scenarios:
        return
    listed = ", ".join(str(s) for s in scenarios)
    raise ConfigError(
        f"closed_loop.video={video!r} is not one of closed_loop.scenarios [{listed}]: no "
        f"episode of it is driven; choose one of: {listed}, null (no video)",
        ("closed_loop.video", "closed_loop.scenarios"),
    )


def _driven(data: Data) -> None:
    video_is_driven(data, always=True)


TRAINING: tuple[Callable[[Data], None], ...] = (
    register_needs_a_logged_model,
    epochs_in_order,
    video_is_driven,
)
#: config name -> its rules
RULES: dict[str, tuple[Callable[[Data], None], ...]] = {
    "train": TRAINING,
    "dagger": (register_needs_a_logged_model, epochs_in_order, _driven),
    "drive": (_driven,),
}
