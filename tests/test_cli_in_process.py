"""The in-process runner (``helpers.commands.run_main``) the fast command-line tests use gives
what the real command line gives: the same exit code, stdout and stderr as ``python -m
steerlab.<command>`` in a subprocess, for a refusal of each command (a Hydra composition error,
made one line, included) and Hydra's ``--cfg job``; and the test process is in the same state
after a call as before."""

from __future__ import annotations

import logging
import os
import re

import pytest
import torch
from helpers.commands import run_command, run_main
from helpers.process_state import logging_state
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig

#: one case per way a command's main() can end (refused before or while composing, refused by
#: the schema, a multirun with failed jobs, each other command, a clean exit); the refusals
#: themselves are tested in process (test_command_errors.py, test_config_schema.py)
CASES = [
    ("train", ["loss=huber"]),  # a group option there is no file of: before Hydra composes
    ("train", ["data.sampling.powr=2"]),  # Hydra's composition error, as one line
    ("train", ["trainer.max_epochs=abc"]),  # refused before the default run's data
    ("train", ["-m", "debug=smoke", "model.optimizer.lr=0,abc"]),  # failed jobs in MLflow
    ("inspect", ["dataset=nosuch"]),
    ("calibrate", ["out=cal.yaml"]),
    ("drive", []),
    ("export", ["ckpt={tmp}/none.ckpt"]),
    ("predict", ["source={tmp}/none.mp4"]),
    ("report", ["experiment=table9"]),
    ("report", ["experiment=table2", "dataset=livi,pandora", "--cfg", "job"]),  # exit code 0
]


@pytest.mark.slow  # a subprocess per case (a fresh interpreter imports torch, Lightning, MLflow)
@pytest.mark.parametrize(("command", "args"), CASES, ids=[f"{c}:{' '.join(a)}" for c, a in CASES])
def test_in_process_run_is_the_command_line(command, args, tmp_path, monkeypatch, capfd):
    (tmp_path / "not_a_folder").write_text("")
    args = [a.format(tmp=tmp_path) for a in args]
    real = run_command(command, tmp_path / "sub", *args)
    here = run_main(command, tmp_path / "here", *args, monkeypatch=monkeypatch, capfd=capfd)
    assert here.returncode == real.returncode
    for ours, theirs in ((here.stdout, real.stdout), (here.stderr, real.stderr)):
        theirs = theirs.replace(str(tmp_path / "sub"), str(tmp_path / "here"))
        assert _no_clock(ours) == _no_clock(theirs)


def _no_clock(text: str) -> str:
    """``text`` without times (the run folders' ``${now:...}``, Hydra's and MLflow's log
    stamps): the two runs' seconds differ."""
    return re.sub(r"\d{4}[-/]\d\d[-/]\d\d[ _]\d\d[:-]\d\d[:-]\d\d(,\d{3})?", "<now>", text)


def test_a_run_leaves_the_process_as_it_found_it(tmp_path, monkeypatch, capfd):
    root = logging.getLogger()
    before = (list(root.handlers), root.level, torch.get_rng_state(), dict(os.environ))
    # a run that gets as far as the data: Hydra's job logging, seeding, a run folder
    proc = run_main(
        "train",
        tmp_path,
        "debug=smoke",
        "dataset=folder",
        f"dataset.root={tmp_path / 'nowhere'}",
        monkeypatch=monkeypatch,
        capfd=capfd,
    )
    assert proc.returncode == 2, proc.stderr
    assert not GlobalHydra.instance().is_initialized() and HydraConfig.instance().cfg is None
    after = (list(root.handlers), root.level, torch.get_rng_state(), dict(os.environ))
    assert after[:2] == before[:2] and torch.equal(after[2], before[2])
    monkeypatch.undo()
    assert dict(os.environ) == before[3]


def test_a_library_logger_made_inside_a_run_keeps_its_import_time_setup():
    """SQLAlchemy sets its ``sqlalchemy`` logger to WARNING when first imported, which may be
    inside a command's run; put back to a new logger's NOTSET it would inherit the root's INFO
    and print its mapper set-up through Hydra's console handler in a later run."""
    name = "steerlab_test_library_made_inside"
    assert name not in logging.root.manager.loggerDict
    root_level = logging.getLogger().level
    with logging_state():
        logging.getLogger(name).setLevel(logging.WARNING)
        logging.getLogger().setLevel(root_level + 1)  # what a run's job logging changes
    assert logging.getLogger(name).level == logging.WARNING
    assert logging.getLogger().level == root_level
