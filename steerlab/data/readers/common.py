"""What every reader shares: numeric folder order, label parsing that records problems instead of
raising, timestamp checks, ratio splits, and the intrinsics of uncalibrated data sets."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path

import numpy as np

from steerlab.data.calibration import read_calibration
from steerlab.data.camera import Intrinsics
from steerlab.data.problems import DatasetScan, Problem
from steerlab.data.sequence import SPLITS, Sequence, split_by_ratio
from steerlab.errors import ConfigError, DataError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")


def natural_key(name: str) -> tuple:
    """Sort key that puts integer names in numeric order ("9" before "10"), others after."""
    return (0, int(name), "") if name.isdigit() else (1, 0, name)


def subdirs(folder: Path) -> list[Path]:
    """Sub-folders of ``folder`` in numeric-then-name order (hidden ones skipped)."""
    return sorted(
        (p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")),
        key=lambda p: natural_key(p.name),
    )


def numbered_images(folder: Path) -> dict[int, Path]:
    """``{n: path}`` of the images ``<n>.<ext>`` in ``folder`` (``0.jpg``, ``00000012.png``)."""
    out: dict[int, Path] = {}
    if folder.is_dir():
        for p in folder.iterdir():
            if p.suffix.lower() in IMAGE_SUFFIXES and p.stem.isdigit():
                out[int(p.stem)] = p
    return out


class LabelParser:
    """Parses numbers of one sequence's label file, recording a ``Problem`` per bad value."""

    def __init__(self, path: Path, sequence: str, problems: list[Problem]) -> None:
        self.path, self.sequence, self.problems = path, sequence, problems

    def problem(self, message: str, line: int | None = None, frames: Iterable[int] | None = None):
        self.problems.append(
            Problem(
                str(self.path),
                message,
                line,
                self.sequence,
                None if frames is None else tuple(int(f) for f in frames),
            )
        )

    def number(self, text: str, column: str, line: int, frame: int) -> float:
        """``float(text)``, or NaN with a problem if it is not a finite number."""
        try:
            value = float(text)
        except (TypeError, ValueError):
            self.problem(f"{column} {text!r} is not a number", line, [frame])
            return math.nan
        if not math.isfinite(value):
            self.problem(f"{column} is {text!r}, not a finite number", line, [frame])
            return math.nan
        return value

    def timestamps(self, stamps: np.ndarray, lines: list[int], column: str) -> None:
        """A problem for every frame whose timestamp repeats or goes back in time."""
        seen: dict[float, int] = {}
        latest = -math.inf
        for i, t in enumerate(stamps):
            if not math.isfinite(t):
                continue
            if t in seen:
                self.problem(
                    f"duplicate {column} {t:.9g} (also at line {lines[seen[t]]})", lines[i], [i]
                )
                continue
            if t < latest:
                self.problem(f"{column} {t:.9g} goes back in time", lines[i], [i])
            seen[t] = i
            latest = max(latest, t)


def file_problem(path: Path, exc: Exception, sequence: str | None) -> Problem:
    """A reader error about ``path`` (whose message starts with the path) as a ``Problem``."""
    text, prefix = str(exc), f"{path}: "
    message = text[len(prefix) :] if text.startswith(prefix) else text
    return Problem(str(path), message, None, sequence)


def hfov_intrinsics(hfov_deg: float, width: int, height: int) -> Intrinsics:
    """The released LiVi-Set code's assumption for an uncalibrated camera: square pixels, principal
    point at ``(width / 2, height / 2)``, ``fx = (width / 2) / tan(hfov / 2)``."""
    if not 0 < float(hfov_deg) < 180:
        raise ConfigError(f"hfov_deg={hfov_deg} must be between 0 and 180 degrees", "hfov_deg")
    fx = (width / 2.0) / math.tan(math.radians(float(hfov_deg)) / 2.0)
    return Intrinsics(fx, fx, width / 2.0, height / 2.0, width, height)


def check_split_ratios(ratios) -> tuple[float, float, float]:
    try:
        out = tuple(float(r) for r in ratios)
    except (TypeError, ValueError):
        out = ()
    if len(out) != 3 or min(out) < 0 or sum(out) <= 0:
        raise ConfigError(
            f"split_ratios={list(ratios) if ratios else ratios} must be 3 non-negative "
            "numbers (train, val, test)",
            "split_ratios",
        )
    return out  # type: ignore[return-value]


def move_to_split(seqs: list[Sequence], split: str, problems: list[Problem]) -> None:
    """Put ``seqs`` in ``split``, named ``<split>/<name>``; their problems follow the new names."""
    renames = {}
    for seq in seqs:
        renames[seq.name] = f"{split}/{seq.name}"
        seq.split, seq.name = split, renames[seq.name]
    problems[:] = [replace(p, sequence=renames.get(p.sequence, p.sequence)) for p in problems]


