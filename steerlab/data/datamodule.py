"""LightningDataModule: shuffled (or balanced) training clips and whole evaluation sequences from
the cache."""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from steerlab.data.augment import ClipAugment, mirror_orientation_maps
from steerlab.data.cache import INTERPOLATIONS, FrameCache, build_frame_cache
from steerlab.data.camera import ORIENTATION_NORMS, Intrinsics
from steerlab.data.canonical import CanonicalCamera, Mount, mount_from_metadata
from steerlab.data.dataset_sources import DatasetSource
from steerlab.data.frame_contract import FrameContract
from steerlab.data.sampling import (
    TURN_DEG,
    ClipSampling,
    dataset_magnitudes,
    draw_shares,
    magnitude_weights,
    weighted_sampler,
)
from steerlab.errors import ConfigError, DataError, check_choice, check_keys, key_scope

log = logging.getLogger("steerlab.data")


class ClipDataset(Dataset):
    """Contiguous clips of ``seq_len`` labelled frames, never crossing a sequence boundary.

    Clip starts are laid every ``stride`` frames in each sequence (default: ``seq_len``, so an
    epoch sees every frame about once); with ``jitter`` each start moves by a random offset in
    ``[-stride/2, stride/2)`` per draw, so clip boundaries differ between epochs.
    ``augment`` may mirror a clip; ``mirrored_maps`` are then its camera's mirrored maps.
    """

    def __init__(
        self,
        cache: FrameCache,
        seq_ids: list[int],
        maps: np.ndarray,
        seq_len: int,
        stride: int | None = None,
        jitter: bool = True,
        augment: ClipAugment | None = None,
        mirrored_maps: np.ndarray | None = None,
        speed: bool = False,
    ) -> None:
        self.cache, self.maps, self.seq_len = cache, maps, seq_len
        self.speed = speed  # each item carries its frames' speed (a network that reads it)
        self.stride = stride or seq_len
        self.jitter = jitter
        self.augment = augment or ClipAugment()
        if self.augment.flip_prob > 0 and mirrored_maps is None:
            raise ValueError("flip augmentation needs the mirrored orientation maps")
        self.mirrored_maps = mirrored_maps
        self.clips: list[tuple[int, int, int]] = []  # (sequence id, first frame, last start)
        for sid in seq_ids:
            s = cache.sequences[sid]
            if s.length < seq_len:
                continue
            last = s.start + s.length - seq_len
            for start in range(s.start, last + 1, self.stride):
                self.clips.append((sid, start, last))

    def __len__(self) -> int:
        return len(self.clips)

    def __getitem__(self, i: int) -> dict:
        sid, start, last = self.clips[i]
        if self.jitter and self.stride > 1:
            offset = int(torch.randint(-(self.stride // 2), (self.stride + 1) // 2, ()).item())
            first = self.cache.sequences[sid].start
            start = min(max(first, start + offset), last)
        stop = start + self.seq_len
        frames = np.array(self.cache.frames[start:stop])
        target = self.cache.steering_deg[start:stop].copy()
        maps = self.maps[sid]
        flip = False
        if self.augment.active:
            flip = self.augment.draw_flip()
            frames, target = self.augment.apply(frames, target, flip)
            if flip:
                maps = self.mirrored_maps[sid]
        item = {
            "frames": torch.from_numpy(frames),
            "target": torch.from_numpy(target),
            "maps": torch.from_numpy(maps),
            "seq": sid,
            "start": start,
            "flipped": flip,
        }
        return with_speed(item, self.cache, start, stop) if self.speed else item


#: the index ``ShardedEvalSampler`` pads a process's share with (``SequenceDataset`` serves an
#: empty item for it)
PADDING = -1


class ShardedEvalSampler(DistributedSampler):
    """Evaluation items split over the processes of a distributed run, each item exactly once:
    process ``r`` of ``W`` takes items ``r, r + W, ...``. ``DistributedSampler`` would repeat
    items to even out the shares (counting their frames twice in the metrics); here the shorter
    shares end with ``PADDING`` instead, so every process runs the same number of steps (and
    reaches the end-of-epoch synchronisation) even with fewer items than processes."""

    def __init__(self, dataset: Dataset, num_replicas: int | None = None, rank: int | None = None):
        super().__init__(dataset, num_replicas=num_replicas, rank=rank, shuffle=False)
        self.num_samples = -(-len(dataset) // self.num_replicas)
        self.total_size = self.num_samples * self.num_replicas

    def __iter__(self):
        mine = list(range(self.rank, len(self.dataset), self.num_replicas))
        return iter(mine + [PADDING] * (self.num_samples - len(mine)))


def interleave_shards(shards: list[list]) -> list:
    """The items of ``ShardedEvalSampler``'s shares (one list per process, padding left out) in
    the dataset's order."""
    world = len(shards)
    total = sum(len(s) for s in shards)
    return [shards[k % world][k // world] for k in range(total)]


class SequenceDataset(Dataset):
    """Whole sequences for evaluation, in pieces of at most ``chunk`` predicted frames.

    A piece that does not start its sequence carries ``warmup`` earlier frames (the LSTM
    context) whose predictions are dropped, so every frame gets exactly one prediction.
    """

    def __init__(
        self,
        cache: FrameCache,
        seq_ids: list[int],
        maps: np.ndarray,
        chunk: int,
        warmup: int,
        speed: bool = False,
    ) -> None:
        self.cache, self.maps, self.speed = cache, maps, speed
        self.items: list[tuple[int, int, int, int]] = []  # (sid, from, to, warmup)
        for sid in seq_ids:
            s = cache.sequences[sid]
            for a in range(s.start, s.start + s.length, chunk):
                w = min(warmup, a - s.start)
                self.items.append((sid, a - w, min(a + chunk, s.start + s.length), w))

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict:
        if i == PADDING:  # ShardedEvalSampler's filler: no frames, nothing predicted
            return {"frames": torch.zeros(0), "seq": PADDING}
        sid, a, b, warm = self.items[i]
        entry = self.cache.sequences[sid]
        item = {
            "frames": torch.from_numpy(np.array(self.cache.frames[a:b])),
            "target": torch.from_numpy(self.cache.steering_deg[a:b].copy()),
            "maps": torch.from_numpy(self.maps[sid]),
            "seq": sid,
            "frame0": a - entry.start + entry.first_frame,  # frame number in the reader's sequence
            "warmup": warm,
        }
        return with_speed(item, self.cache, a, b) if self.speed else item


def with_speed(item: dict, cache: FrameCache, a: int, b: int) -> dict:
    """``item`` with the speed (m/s) of cache slots ``a..b-1`` as ``speed`` (the datamodule's
    ``speed`` checked that every frame has one)."""
    if cache.speed_mps is not None:
        item["speed"] = torch.from_numpy(cache.speed_mps[a:b].copy())
    return item


def _distributed_world() -> int:
    dist = torch.distributed
    return dist.get_world_size() if dist.is_available() and dist.is_initialized() else 1


class SteeringDataModule(L.LightningDataModule):
    """Frames of a ``DatasetSource``, cached once, served as clips (train) and sequences (eval).

    Each sequence's orientation maps are computed from its camera's intrinsics (after crop and
    resize) once, normalised with ``orientation_norm`` (see ``normalise_orientation_maps``), and
    travel with every clip as one (2, H, W) map per clip, not per frame.

    ``contract`` (after ``setup``): the ``FrameContract`` of the data, built here where the raw
    frames' size is known (the source's crop, ``height`` x ``width``, ``interpolation``,
    ``orientation_norm``; ``sim_config``: the simulator config that rendered the frames, for
    ``dataset=sim``; ``canonical``: the ``CanonicalCamera`` every frame is warped into, None
    for the crop and resize); the checkpoint stores it and every later use takes it unchanged.

    ``sampling`` (``steerlab.data.sampling.ClipSampling``): with ``balanced`` training clips are
    drawn with replacement, weighted by their steering magnitude; else shuffled, each once.

    A ``ConfigError`` names the parameter (``seq_len``, ``augment.flip_prob``,
    ``sampling.bin_deg``); one of the source's, raised while the data is prepared, is named
    ``source.<its parameter>``.
    """

    def __init__(
        self,
        source: DatasetSource,
        cache_dir: str | Path,
        seq_len: int = 16,
        clip_stride: int | None = None,
        clip_jitter: bool = True,
        batch_size: int = 4,
        num_workers: int = 0,
        height: int = 66,
        width: int = 200,
        interpolation: str = "area",
        orientation_norm: str = "scale",
        eval_context: int | None = 16,
        eval_chunk: int = 2048,
        augment: dict | ClipAugment | None = None,
        sampling: dict | ClipSampling | None = None,
        progress: bool = True,
        sim_config: dict | None = None,
        canonical: CanonicalCamera | None = None,
        speed: bool = False,
    ) -> None:
        super().__init__()
        check_choice("orientation_norm", orientation_norm, ORIENTATION_NORMS)
        check_choice("interpolation", interpolation, INTERPOLATIONS)
        for name, value in (
            ("seq_len", seq_len),
            ("batch_size", batch_size),
            ("eval_chunk", eval_chunk),
        ):
            if int(value) < 1:
                raise ConfigError(f"{name}={value} must be >= 1", name)
        if num_workers < 0:
            raise ConfigError(f"num_workers={num_workers} must be >= 0", "num_workers")
        if eval_context is not None and int(eval_context) < 1:
            raise ConfigError(
                f"eval_context={eval_context} must be >= 1 or None (stateful)", "eval_context"
            )
        assumed = source.assumed_intrinsics() if canonical is not None else None
        if assumed:
            raise ConfigError(
                f"camera=canonical warps each frame from its camera's calibration, but {assumed}; "
                "give dataset.calibration=FILE (python -m steerlab.calibrate writes one) or use "
                "camera=native",
                "camera",
            )
        self.source = source
        self.cache_dir = Path(cache_dir).expanduser().resolve()
        self.seq_len, self.clip_stride, self.clip_jitter = seq_len, clip_stride, clip_jitter
        self.batch_size, self.num_workers = batch_size, num_workers
        self.height, self.width, self.interpolation = height, width, interpolation
        self.orientation_norm = orientation_norm
        self.eval_context, self.eval_chunk = eval_context, eval_chunk
        if not isinstance(augment, ClipAugment):
            check_keys("augment", augment or {}, ("flip_prob", "brightness"))
            with key_scope("augment"):
                augment = ClipAugment(**(augment or {}))
        self.augment = augment
        if not isinstance(sampling, ClipSampling):
            check_keys("sampling", sampling or {}, ("balanced", "bin_deg", "power"))
            with key_scope("sampling"):
                sampling = ClipSampling(**(sampling or {}))
        self.sampling = sampling
        self.progress = progress
        self.speed = bool(speed)  # the network reads each frame's speed: every frame needs it
        # the contract's fields known now (checked here, named data.*); the crop and the raw
        # size come with the data (setup)
        self._contract = FrameContract(
            height=height,
            width=width,
            interpolation=interpolation,
            orientation_norm=orientation_norm,
            dataset=source.name,
            sim=sim_config,
            canonical=canonical,
        )
        self.contract: FrameContract | None = None
        self.scan = None
        self.cache: FrameCache | None = None

    # ------------------------------------------------------------------ building
    def _build(self) -> FrameCache:
        with key_scope("source"):
            self.source.prepare()
            scan = self.source.scan()
            # the crop checked against the raw frames before any is decoded
            if scan.sequences:
                self.contract = self._contract.for_sequences(scan.sequences)
        self.scan = scan
        cache = build_frame_cache(
            scan,
            self.source.identity(scan),
            self.cache_dir,
            self.height,
            self.width,
            self.interpolation,
            on_bad_frame=self.source.on_bad_frame,
            dataset=self.source.name,
            progress=self.progress,
            canonical=self._contract.canonical,
        )
        return cache

    def _report_dropped(self, cache: FrameCache) -> None:
        if cache.dropped_frames:
            log.warning(
                "dataset %s: dropped %d bad frames (%d problems, dataset.on_bad_frame=skip); "
                "sequences were split at them. First: %s",
                self.source.name,
                cache.dropped_frames,
                len(cache.skipped),
                cache.skipped[0] if cache.skipped else "-",
            )

    def prepare_data(self) -> None:
        if self.cache is None:  # Lightning calls it again in fit(); the cache is already open
            self._build()

    def setup(self, stage: str | None = None) -> None:
        if self.cache is not None:
            return
        self.cache = self._build()
        self._report_dropped(self.cache)
        normalise = self.contract.normalise_maps
        self.maps = np.stack([normalise(m) for m in self.cache.maps_rad])
        self.mirrored_maps = None  # only needed when clips are mirrored
        if self.augment.flip_prob > 0:
            self.mirrored_maps = np.stack(
                [normalise(mirror_orientation_maps(m)) for m in self.cache.maps_rad]
            )
        if not self.cache.split("train"):
            raise DataError(f"{self.source.root}: the data set has no training sequences")
        if self.speed:
            self._check_speed(self.cache)

    def _check_speed(self, cache: FrameCache) -> None:
        """Every frame of a network that reads the speed has one (``speed_mps``)."""
        for entry in cache.sequences:
            span = slice(entry.start, entry.start + entry.length)
            if cache.speed_mps is None or not np.isfinite(cache.speed_mps[span]).all():
                raise DataError(
                    f"{self.source.root}: {entry.name} has frames without a speed (speed_mps); "
                    "model.net.speed_input=true needs the speed of every frame, or use "
                    "model.net.speed_input=false"
                )

    # ------------------------------------------------------------------ access
    def _example_sequence(self):
        """The first non-empty sequence of the test split (else val, else train)."""
        assert self.scan is not None, "call setup() first"
        for split in ("test", "val", "train"):
            seqs = [s for s in self.scan.splits.get(split, []) if len(s)]
            if seqs:
                return seqs[0]
        raise DataError("the data set has no frames to take an example from")

    def raw_example(self, frames: int = 2) -> tuple[np.ndarray, Intrinsics]:
        """The first ``frames`` raw frames ((n, H, W, 3) uint8 RGB, as a camera records them) of
        the first test sequence (else val, else train) and its camera (raw intrinsics)."""
        seq = self._example_sequence()
        images = [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in seq.image_paths[:frames]]
        if any(img is None for img in images):
            raise DataError(f"{seq.image_paths[0]}: the example frames could not be read")
        rgb = np.stack([cv2.cvtColor(img, cv2.COLOR_BGR2RGB) for img in images])
        return rgb, seq.intrinsics

    def raw_example_speed(self, frames: int = 2) -> np.ndarray | None:
        """The speed (m/s) of ``raw_example``'s frames, None where the sequence records none."""
        speed = self._example_sequence().extras.get("speed_mps")
        return None if speed is None else np.asarray(speed[:frames], dtype=np.float64)

    def raw_example_mount(self) -> Mount:
        """The mount (``data.canonical.Mount``) of ``raw_example``'s sequence (level when its
        calibration records no angles)."""
        seq = self._example_sequence()
        return mount_from_metadata(seq.metadata, seq.name)[0]

    def split_ids(self, split: str) -> list[int]:
        assert self.cache is not None, "call setup() first"
        return self.cache.split(split)

    def split_steering(self, split: str) -> np.ndarray:
        """All labels of a split's labelled sequences (degrees)."""
        parts = [
            self.cache.steering_deg[s.start : s.start + s.length]
            for s in (self.cache.sequences[i] for i in self._labelled(split))
        ]
        return np.concatenate(parts) if parts else np.zeros(0, np.float32)

    def _labelled(self, split: str) -> list[int]:
        return [i for i in self.split_ids(split) if self.cache.sequences[i].labelled]

    def train_dataloader(self) -> DataLoader:
        ds = ClipDataset(
            self.cache,
            self._labelled("train"),
            self.maps,
            self.seq_len,
            self.clip_stride,
            self.clip_jitter,
            self.augment,
            self.mirrored_maps,
            speed=self.speed,
        )
        if len(ds) == 0:
            raise DataError(
                f"no training sequence has seq_len={self.seq_len} frames; lower data.seq_len"
            )
        sampler = self._balanced_sampler(ds) if self.sampling.balanced else None
        return DataLoader(
            ds,
            batch_size=self.batch_size,
            shuffle=sampler is None,
            sampler=sampler,
            drop_last=len(ds) > self.batch_size,
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
        )

    def _balanced_sampler(self, ds: ClipDataset):
        """``ds``'s clips drawn by ``sampling``'s weights; says what it does once per fit (on
        the first process of a distributed run)."""
        magnitudes = dataset_magnitudes(ds)
        weights = magnitude_weights(magnitudes, self.sampling.bin_deg, self.sampling.power)
        if self.trainer is None or self.trainer.is_global_zero:
            balanced, uniform = draw_shares(magnitudes, weights)
            log.info(
                "balanced sampling (bin_deg=%g, power=%g): clips with mean |steering| >= %g deg "
                "get %.1f%% of the draws (uniform: %.1f%%)",
                self.sampling.bin_deg,
                self.sampling.power,
                TURN_DEG,
                100 * balanced,
                100 * uniform,
            )
        return weighted_sampler(weights)

    def eval_dataloader(self, split: str, labelled_only: bool = True) -> DataLoader:
        ids = self._labelled(split) if labelled_only else self.split_ids(split)
        warmup = 0 if self.eval_context is None else self.eval_context - 1
        chunk = self.eval_chunk if self.eval_context is not None else 1 << 62
        ds = SequenceDataset(self.cache, ids, self.maps, chunk, warmup, speed=self.speed)
        sampler = ShardedEvalSampler(ds) if _distributed_world() > 1 else None
        return DataLoader(ds, batch_size=None, num_workers=0, sampler=sampler)

    def val_dataloader(self) -> DataLoader:
        return self.eval_dataloader("val")

    def test_dataloader(self) -> DataLoader:
        # unlabelled test sequences (e.g. LiVi-Set's) are predicted; metrics use labelled ones
        return self.eval_dataloader("test", labelled_only=False)

    def has_labels(self, split: str) -> bool:
        return bool(self._labelled(split))
