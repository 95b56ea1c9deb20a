"""Honest uncertainty on rigs whose lenses the default rig does not have, against the simulator's truth.

Two rigs of :func:`diffprocam.sim.lens_procam_rig` ("k3": a 6th-order radial term on both devices;
"wide": a wide-angle camera and a ceiling-mount projector, both with ``k3 ≠ 0``), 8 board views of a
9×6 board of 50 mm squares, corner noise σ = 0.1 px (camera) and 0.15 px (projector) per axis. The
calibration chooses its lens models from one noise draw; 64 more draws are calibrated at once
(:func:`diffprocam.fit.monte_carlo_procam`, one ``jax.vmap``). Checked two-sided against the truth:

- the normalised squared error of every estimated parameter, ``mean (θ̂ − θ)² / σ̂²``, in [0.33, 2]
  (1 for an honest covariance; an inflated σ gives less, a deflated one more);
- the stated 95 % intervals of the parameters and 95 % ellipses of the mapping camera pixel + depth →
  projector pixel contain the truth 90–99 % of the time;
- the mapping error over the working volume is no worse than that of the OpenCV Moreno–Taubin pipeline
  (each device by ``calibrateCamera``, then ``stereoCalibrate`` with the intrinsics fixed) on the same
  corners, with whichever of its default flags and ``CALIB_FIX_K3`` does better on the rig. (On
  rendered images, where the corner detector's bias enters, ``tests/test_procam.py`` compares the whole
  pipelines.)
"""

import warnings

import cv2
import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.fit import PARAMETER_NAMES, calibrate_procam, monte_carlo_procam
from diffprocam.fit._procam import _calibrated_rig, _map_point
from diffprocam.models import RigidTransform, so3_log
from diffprocam.sim import LENS_RIGS, Chessboard, lens_procam_rig, sample_board_poses

N_VIEWS, REPEATS = 8, 64
SIGMA = (0.1, 0.15)  # camera, projector corner noise per axis, px


def _truth_vector(rig, near_rvec):
    """The rig as the calibration's 24 parameters; the rotation vector taken in the representation
    nearest ``near_rvec`` (a half turn, as the ceiling mount's, has two)."""
    rvec = np.asarray(so3_log(rig.T_projector_camera.R))
    angle = np.linalg.norm(rvec)
    alternative = rvec * (1.0 - 2.0 * np.pi / angle) if angle > 0 else rvec
    if np.linalg.norm(alternative - near_rvec) < np.linalg.norm(rvec - near_rvec):
        rvec = alternative
    device = lambda d: np.r_[[float(d.fx), float(d.fy), float(d.cx), float(d.cy)], np.asarray(d.dist)[:5]]  # noqa: E731
    return np.r_[device(rig.camera), device(rig.projector), rvec, np.asarray(rig.T_projector_camera.t)]


