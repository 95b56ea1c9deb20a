"""Structured-light decoding and board detection on real captures (kamino410/procam-calibration).

``capture_0`` holds only the positive Gray images (OpenCV ``GrayCodePattern(1024, 768)`` order, every
other index) with white and black; ``capture_1..4`` only white and black. The captures are described
by the ``diffprocam.capture/1`` manifest that :func:`~diffprocam.pipelines.import_opencv_graycode` writes
next to links to the data (DESIGN §2: other tools' captures are described, not renamed).
"""

import json

import cv2
import numpy as np
import pytest

from diffprocam.boards import detect_chessboard
from diffprocam.pipelines import decode_view, import_opencv_graycode, read_grey
from diffprocam.structured_light import decode_quality

PROJECTOR = (1024, 768)
INNER = (9, 7)


@pytest.fixture(scope="module")
def real_capture(shared_data, tmp_path_factory):
    root = shared_data / "procam-calibration" / "sample_data"
    if not root.exists():
        pytest.skip("procam-calibration data not present")
    out = tmp_path_factory.mktemp("real_capture") / "capture"
    board = {"kind": "chessboard", "inner_corners": list(INNER), "square_m": 0.075}
    manifest = import_opencv_graycode(root, PROJECTOR, board, out)  # capture_0: its positives, white, black
    assert manifest.views == ["capture_0"]
    return out, manifest, root


def test_positives_only_decoding_is_dense_and_smooth(real_capture):
    capture_dir, manifest, _ = real_capture
    white, proj_map, valid = decode_view(capture_dir, manifest, "capture_0", 3.0)
    corners = detect_chessboard(white, INNER)
    assert corners is not None
    mask = np.zeros(valid.shape, np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(corners.astype(np.float32)).astype(np.int32), 1)
    board = mask > 0
    coverage_image, coverage_board = valid.mean(), valid[board].mean()
    # Smoothness: neighbouring camera pixels see neighbouring projector pixels (< 3 px apart).
    both = valid[:, 1:] & valid[:, :-1]
    jump = np.linalg.norm(proj_map[:, 1:] - proj_map[:, :-1], axis=-1)[both]
    smooth = float(np.mean(jump <= 3.0))
    quality = decode_quality(proj_map[..., 0], proj_map[..., 1], valid, region=board)
    print(
        f"\nreal capture_0 (positives only): decoded {100 * coverage_image:.1f}% of the image, "
        f"{100 * coverage_board:.1f}% of the board; {100 * smooth:.2f}% of neighbour pairs within 3 px; "
        f"on the board median |2nd difference| u {float(quality.smoothness_px[0]):.2f} "
        f"v {float(quality.smoothness_px[1]):.2f} px, mean u {float(quality.mean_second_difference_px[0]):.3f} "
        f"v {float(quality.mean_second_difference_px[1]):.3f} px, > 2 px: u {100 * float(quality.outliers[0]):.2f}% "
        f"v {100 * float(quality.outliers[1]):.2f}%"
    )
    # Black print returns < 20 grey levels of projector light (white − black ≈ 9–13 there): those
    # pixels are masked as shadow, so about half the board (its white squares) decodes.
    assert coverage_image > 0.5 and coverage_board > 0.45
    assert smooth > 0.97
    assert float(np.max(quality.smoothness_px)) <= 0.5 and float(np.max(quality.outliers)) < 0.01
    # The projector's image on the board: columns and rows span a plausible part of 1024x768.
    u, v = proj_map[board & valid, 0], proj_map[board & valid, 1]
    assert 0 <= u.min() < u.max() < PROJECTOR[0] and 0 <= v.min() < v.max() < PROJECTOR[1]


@pytest.mark.parametrize("robust", [False, True])
def test_decode_cli_on_the_positives_only_pose(real_capture, tmp_path, capsys, robust):
    from diffprocam.cli import main

    capture_dir, _, _ = real_capture
    args = ["decode", str(capture_dir), "--out", str(tmp_path), "--min-contrast", "3", "--json"]
    assert main(args + (["--robust"] if robust else [])) == 0
    view = json.loads(capsys.readouterr().out)["views"][0]
    print(f"\ndiffprocam decode{' --robust' if robust else ''} capture_0: coverage {100 * view['coverage']:.1f}% "
          f"(of lit pixels {100 * view['coverage_lit']:.1f}%), shadow {100 * view['shadow']:.1f}%, undecodable "
          f"{100 * view['undecodable']:.1f}%, median confidence {view['median_confidence']:.2f}, "
          f"median |2nd difference| {view['smoothness_px']}, mean {view['mean_second_difference_px']}, "
          f"> 2 px {view['jumps_over_2px']}")  # fmt: skip
    assert view["coverage"] > 0.5 and view["coverage_lit"] > 0.75
    assert max(view["jumps_over_2px"].values()) < 0.01
    confidence = np.load(tmp_path / "capture_0" / "confidence.npy", allow_pickle=False)
    assert confidence.shape == (1024, 1280) and 0 <= confidence.min() <= confidence.max() <= 1


def test_chessboard_found_in_every_pose(real_capture):
    _, _, root = real_capture
    for view in sorted(p for p in root.iterdir() if p.is_dir()):
        corners = detect_chessboard(read_grey(view / "graycode_40.png"), INNER)
        assert corners is not None, view.name
        assert corners.shape == (INNER[0] * INNER[1], 2)
