"""Bad data: every problem reported at once with its file (and line), or skipped on request;
changed data never served from a stale cache."""

from __future__ import annotations

import logging
import shutil

import numpy as np
import pytest
from helpers.folder_data import make_folder_dataset
from helpers.layouts import write_livi, write_pandora, write_udacity_recording

from steerlab.data.datamodule import SteeringDataModule
from steerlab.data.dataset_sources import FolderSource, LiviSource, PandoraSource, UdacitySource
from steerlab.data.problems import DataProblemsError, Problem, resolve_problems
from steerlab.errors import ConfigError

LIVI = {"train": {"1": 10, "2": 12}, "val": {"3": 10}, "test": {"4": 8}}


def setup_dm(source, tmp_path, **kw):
    dm = SteeringDataModule(
        source, tmp_path / "cache", seq_len=4, height=20, width=40, progress=False, **kw
    )
    dm.setup("fit")
    return dm


def problems_of(source, tmp_path) -> list[str]:
    with pytest.raises(DataProblemsError) as info:
        setup_dm(source, tmp_path)
    return [str(p) for p in info.value.problems]


def replace_line(path, lineno, text):
    lines = path.read_text().splitlines()
    lines[lineno - 1] = text
    path.write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------------- each case
def test_missing_root_and_missing_split_folder(tmp_path):
    (p,) = problems_of(LiviSource(tmp_path / "nowhere"), tmp_path)
    assert p == f"{tmp_path / 'nowhere'}: dataset root does not exist or is not a folder"
    write_livi(tmp_path / "d", LIVI)
    shutil.rmtree(tmp_path / "d" / "val")
    assert problems_of(LiviSource(tmp_path / "d"), tmp_path) == [
        f"{tmp_path / 'd' / 'val'}: missing split folder val/"
    ]


def test_label_count_differs_from_image_count(tmp_path):
    root = tmp_path / "d"
    write_livi(root, LIVI)
    (root / "train" / "2" / "dvr_66x200" / "3.jpg").unlink()  # line 4 has no image
    (p,) = problems_of(LiviSource(root), tmp_path)
    assert p == (
        f"{root}/train/2/behavior.csv: 12 labels for 11 images in dvr_66x200/ "
        "(line i labels image (i-1).jpg); lines without an image: 4 (3.jpg)"
    )
    csv = root / "train" / "1" / "behavior.csv"
    csv.write_text("\n".join(csv.read_text().splitlines()[:7]) + "\n")  # 7 lines, 10 images
    found = problems_of(LiviSource(root), tmp_path)
    assert (
        f"{csv}: 7 labels for 10 images in dvr_66x200/ (line i labels image (i-1).jpg); "
        "images without a line: 7.jpg, 8.jpg, 9.jpg" in found
    )


def test_non_numeric_and_nan_labels_name_file_and_line(tmp_path):
    root = tmp_path / "d"
    write_livi(root, LIVI)
    csv = root / "val" / "3" / "behavior.csv"
    replace_line(csv, 5, "abc,12.0")
    replace_line(csv, 7, "nan,12.0")
    replace_line(csv, 8, "3.5")
    assert problems_of(LiviSource(root), tmp_path) == [
        f"{csv}:5: angle 'abc' is not a number",
        f"{csv}:7: angle is 'nan', not a finite number",
        f"{csv}:8: expected 2 fields (angle,speed), found 1",
    ]


def test_missing_empty_and_undecodable_images(tmp_path):
    root = make_folder_dataset(tmp_path / "rec", {"train": [12, 10], "val": [8], "test": [8]})
    images = root / "train" / "seq_00" / "images"
    (images / "000002.jpg").unlink()
    (images / "000004.jpg").write_bytes(b"")
    (images / "000006.jpg").write_bytes(b"not a jpeg at all" * 10)
    frames = root / "train" / "seq_00" / "frames.csv"
    assert problems_of(FolderSource(root), tmp_path) == [
        f"{images}/000002.jpg: image not found (listed at {frames}:4)",
        f"{images}/000004.jpg: image file is empty (listed at {frames}:6)",
        f"{images}/000006.jpg: cannot decode image (listed at {frames}:8)",
    ]


