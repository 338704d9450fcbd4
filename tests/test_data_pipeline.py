"""Folder format, frame cache and DataModule: exact frames, atomic cache, clips, sequences."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from steerlab.data import cache as cache_mod
from steerlab.data.cache import build_frame_cache
from steerlab.data.camera import Crop, network_orientation_maps, normalise_orientation_maps
from steerlab.data.readers.folder import read_folder_dataset


def test_folder_round_trip(folder_dataset):
    scan = read_folder_dataset(folder_dataset)
    assert scan.problems == []
    splits = scan.splits
    assert [len(s) for s in splits["train"]] == [30, 25]
    seq = splits["train"][1]
    assert seq.name == "train/seq_01"
    assert seq.intrinsics.fx == pytest.approx(65.0)
    assert seq.steering_deg[0] == pytest.approx(-30.0)
    assert seq.extras["speed_mps"][0] == pytest.approx(10.0)
    assert np.allclose(np.diff(seq.timestamps_s), 0.1)


def test_folder_errors_name_file_and_line(folder_dataset):
    csv_path = folder_dataset / "val" / "seq_00" / "frames.csv"
    lines = csv_path.read_text().splitlines()
    lines[3] = lines[3].replace(lines[3].split(",")[3], "abc")
    csv_path.write_text("\n".join(lines) + "\n")
    (problem,) = read_folder_dataset(folder_dataset).problems
    assert str(problem).endswith("frames.csv:4: steering_deg 'abc' is not a number")
    assert (problem.sequence, problem.frames) == ("val/seq_00", (2,))
    (problem,) = read_folder_dataset(folder_dataset / "nope").problems
    assert "does not exist" in str(problem) and problem.fatal


def _train_only(scan):
    scan.splits = {"train": scan.splits["train"]}
    return scan


def _cache(scan, identity, folder, **kw):
    return build_frame_cache(
        scan, identity, folder, 20, 40, required_splits=("train",), progress=False, **kw
    )


def test_cache_holds_cropped_resized_rgb_frames(folder_dataset, tmp_path):
    crop = Crop(top=5, bottom=-5)
    scan = _train_only(read_folder_dataset(folder_dataset, crop))
    seqs = scan.splits["train"]
    cache = _cache(scan, {"id": 1}, tmp_path / "cache")
    assert cache.frames.shape == (55, 3, 20, 40) and cache.frames.dtype == np.uint8
    img = cv2.imread(str(seqs[1].image_paths[3]))[5:-5]
    want = cv2.resize(img, (40, 20), interpolation=cv2.INTER_AREA)[..., ::-1].transpose(2, 0, 1)
    np.testing.assert_array_equal(cache.frames[30 + 3], want)
    want_maps = network_orientation_maps(seqs[1].intrinsics, crop, 20, 40)
    np.testing.assert_allclose(cache.maps_rad[1], want_maps)
    assert cache.bytes_per_frame < 528_000 / 10  # the released code's float64 5-channel frame
    again = _cache(scan, {"id": 1}, tmp_path / "cache")
    assert again.path == cache.path  # reused, not rebuilt


def test_interrupted_cache_build_leaves_nothing_trusted(folder_dataset, tmp_path, monkeypatch):
    scan = _train_only(read_folder_dataset(folder_dataset))
    calls = {"n": 0}
    real = cache_mod.network_frame

    def failing(*a, **k):
        calls["n"] += 1
        if calls["n"] > 10:
            raise OSError("disk full")
        return real(*a, **k)

    monkeypatch.setattr(cache_mod, "network_frame", failing)
    with pytest.raises(OSError, match="disk full"):
        _cache(scan, {"id": 2}, tmp_path / "cache", threads=1)
    assert list((tmp_path / "cache").iterdir()) == []  # no final folder, no temporary left over
    monkeypatch.setattr(cache_mod, "network_frame", real)
    cache = _cache(scan, {"id": 2}, tmp_path / "cache")
    assert len(cache.frames) == 55


def test_training_clips_stay_inside_one_sequence(folder_datamodule):
    dm = folder_datamodule(seq_len=8, batch_size=3)
    torch.manual_seed(0)
    for _ in range(3):
        for batch in dm.train_dataloader():
            assert batch["frames"].shape[1:] == (8, 3, 20, 40)
            for sid, start in zip(batch["seq"].tolist(), batch["start"].tolist(), strict=True):
                s = dm.cache.sequences[sid]
                assert s.start <= start and start + 8 <= s.start + s.length
            # labels are each sequence's ramp: contiguous frames, in order
            d = torch.diff(batch["target"], dim=1)
            assert torch.all(d.abs() > 0) and torch.all(d.sign() == d[:, :1].sign())
    maps = normalise_orientation_maps(dm.cache.maps_rad[0], "scale")
    np.testing.assert_allclose(dm.maps[0], maps)


def test_evaluation_gives_every_frame_once(folder_datamodule):
    dm = folder_datamodule(seq_len=4, eval_context=4, eval_chunk=6)
    seen = []
    for item in dm.eval_dataloader("train"):
        w = item["warmup"]
        seen += [(item["seq"], item["frame0"] + w + i) for i in range(len(item["frames"]) - w)]
    want = [
        (sid, f) for sid in dm.split_ids("train") for f in range(dm.cache.sequences[sid].length)
    ]
    assert sorted(seen) == want


def test_mirrored_clips_carry_negated_labels_and_mirrored_maps(folder_datamodule):
    from steerlab.data.augment import mirror_orientation_maps

    dm = folder_datamodule(seq_len=8, augment={"flip_prob": 1.0})
    item = dm.train_dataloader().dataset[0]
    sid, start = item["seq"], item["start"]
    assert item["flipped"]
    np.testing.assert_array_equal(
        item["frames"].numpy(), dm.cache.frames[start : start + 8][..., ::-1]
    )
    np.testing.assert_allclose(item["target"].numpy(), -dm.cache.steering_deg[start : start + 8])
    want = normalise_orientation_maps(mirror_orientation_maps(dm.cache.maps_rad[sid]), "scale")
    np.testing.assert_allclose(item["maps"].numpy(), want)
    with pytest.raises(Exception, match="valid: flip_prob, brightness"):
        folder_datamodule(augment={"flip": 1.0})
