"""Distortion model selection: the Wald approximation against exact refits, the admissibility bound,
forced models, and the command line's ``--distortion``.

The rig is the half-size default rig (camera ``k3 = 0``, projector with no tangential term), 6 views of
synthetic corners with 0.1 px noise, so that the exact answer for every candidate is a refit away.
"""

import argparse
import warnings

import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.cli.calibrate_procam import _MODELS, _distortion
from diffprocam.fit import DISTORTION_MODELS, ProcamOptions, calibrate_procam
from diffprocam.models import RigidTransform
from diffprocam.sim import Chessboard, default_procam_rig, sample_board_poses


@pytest.fixture(scope="module")
def views():
    rig = default_procam_rig(0.5)
    board = Chessboard(RigidTransform.identity(), (9, 6), 0.03, 0.02)
    X = np.asarray(board.corners())
    rng = np.random.default_rng(2)
    cams, projs = [], []
    for T in sample_board_poses(rig, board, 6, seed=2):
        p = T.apply(jnp.asarray(X))
        cams.append(np.asarray(rig.camera.project(p)) + rng.normal(0, 0.1, (len(X), 2)))
        projs.append(
            np.asarray(rig.projector.project(rig.T_projector_camera.apply(p)))
            + rng.normal(0, 0.1, (len(X), 2))
        )
    return rig, [X] * 6, cams, projs


def _fit(views, **options):
    rig, boards, cams, projs = views
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return calibrate_procam(
            boards, cams, projs, rig.camera.size, rig.projector.size, ProcamOptions(**options)
        )


def test_wald_statistic_matches_the_exact_refit(views):
    """Δχ² of holding terms at zero: the Wald approximation from the full fit against the exact cost
    increase of refitting without them (2 × the cost difference in units of the full fit's σ²)."""
    full = _fit(views, distortion="k1k2p1p2k3")
    for camera_model, projector_model in (("k1k2p1p2", "k1k2k3"), ("k1k2", "k1k2")):
        restricted = _fit(views, distortion={"camera": camera_model, "projector": projector_model})
        held = np.zeros(24, bool)
        for offset, model in ((4, camera_model), (13, projector_model)):
            held[offset : offset + 5] = ~np.asarray(DISTORTION_MODELS[model])
        theta, block = full.params[held], full.cov[np.ix_(held, held)]
        approx = float(theta @ np.linalg.solve(block, theta))
        r_full = np.concatenate([full.residuals_camera, full.residuals_projector], axis=1).reshape(-1, 2)
        r_rest = np.concatenate(
            [restricted.residuals_camera, restricted.residuals_projector], axis=1
        ).reshape(-1, 2)
        w = np.repeat([1 / full.sigma_px["camera"] ** 2, 1 / full.sigma_px["projector"] ** 2],
                      full.residuals_camera.shape[1])  # fmt: skip
        w = np.tile(w, len(full.residuals_camera)) * 2.0  # per axis: σ_axis² = σ²/2
        exact_sse = float(np.sum(w * np.sum(r_rest**2, axis=1)) - np.sum(w * np.sum(r_full**2, axis=1)))
        sigma2 = float(np.sum(w * np.sum(r_full**2, axis=1))) / (2 * len(r_full) - 24 - 6 * 6)
        exact = exact_sse / sigma2
        print(
            f"\ncamera {camera_model}, projector {projector_model}: Wald Δχ² {approx:.2f}, exact {exact:.2f}"
        )
        assert abs(approx - exact) <= 0.1 * max(exact, 5.0)


def test_auto_keeps_correlated_terms_and_reports_the_evidence(views):
    auto = _fit(views)
    selection = auto.model_selection
    assert selection is not None and selection.criterion == "aic"
    rows = {
        device: {r["model"]: r for r in selection.candidates[device]} for device in ("camera", "projector")
    }
    # Holding k3 at 0 would make the stated σ of k2 several times too small (k2 and k3 correlate):
    # not admissible, whatever the criterion says.
    assert (
        not rows["camera"]["k1k2p1p2"]["admissible"] and rows["camera"]["k1k2p1p2"]["sigma_inflation"] > 1.25
    )
    # A model without distortion is refuted by the data (the camera has k1 = −0.12).
    assert rows["camera"]["none"]["delta_chi2"] > 1000
    assert all(device in " ".join(selection.lines()) for device in ("camera", "projector"))
    assert auto.distortion_models == selection.chosen


def test_forced_models_hold_their_terms_at_zero(views):
    forced = _fit(views, distortion={"camera": "k1k2", "projector": "none"})
    assert forced.model_selection is None
    assert forced.distortion_models == {"camera": "k1k2", "projector": "none"}
    np.testing.assert_array_equal(np.asarray(forced.camera.dist)[2:], 0.0)
    np.testing.assert_array_equal(np.asarray(forced.projector.dist), 0.0)
    assert forced.std["camera.k3"] == 0.0 and forced.std["camera.k1"] > 0.0


def test_options_and_command_line_refuse_unknown_models():
    with pytest.raises(ValueError, match="projector distortion model"):
        ProcamOptions(distortion={"projector": "rational"})
    with pytest.raises(ValueError, match="criterion"):
        ProcamOptions(criterion="cv")
    assert set(_MODELS) == set(DISTORTION_MODELS)
    assert _distortion("camera=k1k2,projector=auto") == {"camera": "k1k2", "projector": "auto"}
    with pytest.raises(argparse.ArgumentTypeError):
        _distortion("lens=k1")
    with pytest.raises(argparse.ArgumentTypeError):
        _distortion("k4")