def test_image_of_the_wrong_size(tmp_path):
    root = make_folder_dataset(tmp_path / "rec", {"train": [12], "val": [8], "test": [8]})
    from helpers.layouts import write_jpeg

    img = root / "val" / "seq_00" / "images" / "000001.jpg"
    write_jpeg(img, 64, 40, 0.0)
    (p,) = problems_of(FolderSource(root), tmp_path)
    assert p.startswith(f"{img}: image is 64x40, its camera model is for 80x40 images")


def test_match_txt_record_cut_short(tmp_path):
    root = tmp_path / "p"
    write_pandora(root, {"train": {"a": 5}, "val": {"b": 4}, "test": {"c": 3}})
    match = root / "train" / "a" / "match.txt"
    lines = match.read_text().splitlines()
    match.write_text("\n".join(lines[:-3]) + "\n")  # the 5th record loses its last 3 lines
    (p,) = problems_of(PandoraSource(root), tmp_path)
    assert p.startswith(f"{match}:33: the record starting here is cut short: 5 of 8 lines")


def test_duplicate_timestamps(tmp_path):
    root = tmp_path / "u"
    for i, name in enumerate(("r1", "r2", "r3", "r4")):
        write_udacity_recording(root / name, 8, seed=i, shuffle=False)
    csv = root / "r1" / "interpolated.csv"
    lines = csv.read_text().splitlines()
    # rows 9..16 are the center camera's (header, then 8 left rows); repeat one timestamp
    fields = lines[11].split(",")
    dup = lines[12].split(",")
    dup[1] = fields[1]
    lines[12] = ",".join(dup)
    csv.write_text("\n".join(lines) + "\n")
    (p,) = problems_of(UdacitySource(root), tmp_path)
    assert p == f"{csv}:13: duplicate timestamp {float(fields[1]):.9g} (also at line 12)"

    folder = make_folder_dataset(tmp_path / "rec", {"train": [12], "val": [8], "test": [8]})
    frames = folder / "val" / "seq_00" / "frames.csv"
    rows = frames.read_text().splitlines()
    stamp = rows[3].split(",")[2]
    row = rows[4].split(",")
    row[2] = stamp
    rows[4] = ",".join(row)
    frames.write_text("\n".join(rows) + "\n")
    (p,) = problems_of(FolderSource(folder), tmp_path / "f")
    assert p == f"{frames}:5: duplicate timestamp_s {float(stamp):.9g} (also at line 4)"


def test_empty_split(tmp_path):
    root = tmp_path / "d"
    write_livi(root, LIVI)
    shutil.rmtree(root / "val" / "3")
    assert problems_of(LiviSource(root), tmp_path) == [
        f"{root / 'val'}: the val split is empty (no sequences)"
    ]


# --------------------------------------------------------------------------- all at once
def test_every_problem_is_reported_at_once(tmp_path):
    root = tmp_path / "d"
    write_livi(root, LIVI)
    replace_line(root / "train" / "1" / "behavior.csv", 2, "left,3")
    (root / "train" / "2" / "dvr_66x200" / "5.jpg").write_bytes(b"\xff\xd8garbage")
    (root / "val" / "3" / "behavior.csv").unlink()
    with pytest.raises(DataProblemsError) as info:
        setup_dm(LiviSource(root), tmp_path)
    text = str(info.value)
    assert text.splitlines()[0] == f"dataset livi at {root}: 4 problems"
    assert f"{root}/train/1/behavior.csv:2: angle 'left' is not a number" in text
    assert f"{root}/train/2/dvr_66x200/5.jpg: cannot decode image" in text
    assert f"{root}/val/3/behavior.csv: not found (val sequences need labels)" in text
    assert f"{root / 'val'}: the val split is empty (no sequences)" in text
    assert "dataset.on_bad_frame=skip" in text
    assert not (tmp_path / "cache").exists() or not any(
        p.name[0] != "." for p in (tmp_path / "cache").iterdir()
    )  # nothing cached from bad data


