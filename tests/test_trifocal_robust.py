"""Trifocal fits of matches with gross outliers, and the ``diffprocam fit trifocal`` command."""

import json

import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.fit import _trifocal as tri
from diffprocam.io import TrifocalCalibration, load
from diffprocam.models._trifocal import transfer_point, trifocal_from_cameras
from experiments.trifocal_scene import cube_scene  # noqa: E402

N, N_OUTLIERS = 60, 3  # 5 % gross outliers


@pytest.fixture(scope="module")
def matches():
    """Cube scene with σ = 0.5 px; three triplets get one view's point moved by 20–80 px."""
    P, _, _, x = cube_scene(n=N, sigma=0.5, seed=11)
    rng = np.random.default_rng(7)
    bad = rng.choice(N, N_OUTLIERS, replace=False)
    clean, x = x, x.copy()
    for view, i in zip((0, 1, 2), bad, strict=True):
        direction = rng.normal(size=2)
        x[view, i] += rng.uniform(20, 80) * direction / np.linalg.norm(direction)
    inlier = np.ones(N, bool)
    inlier[bad] = False
    return P, x, inlier, clean


def test_robust_fit_keeps_the_true_inliers_and_reaches_the_true_residual(matches):
    P_true, x, inlier, _ = matches
    fit = tri.fit_trifocal(*x, method="gold")  # robust=None: must detect the outliers by itself
    assert fit.robust
    assert np.array_equal(np.asarray(fit.inliers), inlier)
    residuals, _ = tri.trifocal_reprojection_residuals(P_true, *x)  # per point, cameras fixed
    true_rms = float(np.sqrt(np.mean(np.asarray(residuals)[inlier] ** 2)))
    assert fit.rms_px <= true_rms
    assert fit.rms_px > 0.8 * true_rms  # not overfitted: 18 parameters on 57 points barely lower it
    # the fitted tensor transfers inliers to view 3 at the noise level
    x3, valid = transfer_point(fit.T, x[0][inlier], x[1][inlier])
    assert bool(np.all(valid)) and np.median(np.linalg.norm(x3 - x[2][inlier], axis=1)) < 2.0
    T_true = np.asarray(trifocal_from_cameras(*P_true))
    assert abs(abs(np.sum(np.asarray(fit.T) * T_true)) / np.linalg.norm(T_true) - 1.0) < 1e-3


def test_non_robust_fit_is_dragged_by_outliers_and_clean_data_stays_non_robust(matches):
    _, x, _, x_clean = matches
    dragged = tri.fit_trifocal(*x, method="gold", robust=False)
    assert dragged.rms_px > 3.0
    clean = tri.fit_trifocal(*x_clean, method="linear")
    assert not clean.robust and bool(np.all(clean.inliers))


def test_ransac_is_deterministic(matches):
    _, x, inlier, _ = matches
    first = np.asarray(tri.ransac_trifocal(*x, threshold_px=3.0, seed=5))
    assert np.array_equal(first, np.asarray(tri.ransac_trifocal(*x, threshold_px=3.0, seed=5)))
    assert np.array_equal(first, inlier)


def _write_csv(path, x):
    rows = np.concatenate(x, axis=1)
    lines = ["x1,y1,x2,y2,x3,y3"] + [",".join(f"{v:.6f}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def test_cli_writes_a_trifocal_file(matches, tmp_path, capsys):
    _, x, inlier, _ = matches
    csv_path, out = tmp_path / "corr.csv", tmp_path / "tri.json"
    _write_csv(csv_path, x)
    assert main(["fit", "trifocal", str(csv_path), "--method", "gold", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robust"] and summary["inliers"] == int(inlier.sum()) and summary["n"] == N
    calibration = load(out)
    assert isinstance(calibration, TrifocalCalibration)
    assert calibration.T.shape == (3, 3, 3) and calibration.P.shape == (3, 3, 4)
    assert calibration.inliers == int(inlier.sum()) and calibration.n == N
    assert abs(calibration.rms_px - summary["rms_px"]) < 1e-12
    assert json.loads(out.read_text())["format"] == "diffprocam.trifocal/1"


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("x1,y1,x2,y2,x3\n1,2,3,4,5\n")
    assert main(["fit", "trifocal", str(bad), "--out", str(tmp_path / "t.json")]) == 2
    err = capsys.readouterr().err
    assert "y3" in err and err.count("\n") == 1
    few = tmp_path / "few.csv"
    few.write_text("x1,y1,x2,y2,x3,y3\n" + "1,2,3,4,5,6\n" * 3)
    assert main(["fit", "trifocal", str(few), "--out", str(tmp_path / "t.json")]) == 2
    assert "at least 7" in capsys.readouterr().err
    nan = tmp_path / "nan.csv"
    nan.write_text("x1,y1,x2,y2,x3,y3\n" + "1,2,3,4,5,nan\n" * 8)
    assert main(["fit", "trifocal", str(nan), "--out", str(tmp_path / "t.json")]) == 2
    assert "line 2" in capsys.readouterr().err


def test_many_outliers_are_detected_too():
    """30 % outliers drag a non-robust fit so much that no single residual stands out; the median does."""
    P_true, _, _, x = cube_scene(n=N, sigma=0.5, seed=101)
    rng = np.random.default_rng(1)
    bad = rng.choice(N, 18, replace=False)
    x = x.copy()
    for i in bad:
        direction = rng.normal(size=2)
        x[rng.integers(3), i] += rng.uniform(10, 100) * direction / np.linalg.norm(direction)
    fit = tri.fit_trifocal(*x)
    assert fit.robust and int(np.sum(fit.inliers)) == N - 18
    assert not np.any(np.asarray(fit.inliers)[bad])
    residuals, _ = tri.trifocal_reprojection_residuals(P_true, *x)
    assert fit.rms_px <= float(np.sqrt(np.mean(np.delete(np.asarray(residuals), bad) ** 2)))
