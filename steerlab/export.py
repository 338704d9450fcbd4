"""``python -m steerlab.export ckpt=PATH [formats=[onnx]]``: a trained network as ONNX and
TorchScript files.

Writes ``steering_step.*`` (one frame per call, the LSTM state an input and an output: the
streaming step's module) and ``steering_clip.*`` (whole clips) into the run folder, checks each
file against PyTorch (the largest difference in degrees, at most ``tolerance_deg``) and writes
``export.json`` (input names, shapes, the checkpoint's preprocessing). The library is
``steerlab.inference.export`` (``export_checkpoint``); its docstring describes the inputs.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from steerlab.cli.scaffold import command
from steerlab.inference.export import export_checkpoint


@command("export")
def main(cfg: DictConfig) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    formats = OmegaConf.to_container(cfg.formats, resolve=True)
    report = export_checkpoint(cfg.ckpt, cfg.paths.output_dir, formats, cfg.tolerance_deg)
    out = Path(cfg.paths.output_dir)
    for fmt, info in report["files"].items():
        worst = max(info["max_error_deg"].values())
        print(f"{fmt:12s} {out / info['step']}  {out / info['clip']}  max |error| {worst:.2e} deg")
    print(f"report: {out / 'export.json'}")


if __name__ == "__main__":
    main()
