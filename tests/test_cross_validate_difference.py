"""Two calibrations from disjoint views, compared as mappings against their uncertainties.

With the right lens models the difference over its predicted σ behaves as the norm of a 2-D unit
Gaussian over √2 (median ≈ 0.83); with a lens model too simple for the rig it is far above 1: the
test for model error that no single calibration's covariance can show (mrcal). Checked both ways on
the "wide" rig of :func:`diffprocam.sim.lens_procam_rig` (camera and projector with k3 ≠ 0), 8 views
of synthetic corners.
"""

import warnings

import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.fit import ProcamOptions, calibrate_procam, cross_validation_difference
from diffprocam.models import RigidTransform
from diffprocam.sim import Chessboard, lens_procam_rig, sample_board_poses


@pytest.fixture(scope="module")
def views():
    rig = lens_procam_rig("wide")
    board = Chessboard(RigidTransform.identity(), (9, 6), 0.05, 0.02)
    X = np.asarray(board.corners())
    rng = np.random.default_rng(4)
    cams, projs = [], []
    for T in sample_board_poses(rig, board, 8, seed=4, distance=(0.5, 0.9)):
        p = T.apply(jnp.asarray(X))
        cams.append(np.asarray(rig.camera.project(p)) + rng.normal(0, 0.1, (len(X), 2)))
        projs.append(
            np.asarray(rig.projector.project(rig.T_projector_camera.apply(p)))
            + rng.normal(0, 0.15, (len(X), 2))
        )
    return rig, [X] * 8, cams, projs


def _difference(views, distortion):
    rig, boards, cams, projs = views
    options = ProcamOptions(distortion=distortion)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = calibrate_procam(boards, cams, projs, rig.camera.size, rig.projector.size, options)
    return cross_validation_difference(boards, cams, projs, fit, options, step_px=32)


def test_difference_matches_the_uncertainty_with_the_right_models(views):
    cv = _difference(views, "auto")
    assert [list(half) for half in cv.views] == [[0, 2, 4, 6], [1, 3, 5, 7]]
    assert cv.difference_px.shape == cv.sigma_px.shape == (3, len(cv.v), len(cv.u))
    print(f"\nright models: median |Δ|/σ {cv.ratio:.2f}")
    assert 0.4 <= cv.ratio <= 1.3
    summary = cv.to_json()
    assert summary["median_ratio"] == pytest.approx(cv.ratio) and len(summary["median_sigma_px"]) == 3


def test_difference_exposes_a_lens_model_that_is_too_simple(views):
    cv = _difference(views, "k1")  # one radial term for lenses with three
    print(f"\nk1 only: median |Δ|/σ {cv.ratio:.2f}")
    assert cv.ratio > 1.2  # honest models give about 0.83