def assign_splits(
    groups: dict[str, list[Sequence]],
    ratios: tuple[float, float, float],
    seed: int,
    problems: list[Problem],
) -> dict[str, list[Sequence]]:
    """Whole groups (a recording and its cameras, or a chunk) to splits by a seeded ratio."""
    out: dict[str, list[Sequence]] = {s: [] for s in SPLITS}
    for split, names in split_by_ratio(list(groups), ratios, seed).items():
        out[split] = [seq for name in names for seq in groups[name]]
        move_to_split(out[split], split, problems)
    return out


def chunk_problems(
    problems: list[Problem], name: str, chunks: list[tuple[str, int, int]]
) -> list[Problem]:
    """Problems recorded against sequence ``name`` re-addressed to its ``(name, start, stop)``
    chunks (frame numbers made local to each chunk); other problems pass through."""
    out = []
    for p in problems:
        if p.sequence != name:
            out.append(p)
            continue
        for chunk, a, b in chunks:
            if p.frames is None:
                out.append(Problem(p.path, p.message, p.line, chunk, None))
                continue
            local = tuple(f - a for f in p.frames if a <= f < b)
            if local:
                out.append(Problem(p.path, p.message, p.line, chunk, local))
    return out


def slice_sequence(seq: Sequence, start: int, stop: int, name: str) -> Sequence:
    """Frames ``start:stop`` of ``seq`` as a new sequence called ``name``."""
    return Sequence(
        name=name,
        split=seq.split,
        image_paths=seq.image_paths[start:stop],
        timestamps_s=seq.timestamps_s[start:stop],
        steering_deg=None if seq.steering_deg is None else seq.steering_deg[start:stop],
        intrinsics=seq.intrinsics,
        crop=seq.crop,
        distortion=seq.distortion,
        extras={k: v[start:stop] for k, v in seq.extras.items()},
        sources=None if seq.sources is None else seq.sources[start:stop],
        expert_deg=None if seq.expert_deg is None else seq.expert_deg[start:stop],
        metadata=seq.metadata,
    )


def camera_from_options(
    calibration: str | Path | None, hfov_deg: float, width: int, height: int
) -> tuple[Intrinsics, np.ndarray | None]:
    """``calibration`` (a calibration YAML) if given, else the field-of-view assumption."""
    if calibration in (None, ""):
        return hfov_intrinsics(hfov_deg, width, height), None
    return read_calibration_option(calibration)


def read_calibration_option(calibration: str | Path) -> tuple[Intrinsics, np.ndarray | None]:
    """The calibration YAML named by a reader's ``calibration`` (a bad one is a ``ConfigError``)."""
    try:
        return read_calibration(Path(calibration).expanduser())
    except DataError as exc:
        raise ConfigError(f"calibration: {exc}", "calibration") from None


def text_lines(path: Path) -> list[tuple[int, str]]:
    """``(line number, text)`` of a text file, without the blank lines at its end."""
    lines = Path(path).read_text(errors="replace").splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    return [(i, line) for i, line in enumerate(lines, start=1)]


def root_missing(root: Path, problems: list[Problem]) -> bool:
    """True (with a fatal problem recorded) when the data set's root is not a folder."""
    if Path(root).is_dir():
        return False
    problems.append(Problem(str(root), "dataset root does not exist or is not a folder"))
    return True


def new_scan(root: Path, calibration: str | Path | None = None) -> DatasetScan:
    """An empty scan of ``root`` (the calibration file, if any, among the files it read)."""
    scan = DatasetScan(Path(root), {s: [] for s in SPLITS}, [])
    if calibration:
        scan.files.append(Path(calibration).expanduser())
    return scan


def split_dirs_if_any(root: Path, problems: list[Problem]) -> dict[str, Path] | None:
    """``require_split_dirs`` if ``root`` has any ``train``/``val``/``test`` folder, else None
    (the data set is then split by ratio)."""
    if any((root / s).is_dir() for s in SPLITS):
        return require_split_dirs(root, problems)
    return None


def require_split_dirs(root: Path, problems: list[Problem]) -> dict[str, Path]:
    """The ``train``/``val``/``test`` folders of ``root``; a fatal problem for each missing one."""
    if root_missing(root, problems):
        return {}
    out = {}
    for split in SPLITS:
        if (root / split).is_dir():
            out[split] = root / split
        else:
            problems.append(Problem(str(root / split), f"missing split folder {split}/"))
    return out
