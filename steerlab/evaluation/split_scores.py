"""A split's labelled frames scored beside its reference rows: the model, the all-zeros baseline
and the expert ceiling (the expert's noise-free command scored against the label, on the same
frames: what a model that recovered that command exactly would score), overall and, when the
split's sequences come from more than one world, per world; the share of the zero-to-ceiling
gap the model closes; their metric names (``runs.contract.split_metric_name``,
``gap_metric_name``) and their console lines.

The ceiling exists only where every labelled frame of the split (of the world) has the
expert's command (``expert_deg``: the simulator writes it; real data sets have none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from steerlab.data.cache import FrameCache
from steerlab.display.numbers import number, percent
from steerlab.display.text_table import text_table
from steerlab.evaluation.predictions import compute_metrics, expert_ceiling, zero_baseline
from steerlab.runs.contract import (
    CEILING_REFERENCE,
    GAP_METRICS,
    REFERENCE_LABELS,
    ZERO_REFERENCE,
    gap_metric_name,
    sequence_world,
    split_metric_name,
)

#: the row names of the results table
ZERO_ROW = REFERENCE_LABELS[ZERO_REFERENCE]
CEILING_ROW = REFERENCE_LABELS[CEILING_REFERENCE]
#: the world column's name of a split's frames over all worlds (the per-world table)
ALL_WORLDS = "all"
CEILING_NOTE = (
    f"{CEILING_ROW}: the expert's noise-free command (expert_deg) scored against the label "
    "(that command plus the driver's noise), on the same frames"
)


def gap_closed(model: float, zeros: float, ceiling: float) -> float:
    """The share of the gap from the all-zeros baseline to the ceiling that ``model`` closes:
    ``(model - zeros) / (ceiling - zeros)``; 0 at the baseline, 1 at the ceiling, negative
    below the baseline (above 1 beyond the ceiling, which is a reference, not a bound). The
    same formula serves a metric where lower is better (MAE):
    ``(zeros - model) / (zeros - ceiling)`` is the same number, positive when the model's MAE
    is below the baseline's. NaN when there is no gap (``ceiling == zeros``) or a value is
    NaN."""
    span = ceiling - zeros
    if not math.isfinite(span) or not math.isfinite(model) or abs(span) < 1e-12:
        return math.nan
    return (model - zeros) / span


@dataclass
class Scores:
    """The metrics of one set of labelled frames: the model's, the all-zeros baseline's and
    the ceiling's (None without an expert command for every frame)."""

    frames: int
    model: dict[str, float]
    zeros: dict[str, float]
    ceiling: dict[str, float] | None = None

    @property
    def gap(self) -> dict[str, float]:
        """``gap_closed`` of each of ``GAP_METRICS`` (empty without a ceiling)."""
        if self.ceiling is None:
            return {}
        return {m: gap_closed(self.model[m], self.zeros[m], self.ceiling[m]) for m in GAP_METRICS}


def score(pred: np.ndarray, target: np.ndarray, expert: np.ndarray | None) -> Scores:
    """``Scores`` of labelled frames (``expert``: the expert's commands, NaN where none)."""
    ceiling = None
    if expert is not None and target.size and bool(np.isfinite(expert).all()):
        ceiling = expert_ceiling(expert, target)
    return Scores(int(target.size), compute_metrics(pred, target), zero_baseline(target), ceiling)


@dataclass
class SplitScores:
    """A split scored: over all its labelled frames, and per world when there are several."""

    split: str
    overall: Scores
    worlds: dict[str, Scores] = field(default_factory=dict)
    #: labelled frames without the expert's command, when some others have one (why there is
    #: no ceiling); 0 when every frame has one or none has
    missing_expert: int = 0

    def metrics(self) -> dict[str, float]:
        """What the run logs: the references' (and the gap's) metrics over the split, and the
        model's, the references' and the gap's per world. The model's own metrics over the
        split are the module's (``<split>/<metric>``), not repeated here."""
        out: dict[str, float] = {}
        for world, s in [(None, self.overall), *self.worlds.items()]:
            if world is not None:
                out |= {split_metric_name(k, self.split, world): v for k, v in s.model.items()}
            for ref, values in ((ZERO_REFERENCE, s.zeros), (CEILING_REFERENCE, s.ceiling)):
                for k, v in (values or {}).items():
                    out[split_metric_name(k, self.split, world, ref)] = v
            out |= {gap_metric_name(k, self.split, world): v for k, v in s.gap.items()}
        return out


def score_split(
    split: str, items: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]], cache: FrameCache
) -> SplitScores | None:
    """``SplitScores`` of the split's evaluation predictions ``items`` (``(segment index in
    ``cache.sequences``, frame numbers, target, prediction)``, as the module keeps them); the
    expert's commands and each segment's world come from ``cache``. None when no frame is
    labelled."""
    if not items:
        return None
    parts: dict[str, list[np.ndarray]] = {"target": [], "pred": [], "expert": [], "world": []}
    for sid, frames, target, pred in items:
        keep = np.isfinite(target)
        world = sequence_world(cache.sequences[sid].metadata) or ""
        parts["target"].append(target[keep])
        parts["pred"].append(pred[keep])
        parts["expert"].append(cache.expert_of(sid, frames)[keep])
        parts["world"].append(np.full(int(keep.sum()), world, dtype=object))
    target, pred, expert, world = (np.concatenate(parts[k]) for k in parts)
    if not target.size:
        return None
    known = np.isfinite(expert)
    out = SplitScores(split, score(pred, target, expert))
    out.missing_expert = int((~known).sum()) if known.any() else 0
    with_expert = out.overall.ceiling is not None  # a world's ceiling only beside the split's
    names = sorted(set(world))
    if len(names) > 1 and "" not in names:
        for w in names:
            here = world == w
            out.worlds[w] = score(pred[here], target[here], expert[here] if with_expert else None)
    return out


def gap_line(scores: Scores) -> str:
    """The share of the zero-to-ceiling gap closed, as a line under the results table."""
    parts = [f"{m} {percent(v)}" for m, v in scores.gap.items()]
    return f"share of the gap from the {ZERO_ROW} to the {CEILING_ROW} closed: " + ", ".join(parts)


def world_table(scores: SplitScores, keys: tuple[str, ...] = GAP_METRICS) -> str:
    """One line per world (and ``all``): frames, and per metric of ``keys`` the model's value,
    the all-zeros baseline's, the ceiling's and the share of the gap (the last two where every
    frame has the expert's command)."""
    ceiling = scores.overall.ceiling is not None
    header = ["world", "frames"]
    for k in keys:
        header += [k, f"{k} zeros"] + ([f"{k} ceiling", f"{k} gap"] if ceiling else [])
    body = []
    for name, s in [*scores.worlds.items(), (ALL_WORLDS, scores.overall)]:
        cells = [name, str(s.frames)]
        for k in keys:
            cells += [_value(k, s.model.get(k)), _value(k, s.zeros.get(k))]
            if ceiling:
                cells += [_value(k, (s.ceiling or {}).get(k)), percent(s.gap.get(k))]
        body.append(cells)
    return text_table(header, body, rule="-")


def _value(key: str, v: float | None) -> str:
    return percent(v) if key.startswith("acc") else number(v)
