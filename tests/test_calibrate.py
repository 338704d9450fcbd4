"""Camera calibration (``steerlab.calibrate``) on chessboard photos rendered by a known camera."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from helpers.chessboard import known_camera, standard_views, write_views
from helpers.commands import one_error_line, run_command

from steerlab.data.calibration import read_calibration
from steerlab.data.chessboard import CalibrationResult, calibrate_from_images, find_corners
from steerlab.errors import ConfigError, DataError

CAM = known_camera()  # 640x480, fx=520, fy=508, cx=331.5, cy=226, barrel distortion


@pytest.fixture(scope="module")
def poses():
    return standard_views(CAM)


@pytest.fixture(scope="module")
def boards(tmp_path_factory, poses) -> Path:
    """12 JPEG photos of a 9x6 (inner corners) board, rendered once for the module."""
    folder = tmp_path_factory.mktemp("boards")
    write_views(folder, CAM, poses, seed=0)
    return folder


@pytest.fixture(scope="module")
def result(boards) -> CalibrationResult:
    return calibrate_from_images(boards, pattern=(9, 6))


def copy_folder(src: Path, dst: Path, names: list[str] | None = None) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    for path in sorted(src.iterdir()):
        if names is None or path.name in names:
            shutil.copy(path, dst / path.name)
    return dst


def blank_photo(path: Path, width: int = 640, height: int = 480) -> Path:
    rng = np.random.default_rng(1)
    img = np.clip(rng.normal(180, 3, (height, width)), 0, 255).astype(np.uint8)
    assert cv2.imwrite(str(path), img)
    return path


# --------------------------------------------------------------------------- the test renderer
def test_detected_corners_match_the_renderers_projection(boards, poses):
    """The renderer's photos put the corners where projectPoints (the true camera) says."""
    errors = []
    for path, pose in zip(sorted(boards.glob("*.jpg")), poses, strict=True):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        corners = find_corners(gray, (9, 6))
        assert corners is not None, path.name
        errors.append(corners.reshape(-1, 2) - CAM.project(CAM.object_points(), pose))
    err = np.concatenate(errors)
    assert np.sqrt((err**2).sum(axis=1).mean()) < 0.2  # measured 0.10 px
    assert np.abs(err).max() < 0.6  # measured 0.34 px (a 23x23 window gives several px)


