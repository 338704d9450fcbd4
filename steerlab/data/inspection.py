"""The data set inspector's library: what a reader finds in a data set, and everything wrong
with it, as a summary (``summarise``) and as text or JSON (``format_text``, ``format_json``).
The command is ``python -m steerlab.inspect`` (``steerlab/inspect.py``).

``format_json`` writes one JSON object (the command's ``output=json``)::

    {"dataset": str,
     "splits": {"train": {"sequences": int, "frames": int, "labelled": bool,
                          "steering_deg": {"min": f, "max": f, "mean": f, "std": f} | null},
                "val": {...}, "test": {...}},
     "intrinsics": {"fx": f, "fy": f, "cx": f, "cy": f, "width": int, "height": int} | null,
     "problems": [str, ...]}

* ``labelled`` is true when the split has sequences and every one of them has labels. A
  partly labelled split has ``labelled`` false, but ``steering_deg`` describes the frames of
  its labelled sequences (the text output says "partly labelled").
* ``steering_deg`` is computed over the finite steering values (a value the reader could not
  parse is NaN and is left out; the problem is listed); ``std`` is the population standard
  deviation (``np.std``). It is null when the split has no finite steering value.
* ``intrinsics`` are those of the first sequence (train, then val, then test); null when there
  is none, or when ``dataset.crop`` leaves no pixels of its images.
* ``problems`` are ``steerlab.data.frame_checks.all_problems``: the reader's, then the images'
  (with ``check_images=true``), then the empty splits; then one per sequence whose images
  ``dataset.crop`` leaves empty. If a reader stops on a file it cannot parse (rather than
  reporting it), the splits are empty and the one problem names the reader and the error.

Example (plain Python, e.g. in a notebook)::

    from steerlab.data.inspection import inspect_source, format_text
    from steerlab.data.dataset_sources import FolderSource
    summary = inspect_source(FolderSource("recordings/"), height=66, width=200)
    print(format_text(summary))
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import yaml

from steerlab.data.camera import Intrinsics
from steerlab.data.dataset_sources import DatasetSource
from steerlab.data.frame_checks import all_problems, check_images
from steerlab.data.problems import DatasetScan, Problem
from steerlab.data.sequence import SPLITS, Sequence
from steerlab.errors import ConfigError, DataError

#: |steering| below this many degrees counts as "straight" in the text output
SMALL_STEERING_DEG = 5.0
#: the keys of a split in the JSON output (the summary holds a few more, for the text)
JSON_SPLIT_KEYS = ("sequences", "frames", "labelled", "steering_deg")


def network_intrinsics(seq: Sequence, height: int, width: int) -> Intrinsics:
    """``seq``'s camera as the network sees it: after its crop and the resize to width x height.

    Raises ``DataError`` when the crop leaves no pixels of the sequence's images.
    """
    return seq.crop.apply_to(seq.intrinsics).resize(width, height)


def crop_problem(scan: DatasetScan, seq: Sequence, exc: DataError) -> Problem:
    """A crop that leaves nothing of ``seq``'s images, as a problem at its images' folder."""
    where = Path(seq.image_paths[0]).parent if len(seq) else scan.root
    return Problem(str(where), f"dataset.crop does not fit sequence {seq.name}: {exc}")


def steering_stats(values: np.ndarray) -> dict[str, float] | None:
    """min, max, mean and (population) std of the finite values, in degrees; None if none.

    Rounded to 1e-6 degrees: labels are float32, whose digits beyond that are noise.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if not v.size:
        return None
    stats = {"min": v.min(), "max": v.max(), "mean": v.mean(), "std": v.std()}
    return {k: round(float(x), 6) for k, x in stats.items()}


def split_steering(sequences: list[Sequence]) -> np.ndarray:
    """The finite steering values (degrees) of the labelled sequences, concatenated."""
    parts = [np.asarray(s.steering_deg, dtype=np.float64) for s in sequences if s.labelled]
    v = np.concatenate(parts) if parts else np.zeros(0)
    return v[np.isfinite(v)]