@pytest.fixture(scope="module", params=LENS_RIGS)
def study(request):
    rig = lens_procam_rig(request.param)
    board = Chessboard(RigidTransform.identity(), (9, 6), 0.05, 0.02)
    X = np.asarray(board.corners())
    poses = sample_board_poses(rig, board, N_VIEWS, seed=1, distance=(0.5, 0.9))
    points = np.stack([np.asarray(T.apply(jnp.asarray(X))) for T in poses])
    cam = np.asarray(rig.camera.project(jnp.asarray(points)))
    proj = np.asarray(rig.projector.project(rig.T_projector_camera.apply(jnp.asarray(points))))
    rng = np.random.default_rng(7)
    noisy_cam = cam + rng.normal(0, SIGMA[0], cam.shape)
    noisy_proj = proj + rng.normal(0, SIGMA[1], proj.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nominal = calibrate_procam([X] * N_VIEWS, list(noisy_cam), list(noisy_proj), rig.camera.size,
                                   rig.projector.size)  # fmt: skip
    return {"name": request.param, "rig": rig, "X": X, "cam": cam, "proj": proj, "nominal": nominal,
            "truth": _truth_vector(rig, nominal.params[18:21]), "depths": (points[..., 2].min(), points[..., 2].max())}  # fmt: skip


@pytest.fixture(scope="module")
def repeats(study):
    rng = np.random.default_rng(11)
    cam = study["cam"][None] + rng.normal(0, SIGMA[0], (REPEATS, *study["cam"].shape))
    proj = study["proj"][None] + rng.normal(0, SIGMA[1], (REPEATS, *study["proj"].shape))
    params, cov = monte_carlo_procam(study["nominal"], [study["X"]] * N_VIEWS, cam, proj)
    return params, cov


def test_the_lens_models_chosen_include_the_true_k3(study):
    models = study["nominal"].distortion_models
    evidence = study["nominal"].model_selection
    assert evidence is not None and set(evidence.chosen) == {"camera", "projector"}
    # Both projectors have k3 != 0, and so has each camera: no model holding k3 at 0 may be chosen.
    for device in ("camera", "projector"):
        assert models[device].endswith("k3"), (device, models, evidence.lines())
    # The Wald approximation of the cost of dropping every distortion term is large, and exact
    # enough for the chosen (full) model: zero.
    rows = {row["model"]: row for row in evidence.candidates["projector"]}
    assert rows["none"]["delta_chi2"] > 100 and evidence.delta_chi2_refit == 0.0


@pytest.mark.slow
def test_normalised_squared_error_is_one_per_parameter(study, repeats):
    params, cov = repeats
    var = np.diagonal(cov, axis1=1, axis2=2)
    free = var[0] > 0
    assert free.sum() == 24  # every term estimated (the chosen models are the full ones)
    nse = np.mean((params[:, free] - study["truth"][free]) ** 2 / var[:, free], axis=0)
    names = np.asarray(PARAMETER_NAMES)[free]
    print(f"\n{study['name']}: NSE per parameter over {REPEATS} repeats: "
          + ", ".join(f"{n} {v:.2f}" for n, v in zip(names, nse, strict=True)))  # fmt: skip
    assert np.all((nse >= 0.33) & (nse <= 2.0)), dict(zip(names, np.round(nse, 2), strict=True))
    assert 0.8 <= nse.mean() <= 1.25  # the average over 24 parameters has a much smaller spread


@pytest.mark.slow
def test_95_percent_regions_contain_the_truth_90_to_99_percent(study, repeats):
    params, cov = repeats
    var = np.diagonal(cov, axis1=1, axis2=2)
    inside = np.abs(params - study["truth"]) <= 1.96 * np.sqrt(var)
    parameter_coverage = float(inside[:, var[0] > 0].mean())
    # The mapping at 20 points (camera pixel + depth) spread over the working volume: 2-D ellipses.
    rig = study["rig"]
    rng = np.random.default_rng(3)
    uv = rng.uniform([80, 60], [560, 420], (20, 2))
    depth = rng.uniform(0.55, 0.85, 20)
    truth = np.asarray(
        rig.projector.project(
            rig.T_projector_camera.apply(rig.camera.unproject(jnp.asarray(uv), jnp.asarray(depth)))
        )
    )
    template, constants = _calibrated_rig(study["nominal"])
    unravel = jax.flatten_util.ravel_pytree(template)[1]

    def mapping(theta):
        model = eqx.combine(unravel(theta), constants)
        return jax.vmap(lambda u, d: _map_point(model, u, d))(jnp.asarray(uv), jnp.asarray(depth))

    p = np.asarray(jax.vmap(mapping)(jnp.asarray(params)))  # (r, 20, 2)
    J = np.asarray(jax.vmap(jax.jacfwd(mapping))(jnp.asarray(params)))  # (r, 20, 2, 24)
    S = np.einsum("rnip,rpq,rnjq->rnij", J, cov, J)
    e = p - truth[None]
    d2 = np.einsum("rni,rnij,rnj->rn", e, np.linalg.inv(S), e)
    mapping_coverage = float(np.mean(d2 <= 5.991))  # χ²₂ 95 %
    print(f"\n{study['name']}: 95 % coverage over {REPEATS} repeats: parameters {parameter_coverage:.3f}, "
          f"mapping ellipses {mapping_coverage:.3f}")  # fmt: skip
    assert 0.90 <= parameter_coverage <= 0.99
    assert 0.90 <= mapping_coverage <= 0.99


def _opencv_moreno_taubin(X, cam, proj, rig, flags):
    """``(K1, d1, K2, d2, R, t)`` of the OpenCV pipeline."""
    obj = [X.astype(np.float32)] * len(cam)
    cams, projs = [c.astype(np.float32) for c in cam], [p.astype(np.float32) for p in proj]
    _, K1, d1, _, _ = cv2.calibrateCamera(obj, cams, rig.camera.size, None, None, flags=flags)
    _, K2, d2, _, _ = cv2.calibrateCamera(obj, projs, rig.projector.size, None, None, flags=flags)
    _, K1, d1, K2, d2, R, T, _, _ = cv2.stereoCalibrate(obj, cams, projs, K1, d1, K2, d2, None,
                                                        flags=cv2.CALIB_FIX_INTRINSIC)  # fmt: skip
    return K1, d1.ravel(), K2, d2.ravel(), R, T.ravel()


def _ours(theta):
    """``(K1, d1, K2, d2, R, t)`` of a calibration's parameter vector (:data:`PARAMETER_NAMES`)."""
    K = lambda v: np.array([[v[0], 0, v[2]], [0, v[1], v[3]], [0, 0, 1.0]])  # noqa: E731
    return (
        K(theta[:4]),
        theta[4:9],
        K(theta[9:13]),
        theta[13:18],
        cv2.Rodrigues(theta[18:21])[0],
        theta[21:24],
    )


def _working_volume(study, n=3000):
    """Camera pixels inside the hull of every observed corner and depths within the boards' range, with
    the true projector pixels they map to."""
    rig = study["rig"]
    hull = cv2.convexHull(study["cam"].reshape(-1, 2).astype(np.float32))
    rng = np.random.default_rng(5)
    uv = rng.uniform([0, 0], [rig.camera.width - 1, rig.camera.height - 1], (n, 2))
    uv = uv[[cv2.pointPolygonTest(hull, (float(a), float(b)), False) >= 0 for a, b in uv]]
    depth = rng.uniform(study["depths"][0], study["depths"][1], len(uv))
    points = rig.camera.unproject(jnp.asarray(uv), jnp.asarray(depth))
    return uv, depth, np.asarray(rig.projector.project(rig.T_projector_camera.apply(points)))


def _mapping_error(model, volume):
    """Mean projector-pixel error of camera pixel + depth → projector pixel (OpenCV's undistortion and
    projection, an independent implementation of the model) over ``volume``."""
    K1, d1, K2, d2, R, t = model
    uv, depth, truth = volume
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), K1, d1, None, None, criteria).reshape(-1, 2)  # fmt: skip
    points = np.concatenate([xy * depth[:, None], depth[:, None]], axis=1)
    mapped = cv2.projectPoints(points, cv2.Rodrigues(R)[0], t, K2, d2)[0].reshape(-1, 2)
    return float(np.mean(np.linalg.norm(mapped - truth, axis=1)))