# --------------------------------------------------------------------------- skip
def test_skip_drops_bad_frames_and_splits_sequences(tmp_path, caplog):
    root = tmp_path / "d"
    write_livi(root, LIVI)
    csv = root / "train" / "2" / "behavior.csv"
    replace_line(csv, 5, "x,1")  # frame 4 of 12
    (root / "train" / "1" / "dvr_66x200" / "9.jpg").write_bytes(b"")  # last frame of 10
    with caplog.at_level(logging.WARNING, logger="steerlab.data"):
        dm = setup_dm(LiviSource(root, on_bad_frame="skip"), tmp_path)
    names = {s.name: s.length for s in dm.cache.sequences}
    assert names == {
        "train/1[0:9]": 9,
        "train/2[0:4]": 4,
        "train/2[5:12]": 7,
        "val/3": 10,
        "test/4": 8,
    }
    assert dm.cache.dropped_frames == 2 and len(dm.cache.skipped) == 2
    second = next(s for s in dm.cache.sequences if s.name == "train/2[5:12]")
    assert second.first_frame == 5
    # the kept frames keep their labels
    labels = np.loadtxt(
        csv, delimiter=",", usecols=0, converters={0: lambda s: float(s) if s != "x" else np.nan}
    )
    np.testing.assert_allclose(
        dm.cache.steering_deg[second.start : second.start + 7], labels[5:], atol=1e-4
    )
    assert "dropped 2 bad frames" in caplog.text
    # a clip never spans the gap: clips come from within one segment
    assert all(
        dm.cache.sequences[sid].length >= 4 for sid, _, _ in dm.train_dataloader().dataset.clips
    )


def test_skip_cannot_fix_a_missing_split(tmp_path):
    root = tmp_path / "d"
    write_livi(root, LIVI)
    shutil.rmtree(root / "test")
    with pytest.raises(DataProblemsError, match="missing split folder test/"):
        setup_dm(LiviSource(root, on_bad_frame="skip"), tmp_path)


def test_resolve_problems_segments_by_hand():
    from steerlab.data.camera import Intrinsics
    from steerlab.data.sequence import Sequence

    seq = Sequence(
        "train/a",
        "train",
        [f"{i}.jpg" for i in range(10)],
        np.arange(10.0),
        np.zeros(10),
        Intrinsics(1, 1, 0, 0, 4, 4),
    )
    probs = [Problem("f", "bad", 3, "train/a", (0,)), Problem("f", "bad", 7, "train/a", (5, 6))]
    segs = resolve_problems("d", "/r", [seq], probs, "skip", required_splits=("train",))
    assert [(s.start, s.stop) for s in segs] == [(1, 5), (7, 10)]
    with pytest.raises(DataProblemsError, match="2 problems"):
        resolve_problems("d", "/r", [seq], probs, "error", required_splits=("train",))
    with pytest.raises(ConfigError, match="on_bad_frame='drop'.*error, skip"):
        resolve_problems("d", "/r", [seq], probs, "drop")


# --------------------------------------------------------------------------- stale caches
def test_changed_data_rebuilds_the_cache(tmp_path):
    root = tmp_path / "d"
    write_livi(root, LIVI)
    first = setup_dm(LiviSource(root), tmp_path).cache
    again = setup_dm(LiviSource(root), tmp_path).cache
    assert again.path == first.path  # unchanged data: reused
    replace_line(root / "val" / "3" / "behavior.csv", 1, "33.5,10")
    changed = setup_dm(LiviSource(root), tmp_path).cache
    assert changed.path != first.path
    val = next(s for s in changed.sequences if s.name == "val/3")
    assert changed.steering_deg[val.start] == pytest.approx(33.5)
    # an image rewritten in place also counts
    from helpers.layouts import write_jpeg

    write_jpeg(root / "train" / "1" / "dvr_66x200" / "0.jpg", 200, 66, 99.0, seed=5)
    assert setup_dm(LiviSource(root), tmp_path).cache.path != changed.path