def summarise_split(sequences: list[Sequence]) -> dict:
    """One split's entry of the summary (see the module docstring for the JSON keys)."""
    values = split_steering(sequences)
    n_labelled = sum(s.labelled for s in sequences)
    return {
        "sequences": len(sequences),
        "frames": int(sum(len(s) for s in sequences)),
        "labelled": bool(sequences) and n_labelled == len(sequences),
        "steering_deg": steering_stats(values),
        # for the text output only:
        "labelled_sequences": n_labelled,
        "steering_frames": int(values.size),
        "small_share": float(np.mean(np.abs(values) < SMALL_STEERING_DEG)) if values.size else None,
    }


def summarise(
    scan: DatasetScan,
    height: int = 66,
    width: int = 200,
    image_problems: list[Problem] | None = None,
    dataset: str = "dataset",
) -> dict:
    """The inspector's summary of a scan: a JSON-ready dict (``format_json`` keeps its schema).

    ``height``/``width`` is the network input size the intrinsics are given for;
    ``image_problems`` are ``check_images(scan)``'s (None or [] for the reader's problems only).
    ``problems`` are ``all_problems(scan, image_problems)``, then one per sequence whose crop
    leaves no pixels (its intrinsics cannot be computed). Besides the JSON keys the summary
    holds ``root``, ``cameras`` (distinct cameras as the network sees them), ``intrinsics_of``
    (the first sequence's name) and, per split, ``labelled_sequences``, ``steering_frames`` and
    ``small_share`` (the share of those frames with |steering| < 5 degrees).
    """
    height, width = check_size(height, width)
    sequences = scan.sequences
    cameras, nets, crop_problems = set(), [], []
    for seq in sequences:
        try:
            net = network_intrinsics(seq, height, width)
        except DataError as exc:
            nets.append(None)
            crop_problems.append(crop_problem(scan, seq, exc))
            continue
        nets.append(net)
        dist = None if seq.distortion is None else tuple(np.asarray(seq.distortion).tolist())
        cameras.add((tuple(net.as_dict().values()), dist))
    first = sequences[0] if sequences else None
    problems = [*all_problems(scan, list(image_problems or [])), *crop_problems]
    return {
        "dataset": dataset,
        "root": str(scan.root),
        "splits": {split: summarise_split(scan.splits.get(split, [])) for split in SPLITS},
        "intrinsics": nets[0].as_dict() if nets and nets[0] is not None else None,
        "intrinsics_of": None if first is None else first.name,
        "cameras": len(cameras),
        "problems": [str(p) for p in problems],
    }


