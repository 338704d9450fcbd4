"""What a command run in the test process leaves behind, put back: Hydra's global state
(``GlobalHydra``, ``HydraConfig``), the logging configuration Hydra's job logging installs, the
environment and the random number generators a run seeds.

A command's ``main()`` is written for a process of its own; ``process_state()`` around a call
lets the next test start from the same state whatever ran before it.
"""

from __future__ import annotations

import logging
import os
import random
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig


def clear_hydra() -> None:
    """No initialized Hydra and no current run config (what a fresh process has)."""
    GlobalHydra.instance().clear()
    HydraConfig.instance().cfg = None


def _loggers() -> dict[str, logging.Logger]:
    named = {
        name: logger
        for name, logger in logging.root.manager.loggerDict.items()
        if isinstance(logger, logging.Logger)
    }
    return {"": logging.getLogger(), **named}


def _state(logger: logging.Logger) -> tuple:
    return logger.level, tuple(logger.handlers), logger.propagate, logger.disabled


@contextmanager
def logging_state() -> Iterator[None]:
    """Every logger's level, handlers, propagation and ``disabled`` flag as they were; the
    handlers added inside (Hydra's console and ``<job>.log`` file handlers) closed. A logger made
    inside is a library's, set up by its first import (SQLAlchemy's ``sqlalchemy`` at WARNING,
    MLflow's with its console handler): it stays as the import left it, as in a process of its
    own, where the import happens once. (Only the loggers that changed are touched: ``setLevel``
    clears every logger's cache.)"""
    saved = {name: _state(lg) for name, lg in _loggers().items()}
    known = {h for state in saved.values() for h in state[1]}
    try:
        yield
    finally:
        for name, logger in _loggers().items():
            state = saved.get(name)
            if state is None or _state(logger) == state:
                continue
            for handler in set(logger.handlers) - known:
                handler.close()
            level, handlers, logger.propagate, logger.disabled = state
            logger.handlers[:] = handlers
            if logger.level != level:
                logger.setLevel(level)


@contextmanager
def console_handlers_on_stderr() -> Iterator[None]:
    """The console handlers libraries attached to their loggers when imported (Lightning's,
    MLflow's: plain ``StreamHandler``s, made for the process's stderr) write to the current
    ``sys.stderr`` (a test's capture) inside, as they would in a process of the command's own;
    outside they write where they wrote before."""
    handlers = {
        h
        for lg in _loggers().values()
        for h in lg.handlers
        if type(h) is logging.StreamHandler  # not a file handler, not pytest's capture
    }
    before = {h: h.stream for h in handlers}
    # assigned, not ``setStream``: that flushes the old stream, which may be an ended test's
    # closed capture (a StreamHandler flushes after every record anyway)
    for handler in handlers:
        handler.stream = sys.stderr
    try:
        yield
    finally:
        for handler, stream in before.items():
            handler.stream = stream


@contextmanager
def rng_state() -> Iterator[None]:
    """Python's, NumPy's and torch's global generators and torch's thread count as they were
    (a training run seeds them: ``seed_everything``, ``compute.threads``)."""
    py, npy, th = random.getstate(), np.random.get_state(), torch.get_rng_state()
    threads = torch.get_num_threads()
    try:
        yield
    finally:
        random.setstate(py)
        np.random.set_state(npy)
        torch.set_rng_state(th)
        if torch.get_num_threads() != threads:
            torch.set_num_threads(threads)


@contextmanager
def environment() -> Iterator[None]:
    """``os.environ`` as it was (Lightning's ``seed_everything`` sets ``PL_GLOBAL_SEED``)."""
    saved = dict(os.environ)
    try:
        yield
    finally:
        for key in set(os.environ) - set(saved):
            del os.environ[key]
        os.environ.update(saved)


@contextmanager
def process_state() -> Iterator[None]:
    """Hydra cleared before and after; logging, the environment and the generators restored."""
    clear_hydra()
    try:
        with logging_state(), environment(), rng_state():
            yield
    finally:
        clear_hydra()
