"""``python -m steerlab.calibrate images=DIR pattern=[9,6] out=FILE [output=json]``: camera
calibration from chessboard photos (``conf/calibrate.yaml``).

``pattern`` counts the board's **inner corners** per row and per column (where four squares
meet), not its squares: a board of 10 x 7 squares has ``pattern=[9,6]``. Photos that cannot be
decoded, show no complete board or differ in size from the first one used are skipped with
their reason. Writes the calibration YAML of steerlab's folder format (fx, fy, cx, cy, width,
height, distortion [k1, k2, p1, p2, k3]) plus ``rms_px``, ``boards_used`` and ``pattern``, and
prints a summary (``output=json``: one JSON object). The library is
``steerlab.data.chessboard`` (``calibrate_from_images``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, ListConfig, OmegaConf

from steerlab.cli.scaffold import command
from steerlab.data.chessboard import CalibrationResult, calibrate_from_images
from steerlab.errors import ConfigError, check_choice

OUTPUTS = ("text", "json")


def summary_text(result: CalibrationResult, out: Path) -> str:
    """What the command prints with ``output=text``."""
    i = result.intrinsics
    n_photos = len(result.used) + len(result.skipped)
    k = ", ".join(f"{x:.6g}" for x in result.distortion)
    lines = [f"skipped {p}: {reason}" for p, reason in result.skipped]
    lines += [
        f"used {len(result.used)} of {n_photos} photos "
        f"({result.pattern[0]}x{result.pattern[1]} inner corners, {i.width}x{i.height} px)",
        f"RMS reprojection error: {result.rms:.4f} px",
        f"intrinsics: fx={i.fx:.3f} fy={i.fy:.3f} cx={i.cx:.3f} cy={i.cy:.3f} (px)",
        f"distortion [k1, k2, p1, p2, k3]: [{k}]",
    ]
    if result.rms > 1.0:
        lines.append("warning: RMS above 1 px; look for blurred photos or a board that is not flat")
    lines.append(f"wrote {out}")
    return "\n".join(lines)


def summary_json(result: CalibrationResult, out: Path) -> str:
    """What the command prints with ``output=json``: one JSON object."""
    i = result.intrinsics
    return json.dumps(
        {
            "out": str(out),
            "width": i.width,
            "height": i.height,
            "fx": i.fx,
            "fy": i.fy,
            "cx": i.cx,
            "cy": i.cy,
            "distortion": [float(x) for x in result.distortion],
            "rms_px": result.rms,
            "boards_used": len(result.used),
            "skipped": [{"image": str(p), "reason": r} for p, r in result.skipped],
        }
    )


@command("calibrate")
def main(cfg: DictConfig) -> CalibrationResult:
    """Check the options, calibrate, write ``out``, print the summary."""
    for key in ("images", "out"):
        if OmegaConf.is_missing(cfg, key) or cfg[key] in (None, ""):
            raise ConfigError(
                f"{key} is required: python -m steerlab.calibrate images=DIR pattern=[9,6] out=FILE"
            )
    check_choice("output", cfg.output, OUTPUTS)
    pattern = cfg.pattern
    if isinstance(pattern, ListConfig):
        pattern = OmegaConf.to_container(pattern, resolve=True)
    images = Path(hydra.utils.to_absolute_path(str(cfg.images)))
    out = Path(hydra.utils.to_absolute_path(str(cfg.out)))
    if out.is_dir():
        raise ConfigError(f"out={out} is a folder; give a file, e.g. {out}/calibration.yaml")
    result = calibrate_from_images(
        images,
        pattern=pattern,
        square_size=cfg.square_size,
        progress=cfg.output == "text" and sys.stderr.isatty(),
    )
    result.write(out)
    print(summary_json(result, out) if cfg.output == "json" else summary_text(result, out))
    return result


if __name__ == "__main__":
    main()
