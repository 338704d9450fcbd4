"""One shape for every command's ``main``: the command line is checked (``steerlab.cli.argv``:
Hydra's flags, every config group's chosen option, the optional groups included), Hydra
composes the command's config from ``CONF_DIR`` (its composition errors are made one line,
``steerlab.cli.composition``), the composed config is checked (``steerlab.cli.schema``), the
command's ``run(cfg)`` does the work, and an error the user can act on leaves as one
``steerlab: error:`` line with exit code 2 (``errors.exit_on_user_error``).

    @command("drive")
    def main(cfg: DictConfig) -> None: ...

``main()`` is then the console script and ``python -m`` entry point; ``main.run(cfg)`` calls
the command on a config composed elsewhere (tests, notebooks) without Hydra's run.

In a multirun every job's config is checked the same way; before any job runs, the multirun's
first Hydra callback has composed every job (and checked a search space against the schema:
``steerlab.cli.sweep_check``). A command that records failed jobs
and lets the sweep go on passes ``job_failed``: in a multirun, an exception of a job (of the
check or of ``run``) goes to ``job_failed(cfg, exc)``, whose return value is the job's (it
re-raises what must stop the sweep); without it the first refused job ends the sweep, exit 2.
"""

from __future__ import annotations

import errno
import functools
import importlib
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import hydra
from hydra.core.plugins import Plugins
from omegaconf import DictConfig

from steerlab import CONF_DIR, project_root
from steerlab.cli import schema
from steerlab.cli.argv import check_command_line, quote_plain_values
from steerlab.cli.composition import hydra_errors_as_user_errors
from steerlab.errors import ConfigError, describe_os_error, exit_on_user_error


def check_config(cfg: DictConfig, config_name: str) -> None:
    """The typed checks of ``config_name``'s composed config (``steerlab.cli.schema``)."""
    schema.check(cfg, config_name)


def command(
    config_name: str,
    *,
    user_errors: tuple[type[BaseException], ...] = (),
    rewrite_argv: Callable[[Sequence[str]], list[str]] | None = None,
    config_dir: Path | None = None,
    job_failed: Callable[[DictConfig, Exception], Any] | None = None,
    plugins: Sequence[str] = (),
) -> Callable[[Callable[[DictConfig], Any]], Callable[[], Any]]:
    """Turn ``run(cfg)`` into the command ``main()`` composing ``conf/<config_name>.yaml``.

    ``user_errors``: further exception types whose message is the whole story (printed as one
    line, exit 2). ``rewrite_argv``: checks (and may rewrite) the command line before Hydra
    parses it; a ``ConfigError`` it raises is the user's. ``config_dir``: another folder than
    ``CONF_DIR`` to compose from (a command whose options must not meet the training groups).
    ``job_failed``: what becomes of a failed multirun job (see the module docstring).
    ``plugins``: Hydra plugin classes (``module.Class``) of steerlab's own that the command's
    configs may name (``register_plugins``).
    """

    def wrap(run: Callable[[DictConfig], Any]) -> Callable[[], Any]:
        @hydra.main(
            version_base="1.3", config_path=str(config_dir or CONF_DIR), config_name=config_name
        )
        def task(cfg: DictConfig) -> Any:
            if job_failed is not None and _in_multirun():
                try:
                    check_config(cfg, config_name)
                    return run(cfg)
                except Exception as exc:
                    return job_failed(cfg, exc)
            with exit_on_user_error(*user_errors):
                check_config(cfg, config_name)
                return run(cfg)

        @functools.wraps(run)
        def main() -> Any:
            register_plugins(plugins)
            with exit_on_user_error(*user_errors):
                argv = quote_plain_values(sys.argv[1:])  # paths with any letters, as they are
                if rewrite_argv is not None:
                    argv = rewrite_argv(argv)
                check_command_line(argv, config_name, Path(config_dir or CONF_DIR))
                check_outputs_writable(argv)
                sys.argv = [sys.argv[0], *argv]
            with hydra_errors_as_user_errors(config_name):
                return task()

        main.run = run  # type: ignore[attr-defined]
        main.config_name = config_name  # type: ignore[attr-defined]
        main.config_dir = Path(config_dir or CONF_DIR)  # type: ignore[attr-defined]
        return main

    return wrap


def check_outputs_writable(argv: Sequence[str]) -> None:
    """The folder every command writes its run folder into (``$STEERLAB_ROOT/outputs``, else
    ``./outputs``) must be writable, unless the command line places the run elsewhere: Hydra
    creates the run folder before a command runs, and its error is three chained tracebacks."""
    if any(a.startswith(("hydra.run.dir=", "hydra.sweep.dir=")) for a in argv):
        return
    outputs = Path(project_root()) / "outputs"
    try:
        outputs.mkdir(parents=True, exist_ok=True)
        if not os.access(outputs, os.W_OK):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(outputs))
    except OSError as exc:
        why = describe_os_error(exc)
        raise ConfigError(
            f"cannot write the outputs folder {outputs}: {why}; set STEERLAB_ROOT to a "
            "writable folder (its outputs/ holds the runs, data, caches and MLflow store)"
        ) from None


def register_plugins(names: Sequence[str]) -> None:
    """Register the Hydra plugin classes ``names`` (``module.Class`` in ``hydra_plugins``) with
    Hydra. Hydra finds plugins by listing the ``hydra_plugins`` package, which it cannot do for
    the part an editable install (``pip install -e .``: setuptools' import hooks) maps there,
    so they are registered by name (``Plugins.register``; nothing changes when the scan found
    them). One that is not installed (a checkout installed before it existed) is left out:
    Hydra names it if a config asks for it."""
    for name in names:
        module, _, cls = name.rpartition(".")
        try:
            plugin = getattr(importlib.import_module(module), cls)
        except ImportError:
            continue
        Plugins.instance().register(plugin)


def _in_multirun() -> bool:
    # only a command that records failed sweep jobs asks; runs.sweeps imports Lightning
    from steerlab.cli.hydra_runtime import in_multirun

    return in_multirun()
