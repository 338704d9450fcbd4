"""The frame cache: every frame decoded, cropped and resized once into a uint8 memory map.

A cache lives in ``<cache_dir>/<key>/`` where ``key`` hashes everything that produced it (the
reader and its files, the crop, the output size, the interpolation, the canonical camera under
``camera=canonical``, this module's version). Under ``camera=canonical`` each frame is warped
into the canonical camera (``data.canonical.CameraWarp``, one per sequence, built and checked
before any frame is decoded) instead of cropped and resized.
It is written into a temporary sibling folder and renamed into place only when complete
(``os.replace`` is atomic), its ``manifest.json`` (sizes and digests, ``steerlab.files``)
written last, so an interrupted build never leaves a cache that a later run trusts; a cache
damaged since (a truncated ``frames.npy``) fails its manifest check and is built again, and a
build removes the temporary folders that killed builds left.

Building it is also the data set's validation pass: every image is decoded (and checked)
exactly once. The reader's problems and the image problems go to ``resolve_problems``: with
``on_bad_frame="error"`` any problem stops the build (all of them listed); with ``"skip"`` the
bad frames are left out and each sequence is split at them into segments named
``<sequence>[a:b]`` (frames a..b-1 of the reader's sequence).

Files: ``frames.npy`` (N, 3, H, W) uint8, channel order RGB (a slot per frame the reader listed;
slots of dropped frames are never read); ``index.json`` (segments: name, split, start, length,
first_frame, network intrinsics, the reader's metadata of its sequence; the problems skipped);
``labels.npz`` (steering_deg per frame, NaN where unlabelled; timestamps_s; per-segment
orientation maps, radians; ``expert_deg`` per frame, NaN where a frame has none, only when some
sequence has the column; ``speed_mps`` per frame, the same way, from the readers'
``extras["speed_mps"]``).
"""

from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import shutil
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm.auto import tqdm

from steerlab.data.camera import Crop, network_orientation_maps, orientation_maps
from steerlab.data.canonical import CameraWarp, CanonicalCamera, mount_from_metadata
from steerlab.data.frame_checks import all_problems, flagged_frames, read_checked_image
from steerlab.data.problems import (
    DataProblemsError,
    DatasetScan,
    Problem,
    check_bad_frame_policy,
    resolve_problems,
)
from steerlab.data.sequence import SPLITS, Sequence
from steerlab.errors import ConfigError, check_choice, is_write_error, write_error
from steerlab.files import (
    ManifestMismatch,
    check_manifest,
    remove_stale_temporaries,
    temporary_name,
    write_manifest,
)

log = logging.getLogger("steerlab.data")

CACHE_VERSION = 6  # 6: the frames' speed (speed_mps)
INTERPOLATIONS = {"area": cv2.INTER_AREA, "linear": cv2.INTER_LINEAR}


@dataclass
class SequenceEntry:
    name: str
    split: str
    start: int
    length: int
    intrinsics: dict
    labelled: bool
    first_frame: int = 0  # index of the segment's first frame in the reader's sequence
    raw_size: list[int] | None = None  # [width, height] of the raw images the crop applies to
    metadata: dict = field(default_factory=dict)  # the reader's ``Sequence.metadata`` (JSON)
    #: the raw camera's intrinsics (``intrinsics`` are the network's: under camera=canonical
    #: the canonical camera's) and the mount the warp used (degrees; None: camera=native)
    raw_intrinsics: dict | None = None
    mount: dict | None = None


