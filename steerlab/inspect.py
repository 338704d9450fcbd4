"""Data set inspector: what a reader finds in a data set, and everything wrong with it.

Command line (Hydra, ``conf/inspect.yaml``)::

    python -m steerlab.inspect dataset=NAME dataset.root=PATH [output=json] [check_images=false]

Prints per split (train, val, test) the sequences, frames and steering statistics in degrees,
the camera of the first sequence as the network sees it (after ``dataset.crop`` and the resize
to ``data.width`` x ``data.height``), and every problem (``file[:line]: message``); writes the
per-split steering histogram to ``histogram`` (a PNG). Problems in the data never stop it (exit
code 0); only a bad option or an unknown data set does (``steerlab: error: ...``, exit code 2).

``output=json`` prints exactly one JSON object on stdout (anything else goes to stderr); its
keys are documented in ``steerlab.data.inspection``, the library behind this command.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from steerlab.catalog.datasets import source_from_config
from steerlab.cli.scaffold import command
from steerlab.data.inspection import (
    format_json,
    format_text,
    read_source,
    summarise,
    write_histogram,
)
from steerlab.errors import config_scope


@command("inspect")
def main(cfg: DictConfig) -> dict:
    """The command: inspect the data set, write the histogram, print the summary (the options'
    types and ranges are checked before, ``steerlab.cli.schema``)."""
    as_json = cfg.output == "json"
    # in JSON mode stdout carries the JSON object alone: whatever else is printed goes to stderr
    quiet = contextlib.redirect_stdout(sys.stderr) if as_json else contextlib.nullcontext()
    with quiet:
        source = source_from_config(OmegaConf.to_container(cfg.dataset, resolve=True))
        progress = source.progress and sys.stderr.isatty()
        with config_scope("dataset"):
            scan, image_problems = read_source(source, cfg.check_images, progress=progress)
        with config_scope("data"):
            summary = summarise(
                scan, cfg.data.height, cfg.data.width, image_problems, dataset=source.name
            )
        histogram = None
        if cfg.histogram not in (None, ""):
            out = Path(hydra.utils.to_absolute_path(str(cfg.histogram)))
            with config_scope(out="histogram"):
                histogram = write_histogram(scan, out, title=f"{source.name}: steering per split")
        if as_json:
            print(f"histogram: {histogram or 'none (no labels)'}")  # to stderr
    print(format_json(summary) if as_json else format_text(summary, histogram))
    return summary


if __name__ == "__main__":
    main()
