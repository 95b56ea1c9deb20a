"""Camera corners by the blurred X-junction fit, and dense board points in the procam bundle adjustment."""

import warnings

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from diffprocam.boards import detect_chessboard
from diffprocam.fit._procam import calibrate_procam, cross_validate
from diffprocam.fit._procam_dense import dense_board_points
from diffprocam.fit._procam_xjunction import default_half_window, refine_chessboard_corners
from diffprocam.models import RigidTransform
from diffprocam.sim import (
    Chessboard,
    ImagingModel,
    camera_rays,
    capture,
    default_procam_rig,
    sample_board_poses,
    trace_procam_geometry,
)

INNER = (9, 6)


def _board(pose):
    return Chessboard(pose, INNER, 0.03, 0.02)


def _nearest(detected, truth):
    return truth[np.argmin(np.linalg.norm(detected[:, None] - truth[None], axis=-1), axis=1)]


def test_xjunction_fit_beats_cornersubpix_on_simulated_views():
    """Half-size default rig, 3×3 rays per pixel, 0.6 px blur, 1 grey level noise: cornerSubPix is off
    by ~0.06 px RMS (pixel locking on sharp edges), the model fit by well under half of that."""
    rig = default_procam_rig(0.5)
    model = ImagingModel(supersample=3)
    rays = camera_rays(rig.camera, 3)
    white = jnp.full((rig.projector.height, rig.projector.width), 255.0, jnp.float32)
    X = np.asarray(_board(RigidTransform.identity()).corners())
    before, after = [], []
    detected = []
    for i, pose in enumerate(sample_board_poses(rig, _board(RigidTransform.identity()), 3, seed=0)):
        geometry = trace_procam_geometry((_board(pose),), rig, rays, model)
        image = np.asarray(capture(geometry, white, jax.random.key(i), model))
        corners = detect_chessboard(image, INNER)
        truth = np.asarray(rig.camera.project(pose.apply(jnp.asarray(X))))
        detected.append((image, corners, _nearest(corners, truth)))
    window = default_half_window([c for _, c, _ in detected], INNER)
    assert 3 <= window <= 12
    for image, corners, truth in detected:
        refined = refine_chessboard_corners(image, corners, INNER, half_window=window)
        before.append(np.linalg.norm(corners - truth, axis=1))
        after.append(np.linalg.norm(refined - truth, axis=1))
    rms_before = np.sqrt(np.mean(np.concatenate(before) ** 2))
    rms_after = np.sqrt(np.mean(np.concatenate(after) ** 2))
    assert rms_before > 0.04  # the detector's floor this fit removes
    assert rms_after < 0.035 and rms_after < 0.6 * rms_before, (rms_before, rms_after)


def test_xjunction_fit_is_exact_on_an_analytic_corner_and_keeps_bad_fits():
    """An ideal blurred 8-bit chessboard with sheared edges: the fit finds every centre to 0.02 px; a corner
    the fit would move too far keeps its input."""
    from scipy.special import erf

    v, u = np.mgrid[0:120, 0:140].astype(float)
    nx, ny = INNER
    spacing = 12.0
    origin = np.array([20.3, 25.7])
    a, b = np.array([1.0, 0.15]), np.array([-0.1, 1.0])  # sheared grid directions
    grid = origin + spacing * (np.arange(nx)[None, :, None] * a + np.arange(ny)[:, None, None] * b)
    corners = grid.reshape(-1, 2)
    # Grid coordinates (i, j) of every pixel; the edges are the lines of integer i or j, and
    # sin(π i)·(its spacing)/π is the signed distance to the nearest one close to it.
    ij = (np.stack([u, v], -1) - origin) @ np.linalg.inv(np.stack([a, b], 1)).T / spacing
    gap_i = spacing * abs(a @ np.array([b[1], -b[0]])) / np.linalg.norm(b)
    gap_j = spacing * abs(b @ np.array([a[1], -a[0]])) / np.linalg.norm(a)
    d_i, d_j = np.sin(np.pi * ij[..., 0]) * gap_i / np.pi, np.sin(np.pi * ij[..., 1]) * gap_j / np.pi
    sigma = 0.8
    image = 0.5 + 0.35 * erf(d_i / (np.sqrt(2) * sigma)) * erf(d_j / (np.sqrt(2) * sigma))
    image = np.round(255 * image).astype(np.uint8)
    noisy = corners + np.random.default_rng(0).uniform(-0.3, 0.3, corners.shape)
    refined = refine_chessboard_corners(image, noisy, INNER, half_window=5)
    assert np.max(np.linalg.norm(refined - corners, axis=1)) < 0.02
    far = refine_chessboard_corners(image, noisy, INNER, half_window=5, max_shift_px=1e-6)
    np.testing.assert_array_equal(far, noisy)