def check_size(height: object, width: object) -> tuple[int, int]:
    """``height``/``width`` as positive integers, or ``ConfigError`` naming them."""
    for key, value in (("height", height), ("width", width)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise ConfigError(
                f"{key}={value!r} is not valid; give a positive number of pixels", key
            )
    return int(height), int(width)  # type: ignore[arg-type]


def read_source(
    source: DatasetSource, images: bool = True, threads: int | None = None, progress: bool = False
) -> tuple[DatasetScan, list[Problem]]:
    """Prepare and scan ``source``; with ``images``, decode every image once.

    Returns the scan and the image problems (``[]`` without ``images``).
    """
    source.prepare()
    scan = scan_source(source)
    image_problems = check_images(scan, threads=threads, progress=progress) if images else []
    return scan, image_problems


def inspect_source(
    source: DatasetSource,
    height: int = 66,
    width: int = 200,
    images: bool = True,
    threads: int | None = None,
    progress: bool = False,
) -> dict:
    """``summarise`` of ``source`` (prepared, scanned and, with ``images``, every image decoded)."""
    height, width = check_size(height, width)
    scan, image_problems = read_source(source, images, threads, progress)
    return summarise(scan, height, width, image_problems, dataset=source.name)


def scan_source(source: DatasetSource) -> DatasetScan:
    """``source.scan()``; if the reader stops on a file it cannot parse, an empty scan whose one
    problem says why (so bad data is reported, not raised). A ``ConfigError`` propagates."""
    try:
        return source.scan()
    except ConfigError:
        raise
    except (DataError, OSError, UnicodeError, ValueError, csv.Error, yaml.YAMLError) as exc:
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        message = f"the {source.name} reader stopped: {type(exc).__name__}"
        problem = Problem(str(source.root), f"{message}: {detail}" if detail else message)
        return DatasetScan(source.root, {split: [] for split in SPLITS}, [problem])


def steering_by_split(scan: DatasetScan) -> dict[str, np.ndarray]:
    """``{split: finite steering values}`` of the splits that have any (for the histogram)."""
    out = {split: split_steering(scan.splits.get(split, [])) for split in SPLITS}
    return {split: v for split, v in out.items() if v.size}


def write_histogram(scan: DatasetScan, out: str | Path, title: str = "") -> Path | None:
    """The per-split steering histogram as a PNG at ``out``; None (nothing written) if no labels."""
    # matplotlib: imported only when a histogram is written
    from steerlab.display.plots import plot_steering_distribution

    splits = steering_by_split(scan)
    if not splits:
        return None
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        return plot_steering_distribution(splits, out, title=title)
    except OSError as exc:
        raise ConfigError(f"out={out}: cannot write it ({exc})", "out") from None


# --------------------------------------------------------------------------- output
def _labels_text(split: dict) -> str:
    n, k = split["sequences"], split["labelled_sequences"]
    if n == 0:
        return "empty"
    if split["labelled"]:
        return "labelled"
    return f"partly labelled ({k} of {n} sequences)" if k else "unlabelled"


def format_split(name: str, split: dict) -> str:
    """One line of the text output for a split."""
    n = split["sequences"]
    text = f"{name}: {n} sequence{'s' * (n != 1)}, {split['frames']} frames, {_labels_text(split)}"
    stats = split["steering_deg"]
    if stats is not None:
        s = {k: "0.00" if abs(v) < 0.005 else f"{v:.2f}" for k, v in stats.items()}  # no -0.00
        text += (
            f"; steering (deg) min {s['min']}, max {s['max']}, mean {s['mean']}, std {s['std']}; "
            f"|steering| < {SMALL_STEERING_DEG:g} deg: {100 * split['small_share']:.1f} %"
        )
        if split["steering_frames"] != split["frames"]:
            text += f" (of {split['steering_frames']} labelled frames)"
    return text


def format_text(summary: dict, histogram: str | Path | None = None) -> str:
    """What the command prints with ``output=text``; ``histogram`` is the PNG written (or None)."""
    lines = [f"dataset: {summary['dataset']}", f"root: {summary['root']}"]
    lines += [format_split(name, split) for name, split in summary["splits"].items()]
    intr = summary["intrinsics"]
    if intr is None:
        lines.append("intrinsics: none (no sequences)")
    else:
        n = summary["cameras"]
        lines.append(
            f"intrinsics ({intr['width']}x{intr['height']} network input, "
            f"{summary['intrinsics_of']}): fx={intr['fx']:.3f} fy={intr['fy']:.3f} "
            f"cx={intr['cx']:.3f} cy={intr['cy']:.3f} (px); {n} distinct camera{'s' * (n != 1)}"
        )
    problems = summary["problems"]
    if problems:
        lines.append(f"{len(problems)} problem{'s' * (len(problems) != 1)}:")
        lines += [f"  {' '.join(p.split())}" for p in problems]  # one line each
    else:
        lines.append("no problems")
    lines.append(f"histogram: {histogram}" if histogram else "histogram: none (no labels)")
    return "\n".join(lines)


def to_json_dict(summary: dict) -> dict:
    """The summary restricted to the JSON schema (see the module docstring)."""
    return {
        "dataset": summary["dataset"],
        "splits": {
            name: {k: split[k] for k in JSON_SPLIT_KEYS}
            for name, split in summary["splits"].items()
        },
        "intrinsics": summary["intrinsics"],
        "problems": list(summary["problems"]),
    }


def format_json(summary: dict) -> str:
    """What the command prints with ``output=json``: one JSON object, on one line."""
    return json.dumps(to_json_dict(summary), allow_nan=False)