@pytest.mark.slow
def test_mapping_error_against_the_opencv_pipeline(study, repeats):
    """Mean over 16 noise draws of the mapping error: ours (the repeats of the Monte-Carlo study) and the
    OpenCV pipeline's on the same draws, with its better flag set on this rig."""
    rig = study["rig"]
    params, _ = repeats
    volume = _working_volume(study)
    ours = np.mean([_mapping_error(_ours(theta), volume) for theta in params[:16]])
    rng = np.random.default_rng(11)  # the repeats' draws
    cam = study["cam"][None] + rng.normal(0, SIGMA[0], (REPEATS, *study["cam"].shape))
    proj = study["proj"][None] + rng.normal(0, SIGMA[1], (REPEATS, *study["proj"].shape))
    peer = {name: np.mean([_mapping_error(_opencv_moreno_taubin(study["X"], cam[r], proj[r], rig, flags), volume)
                           for r in range(16)])
            for name, flags in (("default flags", 0), ("CALIB_FIX_K3", cv2.CALIB_FIX_K3))}  # fmt: skip
    best = min(peer.values())
    print(f"\n{study['name']}: mapping error over the working volume (mean of 16 draws, projector px): ours "
          f"{ours:.3f}, OpenCV Moreno-Taubin " + ", ".join(f"{k} {v:.3f}" for k, v in peer.items())
          + f"; ratio to the better {ours / best:.2f}")  # fmt: skip
    # On unbiased corners the joint fit's only advantage is that every board pose is the same for both
    # devices: it is never worse, and clearly better where the projector's own views are weak.
    assert ours <= 1.02 * best
