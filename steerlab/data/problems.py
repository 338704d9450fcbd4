"""Problems found in a data set: collected, not raised one by one, so a user sees all of them.

Readers never stop at the first bad line. Each finding is a ``Problem`` naming the file (and the
line, for text files) and what it affects:

* a frame (``sequence`` and ``frames`` set): with ``dataset.on_bad_frame=skip`` those frames are
  dropped and their sequence is split at them;
* a whole sequence (``sequence`` set, ``frames`` None): the sequence is dropped;
* the data set or a split (``sequence`` None), e.g. a missing split folder: nothing can be
  dropped to fix it, so it stops the run in either mode.

``DatasetScan`` is what every reader returns; ``resolve_problems`` applies the policy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from steerlab.data.sequence import SPLITS, Sequence
from steerlab.errors import ConfigError, DataError

BAD_FRAME_POLICIES = ("error", "skip")
#: How many problems an error message lists before "... and N more".
MAX_LISTED = 40


@dataclass(frozen=True)
class Problem:
    """One thing wrong with the data, at ``path`` (and ``line``, 1-based, for text files)."""

    path: str
    message: str
    line: int | None = None
    sequence: str | None = None  # the affected sequence's name; None: a split or the data set
    frames: tuple[int, ...] | None = None  # affected frames of that sequence; None: all of it

    @property
    def fatal(self) -> bool:
        """True when dropping frames or sequences cannot fix it."""
        return self.sequence is None

    def __str__(self) -> str:
        where = f"{self.path}:{self.line}" if self.line else self.path
        return f"{where}: {self.message}"


@dataclass
class DatasetScan:
    """What a reader found under ``root``: sequences by split, problems, and the files it read.

    ``files`` are the label and calibration files the reader parsed; together with the image
    paths they are what the frame cache's key fingerprints, so changed data is never served
    from a stale cache.
    """

    root: Path
    splits: dict[str, list[Sequence]]
    problems: list[Problem] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)

    @property
    def sequences(self) -> list[Sequence]:
        return [s for split in SPLITS for s in self.splits.get(split, [])]


class DataProblemsError(DataError):
    """The data set has problems; the message lists them (each with its file and line)."""

    def __init__(self, dataset: str, root: Path | str, problems: list[Problem], policy: str):
        self.problems = list(problems)
        n = len(self.problems)
        self.problems = list(dict.fromkeys(self.problems))  # one line per distinct problem
        n = len(self.problems)
        lines = [f"dataset {dataset} at {root}: {n} problem{'s' * (n != 1)}"]
        lines += [f"  {p}" for p in self.problems[:MAX_LISTED]]
        if n > MAX_LISTED:
            lines.append(f"  ... and {n - MAX_LISTED} more (python -m steerlab.inspect lists all)")
        fatal = sum(p.fatal for p in self.problems)
        if policy == "error" and fatal < n:
            hint = "Fix them, or pass dataset.on_bad_frame=skip to drop the bad frames"
            if fatal:
                hint += f" ({fatal} of these concern whole splits and cannot be skipped)"
            lines.append(hint)
        elif fatal:
            lines.append(
                "These concern whole splits or the data set; skipping frames cannot fix them"
            )
        super().__init__("\n".join(lines))


def empty_split_problems(scan: DatasetScan, required: tuple[str, ...] = SPLITS) -> list[Problem]:
    """A fatal problem for each required split without sequences (unless one is reported)."""
    reported = {p.path for p in scan.problems if p.fatal}
    out = []
    for split in required:
        if scan.splits.get(split):
            continue
        path = str(scan.root / split)
        if path not in reported and str(scan.root) not in reported:
            out.append(Problem(path, f"the {split} split is empty (no sequences)"))
    return out


def check_bad_frame_policy(policy: str) -> None:
    if policy not in BAD_FRAME_POLICIES:
        raise ConfigError(
            f"on_bad_frame={policy!r} is not valid; choose one of: "
            + ", ".join(BAD_FRAME_POLICIES),
            "on_bad_frame",
        )


@dataclass(frozen=True)
class Segment:
    """Frames ``start:stop`` of ``sequences[index]`` that survive the bad-frame policy."""

    index: int
    start: int
    stop: int


def resolve_problems(
    dataset: str,
    root: Path | str,
    sequences: list[Sequence],
    problems: list[Problem],
    policy: str = "error",
    required_splits: tuple[str, ...] = SPLITS,
) -> list[Segment]:
    """Apply ``policy`` to ``problems``: the runs of good frames to keep, or ``DataProblemsError``.

    ``"error"``: any problem stops (all of them listed). ``"skip"``: frames and sequences with
    problems are dropped, a sequence is split at each dropped frame, and only problems that no
    drop can fix (missing splits, a split left with nothing) stop.
    """
    check_bad_frame_policy(policy)
    if problems and policy == "error":
        raise DataProblemsError(dataset, root, problems, policy)
    fatal = [p for p in problems if p.fatal]
    index = {s.name: i for i, s in enumerate(sequences)}
    bad: dict[int, np.ndarray] = {}
    for p in problems:
        if p.fatal or p.sequence not in index:
            continue
        i = index[p.sequence]
        mask = bad.setdefault(i, np.zeros(len(sequences[i]), dtype=bool))
        if p.frames is None:
            mask[:] = True
        else:
            mask[[f for f in p.frames if 0 <= f < len(mask)]] = True
    segments: list[Segment] = []
    for i, seq in enumerate(sequences):
        mask = bad.get(i)
        if mask is None:
            segments.append(Segment(i, 0, len(seq)))
            continue
        good = np.concatenate([[False], ~mask, [False]]).astype(np.int8)
        edges = np.flatnonzero(np.diff(good))
        runs = zip(edges[::2], edges[1::2], strict=True)
        segments += [Segment(i, int(a), int(b)) for a, b in runs]
    kept = {sequences[s.index].split for s in segments if s.stop > s.start}
    for split in required_splits:
        had = any(s.split == split for s in sequences)
        if had and split not in kept:
            fatal.append(
                Problem(str(Path(root) / split), f"every frame of the {split} split has a problem")
            )
    if fatal:
        raise DataProblemsError(dataset, root, problems if policy == "error" else fatal, policy)
    return segments
