"""Captures in OpenCV ``GrayCodePattern`` order (kamino410/procam-calibration's layout) import as shipped.

The pattern order is checked against a transcription of OpenCV's ``GrayCodePattern_Impl::generate``
(opencv_contrib ``modules/structured_light/src/graycodepattern.cpp``; the contrib module is not in
this environment's OpenCV), on real data (the kamino410 sample's positives decode to a smooth map) and
end to end on a simulated capture written in that order, which imports and calibrates to its truth.
"""

import json
import math
import os
import pathlib
import shutil

import cv2
import numpy as np
import pytest

from diffprocam.boards import Board
from diffprocam.cli import main
from diffprocam.io import load, save
from diffprocam.pipelines import CaptureImportError, decode_view, import_opencv_graycode
from diffprocam.structured_light import gray_code_patterns, opencv_graycode_manifest


def opencv_generate(width: int, height: int) -> list[np.ndarray]:
    """OpenCV's ``GrayCodePattern::generate`` then ``getImagesForShadowMasks`` (white, black), loop for loop."""
    n_cols = math.ceil(math.log(width) / math.log(2.0))
    n_rows = math.ceil(math.log(height) / math.log(2.0))
    pattern = [np.zeros((height, width), np.uint8) for _ in range(2 * (n_cols + n_rows))]
    for j in range(width):
        num, prev = j, j % 2
        for k in range(n_cols):
            num //= 2
            rem = num % 2
            flag = 255 if rem != prev else 0
            pattern[2 * n_cols - 2 * k - 2][:, j] = flag
            pattern[2 * n_cols - 2 * k - 1][:, j] = 255 - flag
            prev = rem
    for i in range(height):
        num, prev = i, i % 2
        for k in range(n_rows):
            num //= 2
            rem = num % 2
            flag = 255 if rem != prev else 0
            pattern[2 * n_rows - 2 * k - 2 + 2 * n_cols][i, :] = flag
            pattern[2 * n_rows - 2 * k - 1 + 2 * n_cols][i, :] = 255 - flag
            prev = rem
    return pattern + [np.full((height, width), 255, np.uint8), np.zeros((height, width), np.uint8)]


@pytest.mark.parametrize("size", [(1024, 768), (1280, 800), (37, 20)])
def test_manifest_describes_opencv_generate_image_by_image(size):
    width, height = size
    expected = opencv_generate(width, height)
    manifest = opencv_graycode_manifest(width, height)
    assert [image.file for image in manifest.images] == [
        f"graycode_{i:02d}.png" for i in range(len(expected))
    ]
    ours, our_manifest = gray_code_patterns(width, height)
    by_role = {
        (e.role, e.axis, e.bit, e.inverted): image for e, image in zip(our_manifest.images, ours, strict=True)
    }
    for entry, image in zip(manifest.images, expected, strict=True):
        np.testing.assert_array_equal(by_role[(entry.role, entry.axis, entry.bit, entry.inverted)], image,
                                      err_msg=entry.file)  # fmt: skip
    if size == (1024, 768):  # the kamino410 sample: 10 + 10 bits, 42 images (its SOURCE.md)
        assert len(manifest.images) == 42 and manifest.images[20].axis == "y" and manifest.images[20].bit == 9
    positives = opencv_graycode_manifest(width, height, inverted=False)
    assert [e.file for e in positives.images] == [e.file for e in manifest.images if not e.inverted]


def _write_opencv_patterns(folder: pathlib.Path, width: int, height: int) -> None:
    folder.mkdir()
    manifest = opencv_graycode_manifest(width, height)
    for entry, image in zip(manifest.images, opencv_generate(width, height), strict=True):
        cv2.imwrite(str(folder / entry.file), image)
    save(manifest, folder)


@pytest.fixture(scope="module")
def opencv_layout_capture(tmp_path_factory):
    """A simulated 5-pose capture stored as kamino410 stores one: capture_N/graycode_XX.png, nothing else;
    capture_5 lost its last image. Returns (source folder, truth, projector size)."""
    import diffprocam

    root = tmp_path_factory.mktemp("opencv_layout")
    width, height = 512, 320  # the simulated projector at scale 0.4
    _write_opencv_patterns(root / "patterns", width, height)
    simulated = root / "simulated"
    diffprocam.simulate_procam_capture(simulated, views=6, scale=0.4, seed=3, patterns=root / "patterns")
    src = root / "sample_data"
    src.mkdir()
    for i in range(6):
        shutil.copytree(simulated / f"view_{i:02d}", src / f"capture_{i}")
    (src / "capture_5" / "graycode_37.png").unlink()
    return src, load(simulated / "truth.json"), (width, height)