# --------------------------------------------------------------------------- the library
def test_recovers_the_known_camera(result):
    K, dist = CAM.K, CAM.dist
    i = result.intrinsics
    assert (i.width, i.height) == (640, 640 * 3 // 4)
    assert len(result.used) == 12 and result.skipped == []
    # measured over 5 noise seeds: fx, fy within 0.06 %, cx, cy within 0.3 px, k1 within 0.005
    assert i.fx == pytest.approx(K[0, 0], rel=3e-3)
    assert i.fy == pytest.approx(K[1, 1], rel=3e-3)
    assert abs(i.cx - K[0, 2]) < 1.0
    assert abs(i.cy - K[1, 2]) < 1.0
    assert result.distortion.shape == (5,)
    assert abs(result.distortion[0] - dist[0]) < 0.015
    assert np.all(np.abs(result.distortion[2:4] - dist[2:4]) < 5e-4)  # p1, p2: signs, order
    assert result.rms < 0.25  # measured 0.093 px
    np.testing.assert_allclose(result.camera_matrix, [[i.fx, 0, i.cx], [0, i.fy, i.cy], [0, 0, 1]])

    # the whole model: each pixel's undistorted ray, where the boards cover the image
    u, v = np.meshgrid(np.linspace(60, 579, 27), np.linspace(60, 419, 19))
    pixels = np.stack([u, v], axis=-1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-9)
    true = cv2.undistortPoints(pixels, K, dist, criteria=crit).reshape(-1, 2)
    est = cv2.undistortPoints(pixels, result.camera_matrix, result.distortion, criteria=crit)
    gap_px = np.linalg.norm((est.reshape(-1, 2) - true) * [K[0, 0], K[1, 1]], axis=1)
    assert gap_px.max() < 2.0  # measured 0.96 px


def test_square_size_does_not_change_the_intrinsics(boards, result):
    other = calibrate_from_images(boards, pattern=[9, 6], square_size=25.0)
    assert other.intrinsics.fx == pytest.approx(result.intrinsics.fx, rel=1e-6)
    assert other.intrinsics.cy == pytest.approx(result.intrinsics.cy, abs=1e-4)
    np.testing.assert_allclose(other.distortion, result.distortion, atol=1e-6)


def test_skips_blank_corrupt_and_other_size_photos(tmp_path, boards, result):
    folder = copy_folder(boards, tmp_path / "photos")
    blank_photo(folder / "blank.png")
    (folder / "corrupt.jpg").write_bytes(b"\xff\xd8 this is not a JPEG")
    (folder / "empty.bmp").write_bytes(b"")
    small = cv2.resize(cv2.imread(str(folder / "view_00.jpg")), (320, 240))
    cv2.imwrite(str(folder / "zz_small.jpg"), small)
    (folder / "notes.txt").write_text("not a photo, not listed")

    res = calibrate_from_images(folder, pattern=(9, 6))
    assert [p.name for p in res.used] == [p.name for p in result.used]
    reasons = {p.name: r for p, r in res.skipped}
    assert set(reasons) == {"blank.png", "corrupt.jpg", "empty.bmp", "zz_small.jpg"}
    assert "no complete 9x6 chessboard" in reasons["blank.png"]
    assert "decoded" in reasons["corrupt.jpg"] and "decoded" in reasons["empty.bmp"]
    assert "320x240" in reasons["zz_small.jpg"] and "640x480" in reasons["zz_small.jpg"]
    assert res.intrinsics == result.intrinsics  # the skipped photos change nothing


def test_written_file_round_trips_through_the_folder_reader(tmp_path, result):
    out = result.write(tmp_path / "sub" / "calibration.yaml")
    intr, dist = read_calibration(out)
    assert intr == result.intrinsics
    np.testing.assert_allclose(dist, result.distortion, rtol=0, atol=0)
    data = yaml.safe_load(out.read_text())
    assert data["boards_used"] == 12 and data["pattern"] == [9, 6]
    assert data["rms_px"] == pytest.approx(result.rms)
    with pytest.raises(ConfigError, match="is a folder"):
        result.write(tmp_path)


def test_too_few_boards_names_the_count_and_the_pattern(tmp_path, boards):
    folder = copy_folder(boards, tmp_path / "few", ["view_00.jpg", "view_01.jpg"])
    blank_photo(folder / "blank.jpg")
    with pytest.raises(DataError) as info:
        calibrate_from_images(folder, pattern=(9, 6))
    msg = str(info.value)
    assert str(folder) in msg and "2 of 3 photos" in msg and "at least 3" in msg
    assert "9x6" in msg and "inner corners" in msg and "\n" not in msg


def test_squares_instead_of_inner_corners_says_so(tmp_path, boards):
    names = ["view_00.jpg", "view_01.jpg", "view_02.jpg"]
    folder = copy_folder(boards, tmp_path / "three", names)
    with pytest.raises(DataError) as info:
        calibrate_from_images(folder, pattern=(10, 7))  # the board has 10x7 squares
    msg = str(info.value)
    assert "0 of 3 photos" in msg and "10x7" in msg and "pattern=[9,6]" in msg


@pytest.mark.parametrize(
    "pattern", [[1, 6], [9], [9, 6, 3], "9x6", [9.5, 6], [True, 6], None, 9, [9, -6]]
)
def test_bad_pattern_is_a_config_error_naming_pattern(boards, pattern):
    with pytest.raises(ConfigError, match=r"^pattern="):
        calibrate_from_images(boards, pattern=pattern)


@pytest.mark.parametrize("square_size", [0, -1.0, "1", None])
def test_bad_square_size_is_a_config_error(boards, square_size):
    with pytest.raises(ConfigError, match=r"^square_size="):
        calibrate_from_images(boards, square_size=square_size)


def test_missing_folder_and_folder_without_photos(tmp_path):
    with pytest.raises(DataError, match="folder not found"):
        calibrate_from_images(tmp_path / "nope")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(DataError, match=r"no photos found .*\.jpg"):
        calibrate_from_images(tmp_path)
    with pytest.raises(DataError, match="not a folder"):
        calibrate_from_images(tmp_path / "notes.txt")


# --------------------------------------------------------------------------- the command line
def test_cli_json_prints_one_object_and_writes_the_file(tmp_path, boards):
    """The real command line, in a subprocess."""
    folder = copy_folder(boards, tmp_path / "photos")
    blank_photo(folder / "blank.png")
    args = (f"images={folder}", "pattern=[9,6]", "out=cal.yaml", "output=json")
    proc = run_command("calibrate", tmp_path, *args, root=tmp_path / "root")
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1, proc.stdout
    got = json.loads(lines[0])
    assert set(got) == {
        "out", "width", "height", "fx", "fy", "cx", "cy", "distortion", "rms_px",
        "boards_used", "skipped",
    }  # fmt: skip
    out = tmp_path / "cwd" / "cal.yaml"  # relative to the user's cwd
    assert got["out"] == str(out) and out.is_file()
    assert (got["width"], got["height"], got["boards_used"]) == (640, 480, 12)
    assert got["fx"] == pytest.approx(CAM.K[0, 0], rel=3e-3)
    assert len(got["distortion"]) == 5 and got["rms_px"] < 0.25
    reason = "no complete 9x6 chessboard (inner corners) found"
    assert got["skipped"] == [{"image": str(folder / "blank.png"), "reason": reason}]
    intr, _ = read_calibration(out)
    assert intr.fx == pytest.approx(got["fx"])
    # Hydra's folder goes under STEERLAB_ROOT, nothing else lands in the user's cwd
    assert [p.name for p in (tmp_path / "cwd").iterdir()] == ["cal.yaml"]
    assert (tmp_path / "root" / "outputs" / "calibrate").is_dir()


# the command's main() in this process (``cli``) from here on
def test_cli_text_names_skipped_photos_and_the_result(tmp_path, boards, cli):
    folder = copy_folder(boards, tmp_path / "photos")
    (folder / "broken.jpg").write_bytes(b"nope")
    out = tmp_path / "cal.yaml"
    proc = cli("calibrate", f"images={folder}", f"out={out}", root=tmp_path / "root")
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = proc.stdout
    assert f"skipped {folder / 'broken.jpg'}: cannot be decoded" in text
    assert "used 12 of 13 photos" in text and "RMS reprojection error" in text
    assert "fx=" in text and "k1, k2, p1, p2, k3" in text and f"wrote {out}" in text
    assert out.is_file()


def test_cli_folder_without_boards_exits_2_with_one_line(tmp_path, cli):
    folder = tmp_path / "blank"
    folder.mkdir()
    for k in range(3):
        blank_photo(folder / f"b{k}.jpg")
    proc = cli("calibrate", f"images={folder}", "pattern=[9,6]", "out=cal.yaml")
    one_error_line(proc, str(folder), "0 of 3 photos")
    assert not (tmp_path / "cwd" / "cal.yaml").exists()


def test_cli_bad_pattern_and_missing_option_exit_2(boards, cli):
    proc = cli("calibrate", f"images={boards}", "pattern=[1,6]", "out=cal.yaml")
    assert one_error_line(proc).startswith("steerlab: error: pattern=[1, 6]")
    one_error_line(cli("calibrate", "out=cal.yaml"), "images is required")


@pytest.mark.parametrize("kind", ["binary", "folder"])
def test_a_calibration_that_is_no_yaml_file_is_named(tmp_path, kind):
    path = tmp_path / "cal.yaml"
    if kind == "binary":
        path.write_bytes(b"\xff\xd8\xff\xe0 a jpeg")
    else:
        path.mkdir()
    with pytest.raises(DataError, match=f"{path}: (not a calibration YAML|is a folder)"):
        read_calibration(path)