def _synthetic_views(rig, n_views, seed):
    board = _board(RigidTransform.identity())
    X = np.asarray(board.corners())
    views = []
    for T in sample_board_poses(rig, board, n_views, seed=seed):
        cam = np.asarray(rig.camera.project(T.apply(jnp.asarray(X))))
        proj = np.asarray(rig.projector.project(rig.T_projector_camera.apply(T.apply(jnp.asarray(X)))))
        # Exact decoded map over the camera image: ray ∩ board plane → projector.
        h, w = rig.camera.height, rig.camera.width
        vv, uu = np.mgrid[0:h, 0:w]
        uv = np.stack([uu.ravel(), vv.ravel()], -1).astype(float)
        rays = np.asarray(rig.camera.unproject(jnp.asarray(uv), jnp.ones(len(uv))))
        R, t = np.asarray(T.R), np.asarray(T.t)
        points = rays * ((R[:, 2] @ t) / (rays @ R[:, 2]))[:, None]
        q = np.asarray(rig.projector.project(rig.T_projector_camera.apply(jnp.asarray(points))))
        views.append((X, cam, proj, q.reshape(h, w, 2)))
    return views


def test_dense_points_recover_the_rig_and_reject_decoding_errors():
    rig = default_procam_rig(0.25)
    views = _synthetic_views(rig, 5, seed=2)
    rng = np.random.default_rng(1)
    boards, cams, projs, dense = [], [], [], []
    for X, cam, proj, projector_map in views:
        valid = np.ones(projector_map.shape[:2], bool)
        vv, uu = np.mgrid[0 : valid.shape[0], 0 : valid.shape[1]]
        dark = (uu // 5 + vv // 5) % 2 == 0
        brightness = np.where(dark, 10.0, 200.0)  # "black squares": dropped
        points = dense_board_points(cam, projector_map, valid, brightness, max_points=300)
        assert 50 < len(points.camera_uv) <= 300
        u, v = points.camera_uv.astype(int).T
        assert not dark[v, u].any()
        hull = cv2.convexHull(cam.astype(np.float32))
        assert all(cv2.pointPolygonTest(hull, tuple(map(float, p)), False) >= 0 for p in points.camera_uv)
        noisy = points.projector_uv + rng.normal(0, 0.05, points.projector_uv.shape)
        wrong = rng.random(len(noisy)) < 0.05
        noisy[wrong] += rng.uniform(50, 200, (wrong.sum(), 2))  # wrong bits
        boards.append(X)
        cams.append(cam + rng.normal(0, 0.03, cam.shape))
        projs.append(proj + rng.normal(0, 0.03, proj.shape))
        dense.append((points.camera_uv, noisy))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate_procam(boards, cams, projs, rig.camera.size, rig.projector.size, dense=dense)
        held_out = cross_validate(boards, cams, projs, result, dense=dense)
    kept = result.dense_used.sum()
    total = sum(len(d[0]) for d in dense)
    assert 0.9 * total < kept < total  # the wrong bits are gated out, the rest kept
    assert abs(result.rms_dense_px - 0.05 * np.sqrt(2)) < 0.02
    assert abs(result.sigma_px["dense"] - 0.05 * np.sqrt(2)) < 0.02
    assert abs(float(result.projector.fx) - float(rig.projector.fx)) < 5 * result.std["projector.fx"]
    assert abs(float(result.projector.cy) - float(rig.projector.cy)) < 5 * result.std["projector.cy"]
    assert np.all(held_out < 0.2)