def test_import_writes_links_and_names_the_source_images(opencv_layout_capture, tmp_path, capsys):
    src, _, (width, height) = opencv_layout_capture
    out = tmp_path / "capture"
    args = ["capture", "import", str(src), "--layout", "opencv-graycode", "--projector", f"{width}x{height}",
            "--board", "9x6", "--square", "0.03", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "skipped: capture_5 (37 of 38 images)" in captured.out
    assert "capture_5: 37 of 38 images (missing graycode_37.png); view skipped" in captured.err
    manifest = load(out)
    assert manifest.views == [f"capture_{i}" for i in range(5)]
    assert [e.file for e in manifest.patterns.images] == [f"graycode_{i:02d}.png" for i in range(38)]
    assert manifest.board == {"kind": "chessboard", "inner_corners": [9, 6], "square_m": 0.03}
    assert manifest.extra["import"]["skipped"][0]["missing"] == ["graycode_37.png"]
    for view in manifest.views:
        assert (out / view).is_symlink() and (out / view).resolve() == (src / view).resolve()
    assert main(args) == 2  # out is no longer empty
    assert "not an empty folder" in capsys.readouterr().err


def test_calibrate_procam_imports_on_the_fly_and_finds_the_truth(opencv_layout_capture, tmp_path, capsys):
    src, truth, (width, height) = opencv_layout_capture
    out = tmp_path / "rig.json"
    args = ["calibrate", "procam", str(src), "--layout", "opencv-graycode", "--projector", f"{width}x{height}",
            "--board", "9x6", "--square", "0.03", "--out", str(out), "--json"]  # fmt: skip
    assert main(args) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["views_used"] == 5 and summary["skipped_views"] == ["capture_5"]
    assert "diffprocam calibrate procam: warning: capture_5:" in captured.err
    rig = load(out)
    assert abs(float(rig.projector.fx) / float(truth.projector.fx) - 1) < 0.02
    assert abs(float(rig.camera.fx) / float(truth.camera.fx) - 1) < 0.02
    baseline = np.linalg.norm(np.asarray(truth.T_projector_camera.t))
    assert (
        np.linalg.norm(np.asarray(rig.T_projector_camera.t) - np.asarray(truth.T_projector_camera.t))
        < 0.03 * baseline
    )


def test_import_errors_say_what_is_missing(opencv_layout_capture, tmp_path, capsys):
    src, _, _ = opencv_layout_capture
    board = Board.parse("9x6", square_m=0.03)
    with pytest.raises(CaptureImportError, match="no view holds the 42 images .* for 1024x768"):
        import_opencv_graycode(src, (1024, 768), board)  # the wrong projector size: bits that do not exist
    with pytest.raises(CaptureImportError, match="no sub-folder holds graycode"):
        import_opencv_graycode(tmp_path, (512, 320), board)
    assert main(["calibrate", "procam", str(src), "--layout", "opencv-graycode", "--projector", "512x320",
                 "--board", "9x6", "--out", str(tmp_path / "rig.json")]) == 2  # fmt: skip
    assert "--layout opencv-graycode needs --square" in capsys.readouterr().err
    assert (
        main(["calibrate", "procam", str(src), "--square", "0.03", "--out", str(tmp_path / "rig.json")]) == 2
    )
    assert "--square: only with --layout" in capsys.readouterr().err


# --- the real kamino410/procam-calibration sample ------------------------------------------------------

KAMINO = {
    "projector_size": (1024, 768),
    "board": {"kind": "chessboard", "inner_corners": [9, 7], "square_m": 0.075},
}


def test_shipped_subset_imports_its_positives_only_pose(shared_data):
    """The shared copy (SOURCE.md) keeps capture_0's positives with white and black and only white and
    black of capture_1..4: the one decodable view is kept with the positives' manifest, four are skipped."""
    src = shared_data / "procam-calibration" / "sample_data"
    notes = []
    manifest = import_opencv_graycode(src, **KAMINO, progress=notes.append)
    assert manifest.views == ["capture_0"] and len(manifest.patterns.images) == 22
    assert [s["view"] for s in manifest.extra["import"]["skipped"]] == [f"capture_{i}" for i in range(1, 5)]
    assert len(notes) == 4 and all("2 of 22 images" in note for note in notes)
    white, proj_map, valid = decode_view(src, manifest, "capture_0", 3.0)
    both = valid[:, 1:] & valid[:, :-1]
    jump = np.linalg.norm(proj_map[:, 1:] - proj_map[:, :-1], axis=-1)[both]
    assert valid.mean() > 0.5 and np.mean(jump <= 3.0) > 0.97  # a wrong bit order would scramble the map


def full_kamino_sample(shared_data) -> pathlib.Path:
    """The upstream sample with all 42 images of all 5 poses: ``DIFFPROCAM_PROCAM_SAMPLE`` (a copy of
    upstream's sample_data/), else the shared folder when it is complete; skips otherwise."""
    src = pathlib.Path(
        os.environ.get("DIFFPROCAM_PROCAM_SAMPLE", shared_data / "procam-calibration" / "sample_data")
    )
    complete = [v for v in sorted(src.glob("capture_*")) if len(list(v.glob("graycode_*.png"))) >= 42]
    if len(complete) < 5:
        pytest.skip(f"{src}: {len(complete)} of the sample's 5 poses hold all 42 images (the shared copy is a "
                    "subset, SOURCE.md); set DIFFPROCAM_PROCAM_SAMPLE to upstream's full sample_data/")  # fmt: skip
    return src


@pytest.mark.slow
def test_full_upstream_sample_imports_and_calibrates(shared_data, tmp_path, capsys):
    src = full_kamino_sample(shared_data)
    out = tmp_path / "rig.json"
    assert main(["calibrate", "procam", str(src), "--layout", "opencv-graycode", "--projector", "1024x768",
                 "--board", "9x7", "--square", "0.075", "--out", str(out), "--cross-validate", "--json"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    print(f"\nkamino410 sample: {summary}")
    assert summary["views_used"] == 5 and summary["skipped_views"] == []
    # upstream's re-run (SOURCE.md): camera RMS 0.316 px, projector 0.346 px, stereo 0.575 px
    assert summary["rms_px"]["camera"] < 0.5 and summary["rms_px"]["projector"] < 0.6
    assert 1800 < summary["projector"]["fx"] < 2150  # upstream's re-run: 1980.6 (1973 at CALIB_FIX_K3)
