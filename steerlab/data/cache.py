"""The frame cache: every frame decoded, cropped and resized once into a uint8 memory map.

A cache lives in ``<cache_dir>/<key>/`` where ``key`` hashes everything that produced it (the
reader and its files, the crop, the output size, the interpolation, this module's version).
It is written into a temporary sibling folder and renamed into place only when complete
(``os.replace`` is atomic), so an interrupted build never leaves a cache that a later run trusts.

Files: ``frames.npy`` (N, 3, H, W) uint8, channel order RGB; ``index.json`` (sequences:
name, split, start, length, network intrinsics); ``labels.npz`` (steering_deg per frame, NaN
where unlabelled; timestamps_s; per-sequence orientation maps, radians).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm.auto import tqdm

from steerlab.data.camera import network_orientation_maps
from steerlab.data.sequence import Sequence
from steerlab.errors import ConfigError, DataError, check_choice

CACHE_VERSION = 1
INTERPOLATIONS = {"area": cv2.INTER_AREA, "linear": cv2.INTER_LINEAR}


@dataclass
class SequenceEntry:
    name: str
    split: str
    start: int
    length: int
    intrinsics: dict
    labelled: bool


@dataclass
class FrameCache:
    """A built cache, opened read-only (frames memory-mapped)."""

    path: Path
    frames: np.ndarray  # (N, 3, H, W) uint8, memory-mapped
    steering_deg: np.ndarray  # (N,) float32, NaN where unlabelled
    timestamps_s: np.ndarray  # (N,) float64
    maps_rad: np.ndarray  # (S, 2, H, W) float32, one per sequence
    sequences: list[SequenceEntry]

    @classmethod
    def open(cls, path: Path) -> FrameCache:
        path = Path(path)
        index = json.loads((path / "index.json").read_text())
        with np.load(path / "labels.npz") as z:
            labels = {k: z[k] for k in z.files}
        return cls(
            path=path,
            frames=np.load(path / "frames.npy", mmap_mode="r"),
            steering_deg=labels["steering_deg"],
            timestamps_s=labels["timestamps_s"],
            maps_rad=labels["maps_rad"],
            sequences=[SequenceEntry(**s) for s in index["sequences"]],
        )

    def split(self, name: str) -> list[int]:
        """Indices (into ``sequences``) of the sequences of one split."""
        return [i for i, s in enumerate(self.sequences) if s.split == name]

    @property
    def bytes_per_frame(self) -> float:
        n = max(1, len(self.frames))
        return (self.frames.nbytes + self.maps_rad.nbytes + self.steering_deg.nbytes) / n


def cache_key(identity: dict, height: int, width: int, interpolation: str) -> str:
    material = {
        "version": CACHE_VERSION,
        "identity": identity,
        "size": [height, width],
        "interpolation": interpolation,
    }
    blob = json.dumps(material, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def load_frame(path: Path, seq: Sequence, height: int, width: int, interp: int) -> np.ndarray:
    """One raw image -> cropped, resized (3, H, W) uint8 RGB."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DataError(f"{path}: cannot decode image")
    raw = seq.intrinsics
    if img.shape[:2] != (raw.height, raw.width):
        raise DataError(
            f"{path}: image is {img.shape[1]}x{img.shape[0]}, its calibration says "
            f"{raw.width}x{raw.height}"
        )
    img = seq.crop.apply_to_image(img)
    img = cv2.resize(img, (width, height), interpolation=interp)
    return np.ascontiguousarray(img[..., ::-1].transpose(2, 0, 1))


def build_frame_cache(
    sequences: list[Sequence],
    identity: dict,
    cache_dir: Path,
    height: int = 66,
    width: int = 200,
    interpolation: str = "area",
    threads: int | None = None,
    progress: bool = True,
) -> FrameCache:
    """Open the cache for these sequences, building it first if it does not exist yet."""
    check_choice("data.interpolation", interpolation, INTERPOLATIONS)
    if not sequences:
        raise DataError("no sequences to cache")
    key = cache_key(identity, height, width, interpolation)
    final = Path(cache_dir) / key
    if (final / "index.json").is_file():
        return FrameCache.open(final)
    try:
        Path(cache_dir).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"paths.cache_dir={cache_dir}: cannot create it ({exc})") from None
    tmp = Path(cache_dir) / f".{key}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        _write_cache(
            tmp, sequences, height, width, INTERPOLATIONS[interpolation], threads, progress
        )
        try:
            os.replace(tmp, final)
        except OSError:
            if not (final / "index.json").is_file():  # not a concurrent build that won the race
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return FrameCache.open(final)


def _write_cache(
    out: Path,
    sequences: list[Sequence],
    height: int,
    width: int,
    interp: int,
    threads: int | None,
    progress: bool,
) -> None:
    total = sum(len(s) for s in sequences)
    frames = np.lib.format.open_memmap(
        out / "frames.npy", mode="w+", dtype=np.uint8, shape=(total, 3, height, width)
    )
    steering = np.full(total, np.nan, dtype=np.float32)
    stamps = np.zeros(total, dtype=np.float64)
    maps = np.zeros((len(sequences), 2, height, width), dtype=np.float32)
    entries = []
    jobs = []
    start = 0
    for i, seq in enumerate(sequences):
        n = len(seq)
        if seq.steering_deg is not None:
            steering[start : start + n] = seq.steering_deg
        stamps[start : start + n] = seq.timestamps_s
        maps[i] = network_orientation_maps(seq.intrinsics, seq.crop, height, width, seq.distortion)
        net = seq.crop.apply_to(seq.intrinsics).resize(width, height)
        entries.append(
            SequenceEntry(seq.name, seq.split, start, n, net.as_dict(), seq.labelled).__dict__
        )
        jobs += [(start + j, p, seq) for j, p in enumerate(seq.image_paths)]
        start += n

    def work(job: tuple[int, Path, Sequence]) -> None:
        idx, path, seq = job
        frames[idx] = load_frame(path, seq, height, width, interp)

    workers = threads or min(4, os.cpu_count() or 1)
    with ThreadPoolExecutor(workers) as pool:
        it = pool.map(work, jobs)
        for _ in tqdm(it, total=total, desc="caching frames", unit="frame", disable=not progress):
            pass
    frames.flush()
    np.savez(out / "labels.npz", steering_deg=steering, timestamps_s=stamps, maps_rad=maps)
    (out / "index.json").write_text(json.dumps({"version": CACHE_VERSION, "sequences": entries}))
