"""Next-best board pose: the predicted improvement against the improvement a real added view gives.

After 6 synthetic views of the half-size default rig, :func:`diffprocam.fit.next_best_pose` suggests a
pose and predicts the RMS mapping 1σ with it added. The view is then simulated at that pose and the rig
recalibrated: the covariance of the new calibration must show the improvement predicted (within 25 %),
and beat the same view count with the board held where the others already were.
"""

import warnings

import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.fit import calibrate_procam, next_best_pose, projector_uncertainty_map
from diffprocam.fit._uncertainty import board_depths
from diffprocam.models import RigidTransform
from diffprocam.sim import Chessboard, default_procam_rig, sample_board_poses


def _observe(rig, X, T, rng):
    p = T.apply(jnp.asarray(X))
    return (np.asarray(rig.camera.project(p)) + rng.normal(0, 0.1, (len(X), 2)),
            np.asarray(rig.projector.project(rig.T_projector_camera.apply(p))) + rng.normal(0, 0.1, (len(X), 2)))  # fmt: skip


def _calibrate(rig, X, views):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return calibrate_procam([X] * len(views), [c for c, _ in views], [p for _, p in views], rig.camera.size,
                                rig.projector.size)  # fmt: skip


def _rms_sigma(calibration, depth):
    return float(np.sqrt(np.nanmean(projector_uncertainty_map(calibration, depth, step_px=32) ** 2)))


@pytest.fixture(scope="module")
def advised():
    rig = default_procam_rig(0.5)
    board = Chessboard(RigidTransform.identity(), (9, 6), 0.03, 0.02)
    X = np.asarray(board.corners())
    rng = np.random.default_rng(8)
    views = [_observe(rig, X, T, rng) for T in sample_board_poses(rig, board, 6, seed=8)]
    before = _calibrate(rig, X, views)
    return rig, X, views, before, next_best_pose(before, X), rng


def test_advice_is_a_line_and_a_pose_inside_both_images(advised):
    rig, _, _, _, advice, _ = advised
    assert advice.advice.startswith("next board pose: ") and " px" in advice.advice
    assert advice.candidates > 10
    for uv, device in ((advice.corners_camera, rig.camera), (advice.corners_projector, rig.projector)):
        assert np.all(uv >= 0) and np.all(uv <= np.array(device.size) - 1)
    now, after = advice.rms_sigma_px
    assert after < now


def test_the_advised_view_shrinks_the_uncertainty_as_predicted(advised):
    rig, X, views, before, advice, rng = advised
    after = _calibrate(rig, X, views + [_observe(rig, X, advice.T_camera_board, rng)])
    depth = float(np.median(board_depths(before)))
    measured = _rms_sigma(after, depth) / _rms_sigma(before, depth)
    predicted = advice.rms_sigma_px[1] / advice.rms_sigma_px[0]
    # A seventh view where the others were: a repeat of the first pose.
    first = RigidTransform.from_rvec_tvec(before.T_camera_board[0, :3], before.T_camera_board[0, 3:])
    repeat = _calibrate(rig, X, views + [_observe(rig, X, first, rng)])
    repeated = _rms_sigma(repeat, depth) / _rms_sigma(before, depth)
    print(
        f"\nRMS mapping 1σ ratio: predicted {predicted:.3f}, measured {measured:.3f}, a repeated pose {repeated:.3f}"
    )
    assert measured == pytest.approx(predicted, rel=0.25)
    assert measured < repeated