@dataclass
class FrameCache:
    """A built cache, opened read-only (frames memory-mapped)."""

    path: Path
    frames: np.ndarray  # (N, 3, H, W) uint8, memory-mapped
    steering_deg: np.ndarray  # (N,) float32, NaN where unlabelled
    timestamps_s: np.ndarray  # (N,) float64
    maps_rad: np.ndarray  # (S, 2, H, W) float32, one per sequence
    sequences: list[SequenceEntry]
    skipped: list[str]  # the problems whose frames were dropped (on_bad_frame=skip)
    dropped_frames: int
    #: (N,) float32, the expert's noise-free command per frame, NaN where a frame has none;
    #: None when no sequence had one (``Sequence.expert_deg``)
    expert_deg: np.ndarray | None = None
    #: (N,) float32, the car's speed per frame (m/s, the readers' ``extras["speed_mps"]``), NaN
    #: where a frame has none; None when no sequence had it
    speed_mps: np.ndarray | None = None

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
            skipped=index.get("skipped", []),
            dropped_frames=int(index.get("dropped_frames", 0)),
            expert_deg=labels.get("expert_deg"),
            speed_mps=labels.get("speed_mps"),
        )

    def expert_of(self, sid: int, frames: np.ndarray) -> np.ndarray:
        """The expert's command (deg) of ``frames`` (frame numbers in the reader's sequence, as
        the evaluation predictions name them) of segment ``sid``; NaN where there is none."""
        frames = np.asarray(frames, dtype=np.int64)
        if self.expert_deg is None:
            return np.full(frames.shape, np.nan, dtype=np.float32)
        entry = self.sequences[sid]
        return self.expert_deg[entry.start + frames - entry.first_frame]

    def raw_frame_size(self) -> tuple[int, int] | None:
        """``(width, height)`` of the raw images when every sequence shares it (the size a crop
        in raw pixels was given for), else None (or a cache written before sizes were kept)."""
        sizes = {tuple(s.raw_size) if s.raw_size else None for s in self.sequences}
        if len(sizes) != 1 or None in sizes:
            return None
        return next(iter(sizes))

    def split(self, name: str) -> list[int]:
        """Indices (into ``sequences``) of the sequences of one split."""
        return [i for i, s in enumerate(self.sequences) if s.split == name]

    @property
    def bytes_per_frame(self) -> float:
        n = max(1, len(self.frames))
        return (self.frames.nbytes + self.maps_rad.nbytes + self.steering_deg.nbytes) / n


def cache_key(
    identity: dict,
    height: int,
    width: int,
    interpolation: str,
    canonical: CanonicalCamera | None = None,
) -> str:
    material = {
        "version": CACHE_VERSION,
        "identity": identity,
        "size": [height, width],
        "interpolation": interpolation,
    }
    if canonical is not None:  # camera=native keeps the key it had
        material["canonical"] = canonical.to_dict()
    blob = json.dumps(material, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def network_frame(img: np.ndarray, seq: Sequence, height: int, width: int, interp: int):
    """A raw BGR image of ``seq`` -> cropped, resized (3, H, W) uint8 RGB."""
    return crop_resize_bgr(img, seq.crop, height, width, interp)


def sequence_warps(
    sequences: list[Sequence], canonical: CanonicalCamera, height: int, width: int
) -> list[CameraWarp]:
    """Each sequence's ``CameraWarp`` into ``canonical`` (its calibration, distortion and the
    ``mount:`` of its metadata; level without one), built before any frame is decoded: a
    camera that cannot cover the canonical view stops here, naming its sequence."""
    warps, level = [], []
    for seq in sequences:
        where = f"sequence {seq.name}"
        mount, recorded = mount_from_metadata(seq.metadata, where)
        if not recorded:
            level.append(seq.name)
        warp = CameraWarp.build(
            seq.intrinsics, seq.distortion, mount, canonical, width, height, where
        )
        warps.append(warp)
    if level:
        log.warning(
            "camera=canonical: %d of %d sequences record no mount angles (their calibration's "
            "mount: pitch_deg, yaw_deg, roll_deg), so they are warped as level cameras; first: %s",
            len(level),
            len(sequences),
            level[0],
        )
    return warps


def crop_resize_bgr(img: np.ndarray, crop: Crop, height: int, width: int, interp: int):
    """What the network sees of a raw BGR image: ``crop``, resize to ``width`` x ``height``
    (``interp``, an OpenCV flag from ``INTERPOLATIONS``), as (3, H, W) uint8 RGB. Training
    (the cache) and driving (``steerlab.evaluation.closed_loop``) both prepare frames with it."""
    img = crop.apply_to_image(img)
    img = cv2.resize(img, (width, height), interpolation=interp)
    return np.ascontiguousarray(img[..., ::-1].transpose(2, 0, 1))


def build_frame_cache(
    scan: DatasetScan,
    identity: dict,
    cache_dir: Path,
    height: int = 66,
    width: int = 200,
    interpolation: str = "area",
    on_bad_frame: str = "error",
    dataset: str = "dataset",
    required_splits: tuple[str, ...] = SPLITS,
    threads: int | None = None,
    progress: bool = True,
    canonical: CanonicalCamera | None = None,
) -> FrameCache:
    """Open the cache of this scan, validating and building it first if it does not exist yet.

    ``identity`` must name everything the frames depend on (reader, options, a fingerprint of
    the files; see ``DatasetSource.identity``), so changed data gets a new cache.
    ``canonical``: warp every frame into this camera (``data.canonical``) instead of cropping
    and resizing it; each sequence's warp is checked before anything is written.
    """
    check_choice("interpolation", interpolation, INTERPOLATIONS)
    check_bad_frame_policy(on_bad_frame)
    if not scan.sequences:  # nothing to decode: the reader's problems say why
        problems = all_problems(scan, [], required_splits) or [
            Problem(str(scan.root), "no sequences found")
        ]
        raise DataProblemsError(dataset, scan.root, problems, on_bad_frame)
    key = cache_key(
        {**identity, "on_bad_frame": on_bad_frame}, height, width, interpolation, canonical
    )
    final = Path(cache_dir) / key
    whole = _open_whole(final)
    if whole is not None:
        return whole
    remove_stale_temporaries(cache_dir)  # what killed builds left
    warps = None if canonical is None else sequence_warps(scan.sequences, canonical, height, width)
    try:
        Path(cache_dir).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cache_dir={cache_dir}: cannot create it ({exc})", "cache_dir") from None
    tmp = temporary_name(final)
    try:
        tmp.mkdir()
        _write_cache(
            tmp,
            scan,
            height,
            width,
            INTERPOLATIONS[interpolation],
            on_bad_frame,
            dataset,
            required_splits,
            threads,
            progress,
            (canonical, warps),
        )
        write_manifest(tmp)  # last: a cache with a manifest was complete
        _put_in_place(tmp, final)
    except OSError as exc:
        if not is_write_error(exc):
            raise
        need = sum(len(q) for q in scan.sequences) * 3 * height * width
        raise write_error(
            exc,
            cache_dir,
            "the frame cache under paths.cache_dir=",
            f" (it needs about {need / 1e6:.0f} MB; choose another paths.cache_dir or make room)",
        ) from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return FrameCache.open(final)


def _open_whole(final: Path) -> FrameCache | None:
    """The cache at ``final`` if it is there and matches its manifest; None when it must be
    built (missing, or damaged since it was written: logged)."""
    if not (final / "index.json").is_file():
        return None
    try:
        check_manifest(final)
        return FrameCache.open(final)
    except ManifestMismatch as why:
        log.warning(
            "the frame cache %s does not match its manifest (%s): rebuilding it", final, why
        )
        return None


def _put_in_place(tmp: Path, final: Path) -> None:
    """Rename the built cache ``tmp`` to ``final`` (a damaged one there is set aside and
    removed); a concurrent build that got there first wins."""
    try:
        if final.exists():
            stale = temporary_name(final)
            os.replace(final, stale)
            shutil.rmtree(stale, ignore_errors=True)
        os.replace(tmp, final)
    except OSError:
        if not (final / "index.json").is_file():
            raise


def _reserve_disk_space(path: Path) -> None:
    """Allocate a memory-mapped file's blocks now: on a full disk a write into a sparse memory
    map kills the process (SIGBUS) long after it started; this fails at once with ENOSPC."""
    if not hasattr(os, "posix_fallocate"):
        return
    with open(path, "r+b") as f:
        try:
            os.posix_fallocate(f.fileno(), 0, os.fstat(f.fileno()).st_size)
        except OSError as exc:
            if exc.errno in (errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
                return  # the file system cannot preallocate: writes report errors as they come
            raise


def _write_cache(
    out: Path,
    scan: DatasetScan,
    height: int,
    width: int,
    interp: int,
    on_bad_frame: str,
    dataset: str,
    required_splits: tuple[str, ...],
    threads: int | None,
    progress: bool,
    canonical_warps: tuple[CanonicalCamera | None, list[CameraWarp] | None] = (None, None),
) -> None:
    sequences = scan.sequences
    canonical, warps = canonical_warps
    total = sum(len(s) for s in sequences)
    frames = np.lib.format.open_memmap(
        out / "frames.npy", mode="w+", dtype=np.uint8, shape=(total, 3, height, width)
    )
    _reserve_disk_space(out / "frames.npy")
    steering, per_frame, stamps, starts, jobs = _labels_and_jobs(sequences, total)
    flagged = flagged_frames(scan.problems)

    warp_of = {id(seq): w for seq, w in zip(sequences, warps or [], strict=False)}

    def work(job: tuple[int, Sequence, int]) -> Problem | None:
        idx, seq, j = job
        img, problem = read_checked_image(seq, j, flagged)
        if img is not None and warps is not None:
            frames[idx] = warp_of[id(seq)].network_input(img)
        elif img is not None:
            frames[idx] = network_frame(img, seq, height, width, interp)
        return problem

    workers = threads or min(4, os.cpu_count() or 1)
    with ThreadPoolExecutor(workers) as pool:
        it = pool.map(work, jobs)
        found = list(
            tqdm(it, total=total, desc="caching frames", unit="frame", disable=not progress)
        )
    problems = all_problems(scan, [p for p in found if p is not None], required_splits)
    segments = resolve_problems(
        dataset, scan.root, sequences, problems, on_bad_frame, required_splits
    )
    frames.flush()
    entries, maps = _segment_entries(sequences, segments, starts, height, width, canonical, warps)
    dropped = total - sum(s.stop - s.start for s in segments)
    maps_arr = np.stack(maps) if maps else np.zeros((0, 2, height, width), np.float32)
    labels = {"steering_deg": steering, "timestamps_s": stamps, "maps_rad": maps_arr}
    labels |= {k: v for k, v in per_frame.items() if v is not None}
    np.savez(out / "labels.npz", **labels)
    index = {
        "version": CACHE_VERSION,
        "sequences": entries,
        "dropped_frames": dropped,
        "skipped": [str(p) for p in dict.fromkeys(problems)],
    }
    (out / "index.json").write_text(json.dumps(index))


def _labels_and_jobs(sequences: list[Sequence], total: int):
    """Per frame slot: the steering labels (NaN where unlabelled); the optional per-frame
    columns ``expert_deg`` (the expert's commands) and ``speed_mps`` (NaN where a frame has
    none; None when no sequence has it); timestamps; each sequence's first slot; the decoding
    jobs ``(slot, sequence, frame)``."""
    steering = np.full(total, np.nan, dtype=np.float32)
    columns = {
        "expert_deg": [seq.expert_deg for seq in sequences],
        "speed_mps": [seq.extras.get("speed_mps") for seq in sequences],
    }
    per_frame = {
        k: np.full(total, np.nan, dtype=np.float32) if any(v is not None for v in vs) else None
        for k, vs in columns.items()
    }
    stamps = np.zeros(total, dtype=np.float64)
    starts, jobs, start = [], [], 0
    for i, seq in enumerate(sequences):
        n = len(seq)
        if seq.steering_deg is not None:
            steering[start : start + n] = seq.steering_deg
        for k, out in per_frame.items():
            if out is not None and columns[k][i] is not None:
                out[start : start + n] = columns[k][i]
        stamps[start : start + n] = seq.timestamps_s
        starts.append(start)
        jobs += [(start + j, seq, j) for j in range(n)]
        start += n
    return steering, per_frame, stamps, starts, jobs


def _segment_entries(
    sequences, segments, starts, height: int, width: int, canonical=None, warps=None
):
    """The index entries (``SequenceEntry`` as dicts) of the kept segments and their
    orientation maps (radians; computed once per reader sequence; under ``canonical`` the
    canonical camera's, the same for all, and the mount each sequence's warp used)."""
    entries, maps = [], []
    seq_maps: dict[int, np.ndarray] = {}
    for seg in segments:
        seq = sequences[seg.index]
        mount = None
        if canonical is not None:
            net = canonical.intrinsics(width, height)
            mount = warps[seg.index].mount.to_dict()
        else:
            net = seq.crop.apply_to(seq.intrinsics).resize(width, height)
        if seg.index not in seq_maps and canonical is not None:
            seq_maps[seg.index] = orientation_maps(net)
        elif seg.index not in seq_maps:
            seq_maps[seg.index] = network_orientation_maps(
                seq.intrinsics, seq.crop, height, width, seq.distortion
            )
        whole = seg.start == 0 and seg.stop == len(seq)
        entry = SequenceEntry(
            name=seq.name if whole else f"{seq.name}[{seg.start}:{seg.stop}]",
            split=seq.split,
            start=starts[seg.index] + seg.start,
            length=seg.stop - seg.start,
            intrinsics=net.as_dict(),
            labelled=seq.labelled,
            first_frame=seg.start,
            raw_size=[seq.intrinsics.width, seq.intrinsics.height],
            metadata=json.loads(json.dumps(seq.metadata, default=str)),
            raw_intrinsics=seq.intrinsics.as_dict(),
            mount=mount,
        )
        entries.append(entry.__dict__)
        maps.append(seq_maps[seg.index])
    return entries, maps
