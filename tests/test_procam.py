"""Projector–camera calibration end to end on a simulated capture, against truth and against OpenCV.

The capture is the default rig (distortion on both devices, lens-shifted projector, 9 board poses,
1 grey level noise, 0.6 px camera blur) rendered at half size (640×480 camera, 640×400 projector) to keep
the test short: Gray-code images with one ray per pixel, the white image (where the corners are found)
with 3×3 rays per pixel so that aliasing does not dominate the corner error.

The peer is the OpenCV Moreno–Taubin pipeline as users run it (kamino410/procam-calibration): the same
decoded maps, a ``cv2.findHomography`` RANSAC fit per corner, ``calibrateCamera`` for each device and
``stereoCalibrate`` with the intrinsics fixed. Both are scored on the same random scene points by the
error of the mapping camera pixel + depth → projector pixel.
"""

import dataclasses
import json
import shutil
import warnings

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffprocam
from diffprocam.boards import detect_chessboard
from diffprocam.cli import main
from diffprocam.fit._procam import ProcamOptions, WeakGeometryWarning, calibrate_procam
from diffprocam.fit._procam_corners import projector_corners
from diffprocam.io import load, save
from diffprocam.models import Camera, ProcamRig, Projector, RigidTransform
from diffprocam.pipelines import decode_view
from diffprocam.sim import (
    Chessboard,
    ImagingModel,
    camera_rays,
    capture,
    default_procam_rig,
    sample_board_poses,
    trace_procam_geometry,
)
from diffprocam.structured_light import (
    CaptureManifest,
    PatternManifest,
    gray_code_patterns,
    phase_shift_patterns,
)
from experiments.error_models_images import moreno_taubin_projector_corners
from experiments.error_models_procam import opencv_moreno_taubin

BOARD = {"kind": "chessboard", "inner_corners": [9, 6], "square_m": 0.03, "margin_m": 0.02}
N_VIEWS = 9
# The simulated lenses have k3 = 0, and the views do not reach the image corners where k3 would show: the
# mapping is compared with k3 held at zero, as OpenCV's CALIB_FIX_K3 holds it, the peer's best setting.
# Chosen from the data (the default), k3 stays free because it is correlated with k2, with the σ the
# views support; tests/test_error_models.py checks that choice on lenses whose k3 is real.
HELD_K3 = "k1k2p1p2"


def _board(pose):
    return Chessboard(pose, BOARD["inner_corners"], BOARD["square_m"], BOARD["margin_m"])


def render_capture(out):
    """Write the half-size default-rig capture set to ``out``; returns the true rig."""
    rig = default_procam_rig(0.5)
    width, height = rig.projector.width, rig.projector.height
    patterns, manifest = gray_code_patterns(width, height)
    poses = sample_board_poses(rig, _board(RigidTransform.identity()), N_VIEWS, seed=0)
    fast, fine = ImagingModel(supersample=1), ImagingModel(supersample=3)
    rays_fast, rays_fine = camera_rays(rig.camera, 1), camera_rays(rig.camera, 3)
    key = jax.random.key(0)
    names = []
    for i, pose in enumerate(poses):
        name = f"view_{i:02d}"
        (out / name).mkdir()
        scene = (_board(pose),)
        geometry = trace_procam_geometry(scene, rig, rays_fast, fast)
        fine_geometry = trace_procam_geometry(scene, rig, rays_fine, fine)
        for j, entry in enumerate(manifest.images):
            k = jax.random.fold_in(jax.random.fold_in(key, i), j)
            if entry.role == "white":
                image = capture(fine_geometry, jnp.asarray(patterns[j], jnp.float32), k, fine)
            else:
                image = capture(geometry, jnp.asarray(patterns[j], jnp.float32), k, fast)
            cv2.imwrite(str(out / name / entry.file), np.asarray(image))
        names.append(name)
    save(CaptureManifest(width, height, dict(BOARD), manifest, names), out / "capture.json")
    return rig


@pytest.fixture(scope="session")
def procam_capture(tmp_path_factory):
    out = tmp_path_factory.mktemp("procam_capture")
    return out, render_capture(out)


@pytest.fixture(scope="session")
def procam_phase_capture(procam_capture, tmp_path_factory):
    """The same views with 8-step phase-shift images of period 16 on both axes added (sub-pixel codes)."""
    source, rig = procam_capture
    out = tmp_path_factory.mktemp("procam_phase_capture")
    manifest = load(source)
    images, phase = phase_shift_patterns(rig.projector.width, rig.projector.height)
    model = ImagingModel(supersample=1)
    rays = camera_rays(rig.camera, 1)
    poses = sample_board_poses(rig, _board(RigidTransform.identity()), N_VIEWS, seed=0)
    key = jax.random.key(1)
    for i, (name, pose) in enumerate(zip(manifest.views, poses, strict=True)):
        shutil.copytree(source / name, out / name)
        geometry = trace_procam_geometry((_board(pose),), rig, rays, model)
        for j, entry in enumerate(phase.images):
            k = jax.random.fold_in(jax.random.fold_in(key, i), j)
            image = capture(geometry, jnp.asarray(images[j], jnp.float32), k, model)
            cv2.imwrite(str(out / name / entry.file), np.asarray(image))
    patterns = manifest.patterns
    combined = PatternManifest(patterns.kind, patterns.projector_width, patterns.projector_height,
                               list(patterns.images) + list(phase.images))  # fmt: skip
    save(CaptureManifest(manifest.projector_width, manifest.projector_height, manifest.board, combined,
                         manifest.views), out / "capture.json")  # fmt: skip
    return out, rig


def _scene_points(rig, n=10000, seed=1):
    rng = np.random.default_rng(seed)
    cam, proj = rig.camera, rig.projector
    uv = np.stack([rng.uniform(0, cam.width - 1, n), rng.uniform(0, cam.height - 1, n)], axis=-1)
    depth = rng.uniform(0.5, 1.0, n)
    q = np.asarray(rig.T_projector_camera.apply(cam.unproject(jnp.asarray(uv), jnp.asarray(depth))))
    truth = np.asarray(proj.project(jnp.asarray(q)))
    inside = (q[:, 2] > 0) & np.all(
        (truth >= 0) & (truth <= np.array([proj.width - 1, proj.height - 1])), axis=1
    )
    return uv[inside], depth[inside], truth[inside]


def _mapping_error(camera, projector, T, points):
    uv, depth, truth = points
    p = T.apply(camera.unproject(jnp.asarray(uv), jnp.asarray(depth)))
    e = np.linalg.norm(np.asarray(projector.project(p)) - truth, axis=1)
    return float(e.mean()), float(np.percentile(e, 95))


@pytest.fixture(scope="session")
def decoded_views(procam_capture):
    """Per view: (camera corners, projector map, valid) from the same decoder the CLI uses."""
    capture_dir, _ = procam_capture
    manifest = load(capture_dir)
    views = []
    for view in manifest.views:
        white, proj_map, valid = decode_view(capture_dir, manifest, view, 3.0)
        views.append((detect_chessboard(white, tuple(BOARD["inner_corners"])), proj_map, valid))
    return views


def _opencv_moreno_taubin(views, half_window=12, flags=0):
    """The OpenCV pipeline users run today, on the same decoded maps and camera corners; ``flags`` go to
    both ``cv2.calibrateCamera`` calls (``cv2.CALIB_FIX_K3``: the peer at its best setting)."""
    nx, ny = BOARD["inner_corners"]
    k = np.arange(nx * ny)
    obj = np.stack([(k % nx) * BOARD["square_m"], (k // nx) * BOARD["square_m"], np.zeros(nx * ny)], 1)
    objects, cams, projs = [], [], []
    for corners, proj_map, valid in views:
        corners = np.asarray(corners, np.float64).reshape(-1, 2)
        found, kept = moreno_taubin_projector_corners(corners, proj_map, valid, half_window)
        objects.append(obj[kept])
        cams.append(corners[kept])
        projs.append(found)
    rig = default_procam_rig(0.5)
    K1, d1, K2, d2, R, T = opencv_moreno_taubin(objects, cams, projs, rig, flags)
    return (
        Camera.from_opencv(K1, d1, *rig.camera.size),
        Projector.from_opencv(K2, d2, *rig.projector.size),
        RigidTransform.from_rvec_tvec(cv2.Rodrigues(R)[0].ravel(), T),
    )


@pytest.mark.slow
def test_calibrate_procam_cli_against_truth_and_opencv(procam_capture, decoded_views, tmp_path, capsys):
    capture_dir, rig = procam_capture
    out = tmp_path / "rig.json"
    assert (
        main(["calibrate", "procam", str(capture_dir), "--out", str(out), "--cross-validate", "--json",
              "--distortion", HELD_K3]) == 0
    )  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert summary["views_used"] == N_VIEWS
    assert out.with_suffix(".uncertainty.png").exists() and out.with_suffix(".residuals.png").exists()
    calibration = load(out)
    # The black squares fall below the decoder's lit-contrast threshold: about half the board decodes.
    assert len(calibration.views) == N_VIEWS and all(
        v["decode_coverage_board"] > 0.45 for v in calibration.views
    )
    cross = calibration.extra["cross_validation"]["held_out_projector_rms_px"]
    assert 0 < cross < 0.5

    points = _scene_points(rig)
    ours = _mapping_error(calibration.camera, calibration.projector, calibration.T_projector_camera, points)
    window = calibration.extra["options"]["window_px"]  # the peer gets the same windows
    peer = _mapping_error(*_opencv_moreno_taubin(decoded_views, window), points)
    peer_k3 = _mapping_error(*_opencv_moreno_taubin(decoded_views, window, cv2.CALIB_FIX_K3), points)
    print(
        f"\nmapping error camera px + depth -> projector px (mean, 95th pct): ours {ours[0]:.3f} / {ours[1]:.3f},"
        f" OpenCV Moreno-Taubin {peer[0]:.3f} / {peer[1]:.3f} (default flags),"
        f" {peer_k3[0]:.3f} / {peer_k3[1]:.3f} (CALIB_FIX_K3); held-out projector corners {cross:.3f} px"
    )
    # The camera corners dominate the error: cornerSubPix is biased on these images, the X-junction fit
    # much less. Both devices hold k3 = 0 here, so the peer with CALIB_FIX_K3 is the like-for-like
    # comparison; its default flags fit a k3 the views cannot determine.
    assert ours[0] <= 0.08 and ours[1] <= 0.25
    assert ours[0] <= 0.3 * peer[0] and ours[1] <= 0.2 * peer[1]
    assert ours[0] <= 0.7 * peer_k3[0] and ours[1] <= 0.7 * peer_k3[1]
    assert peer_k3[0] < peer[0]
    # The projector's principal point is far below the image centre (lens shift); it must be found.
    assert abs(float(calibration.projector.cy) - float(rig.projector.cy)) < 5.0
    std = calibration.std["parameters"]
    assert 0 < std["projector.cy"] < 5.0 and std["camera.k3"] == 0.0

    # The library function is the command: the same calibration, to rounding.
    library = diffprocam.calibrate_procam(capture_dir, cross_validation=True, distortion=HELD_K3)
    for device in ("camera", "projector"):
        ours_device, cli_device = getattr(library, device), getattr(calibration, device)
        np.testing.assert_allclose(np.asarray(ours_device.K), np.asarray(cli_device.K), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(
            np.asarray(ours_device.dist), np.asarray(cli_device.dist), rtol=1e-9, atol=1e-12
        )
    np.testing.assert_allclose(
        np.asarray(library.T_projector_camera.matrix()),
        np.asarray(calibration.T_projector_camera.matrix()),
        atol=1e-9,
    )
    np.testing.assert_allclose(
        library.extra["covariance"], calibration.extra["covariance"], rtol=1e-6, atol=1e-15
    )
    assert library.extra["parameter_names"] == calibration.extra["parameter_names"]


@pytest.mark.slow
def test_calibrate_procam_cli_phase_capture_fits_dense_points(procam_phase_capture, tmp_path, capsys):
    """With phase-shift images the codes are sub-pixel, and the CLI adds the dense board points by
    default (and says so)."""
    capture_dir, rig = procam_phase_capture
    out = tmp_path / "rig.json"
    assert main(["calibrate", "procam", str(capture_dir), "--out", str(out), "--distortion", HELD_K3]) == 0
    assert "with dense board points" in capsys.readouterr().err
    calibration = load(out)
    assert calibration.extra["options"]["dense_points"] is True
    ours = _mapping_error(calibration.camera, calibration.projector, calibration.T_projector_camera,
                          _scene_points(rig))  # fmt: skip
    print(f"\nphase capture, dense board points: mapping error {ours[0]:.3f} / {ours[1]:.3f} px")
    # Sub-pixel codes: the dense points carry information the integer Gray codes cannot.
    assert ours[0] <= 0.08 and ours[1] <= 0.25


def test_projector_corners_exact_on_homography_with_outliers():
    rng = np.random.default_rng(0)
    H = np.array([[0.9, 0.05, 12.0], [-0.03, 1.1, 7.0], [1e-4, -5e-5, 1.0]])
    v, u = np.mgrid[0:200, 0:240]
    p = np.stack([u, v, np.ones_like(u)], -1) @ H.T
    exact = p[..., :2] / p[..., 2:3]
    decoded = np.round(exact)  # Gray codes are integers
    bad = rng.random(u.shape) < 0.1
    decoded[bad] += rng.uniform(-300, 300, (bad.sum(), 2))  # wrong bits
    valid = rng.random(u.shape) > 0.2
    corners = rng.uniform(30, 170, (20, 2))
    found = projector_corners(corners, decoded, valid)
    q = np.concatenate([corners, np.ones((20, 1))], 1) @ H.T
    assert found.ok.all()
    assert np.max(np.linalg.norm(found.uv - q[:, :2] / q[:, 2:3], axis=1)) < 0.05
    assert np.all(found.rms_px < 0.45)


def test_weak_geometry_is_reported_and_priors_apply():
    rig = default_procam_rig(0.5)
    board = _board(RigidTransform.identity())
    poses = sample_board_poses(rig, board, 3, seed=3, max_tilt_deg=4.0)
    X = np.asarray(board.corners())
    cams, projs = [], []
    rng = np.random.default_rng(0)
    for T in poses:
        p = T.apply(jnp.asarray(X))
        cams.append(np.asarray(rig.camera.project(p)) + rng.normal(0, 0.05, (len(X), 2)))
        projs.append(
            np.asarray(rig.projector.project(rig.T_projector_camera.apply(p)))
            + rng.normal(0, 0.05, (len(X), 2))
        )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = calibrate_procam([X] * 3, cams, projs, rig.camera.size, rig.projector.size, camera=rig.camera,
                                  options=ProcamOptions(fix_camera=True))  # fmt: skip
    assert any(issubclass(w.category, WeakGeometryWarning) for w in caught)
    assert any("views" in note for note in result.warnings) and any(
        "normals" in note for note in result.warnings
    )
    assert result.std["camera.fx"] == 0.0  # locked
    cy = float(rig.projector.cy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prior = calibrate_procam([X] * 3, cams, projs, rig.camera.size, rig.projector.size, camera=rig.camera,
                                 options=ProcamOptions(fix_camera=True, priors={"projector.cy": (cy, 1.0)}))  # fmt: skip
    assert prior.std["projector.cy"] < 1.0
    assert abs(float(prior.projector.cy) - cy) < 3.0


def test_std_cross_validation_and_uncertainty_map_are_honest():
    """Synthetic corners with known noise: the reported σ covers the true error, held-out projector
    corners predict at the noise level, and the uncertainty map is small where the boards were."""
    from diffprocam.fit._procam import cross_validate, projector_uncertainty_map

    rig = default_procam_rig(0.5)
    board = _board(RigidTransform.identity())
    X = np.asarray(board.corners())
    rng = np.random.default_rng(5)
    cams, projs = [], []
    for T in sample_board_poses(rig, board, 8, seed=5):
        p = T.apply(jnp.asarray(X))
        cams.append(np.asarray(rig.camera.project(p)) + rng.normal(0, 0.1, (len(X), 2)))
        q = rig.projector.project(rig.T_projector_camera.apply(p))
        projs.append(np.asarray(q) + rng.normal(0, 0.1, (len(X), 2)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate_procam([X] * 8, cams, projs, rig.camera.size, rig.projector.size)
    assert result.warnings == []
    for name, truth in (("projector.fx", rig.projector.fx), ("projector.cy", rig.projector.cy),
                        ("camera.cx", rig.camera.cx)):  # fmt: skip
        device = result.projector if name.startswith("projector") else result.camera
        error = abs(float(getattr(device, name.split(".")[1])) - float(truth))
        assert error < 4 * result.std[name], (name, error, result.std[name])
    held_out = cross_validate([X] * 8, cams, projs, result)
    assert np.all(held_out > 0.08) and np.all(held_out < 0.3)  # ≈ the 0.1 px noise (×√2 for two devices)
    umap = projector_uncertainty_map(result)
    centre = umap[umap.shape[0] // 3 : 2 * umap.shape[0] // 3, umap.shape[1] // 3 : 2 * umap.shape[1] // 3]
    assert np.nanmax(centre) < 0.2 and np.nanmax(umap) > np.nanmax(centre)


def test_noise_estimates_stay_per_device_when_one_is_much_noisier():
    """Projector corners eleven times noisier than the camera's: the unit-weight pass alone puts the camera's
    noise at 1.4× its truth (the projector's error reaches the camera's residuals through the shared board
    poses); the repeated weighted passes bring both estimates within 8 % of the noise drawn. The
    Monte-Carlo repeats run the same passes: on the same draw they land where the calibration does."""
    from diffprocam.fit import monte_carlo_procam

    rig = default_procam_rig(0.5)
    board = _board(RigidTransform.identity())
    X = np.asarray(board.corners())
    points = [T.apply(jnp.asarray(X)) for T in sample_board_poses(rig, board, N_VIEWS, seed=0)]
    cam = np.stack([np.asarray(rig.camera.project(p)) for p in points])
    proj = np.stack([np.asarray(rig.projector.project(rig.T_projector_camera.apply(p))) for p in points])
    camera_sigma, projector_sigma = 0.018, 0.2  # per axis
    rng = np.random.default_rng(1)
    cams = cam + rng.normal(0, camera_sigma, cam.shape)
    projs = proj + rng.normal(0, projector_sigma, proj.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate_procam([X] * N_VIEWS, list(cams), list(projs), rig.camera.size, rig.projector.size)
    for device, sigma in (("camera", camera_sigma), ("projector", projector_sigma)):
        drawn = np.sqrt(2.0) * sigma  # RMS of the 2-D error
        assert 0.92 < result.sigma_px[device] / drawn < 1.08, (device, result.sigma_px, drawn)
    params, _ = monte_carlo_procam(result, [X] * N_VIEWS, cams[None], projs[None])
    std = np.sqrt(np.diag(result.cov))
    free = std > 0
    assert np.all(np.abs(params[0] - result.params)[free] < 1e-3 * std[free])


def test_a_fixed_rational_camera_is_used_whole(tmp_path):
    """A camera with the rational model's k4, k5, k6 (calibrated alone, ``--rational``), held fixed by
    ``--camera``: the procam calibration keeps all eight coefficients and maps to 0.14 / 0.61 px (mean /
    p95 over the whole image at 0.5–1 m; 0.09 / 0.33 px on this rig without the rational terms, whose
    stronger barrel shrinks the boards in the camera). Dropping the terms costs 4.8 / 12.9 px."""
    base = default_procam_rig(0.4)
    c = base.camera
    dist = np.array([0.25, -0.08, 0.0005, -0.0003, 0.01, 0.2, -0.04, 0.006])
    rig = ProcamRig(Camera(c.fx, c.fy, c.cx, c.cy, c.width, c.height, dist=dist), base.projector,
                    base.T_projector_camera)  # fmt: skip
    capture = tmp_path / "capture"
    diffprocam.simulate_procam_capture(capture, rig=rig, views=6, seed=0)
    save(diffprocam.io.Calibration(rig.camera), tmp_path / "camera.json")
    assert main(["calibrate", "procam", str(capture), "--camera", str(tmp_path / "camera.json"),
                 "--out", str(tmp_path / "rig.json")]) == 0  # fmt: skip
    result = load(tmp_path / "rig.json")
    np.testing.assert_array_equal(np.asarray(result.camera.dist), dist)
    assert result.std["parameters"]["camera.k1"] == 0.0  # held: no variance
    points = _scene_points(rig)
    ours = _mapping_error(result.camera, result.projector, result.T_projector_camera, points)
    c5 = result.camera
    truncated = Camera(c5.fx, c5.fy, c5.cx, c5.cy, c5.width, c5.height, dist=dist[:5])
    dropped = _mapping_error(truncated, result.projector, result.T_projector_camera, points)
    assert ours[0] < 0.2 and ours[1] < 0.8, ours
    assert dropped[0] > 10 * ours[0], (ours, dropped)


def test_a_fixed_camera_keeps_its_coefficients_whatever_the_projector_model_chosen(monkeypatch):
    """When the selection picks a smaller projector model and the fit is run again with it, the fixed
    camera's own k3 and rational terms stay as given (only the chosen device's terms are restricted)."""
    import diffprocam.fit._procam as procam

    choose = procam.select_distortion
    monkeypatch.setattr(procam, "select_distortion", lambda *args, **kwargs: dataclasses.replace(
        choose(*args, **kwargs), chosen={"projector": "k1k2p1p2"}))  # fmt: skip
    base = default_procam_rig(0.5)
    c = base.camera
    dist = np.array([0.1, -0.05, 0.0, 0.0, 0.03, 0.05, -0.01, 0.002])
    camera = Camera(c.fx, c.fy, c.cx, c.cy, c.width, c.height, dist=dist)
    rig = ProcamRig(camera, base.projector, base.T_projector_camera)
    board = _board(RigidTransform.identity())
    X = np.asarray(board.corners())
    rng = np.random.default_rng(2)
    cams, projs = [], []
    for T in sample_board_poses(rig, board, N_VIEWS, seed=2):
        p = T.apply(jnp.asarray(X))
        cams.append(np.asarray(rig.camera.project(p)) + rng.normal(0, 0.02, (len(X), 2)))
        projs.append(
            np.asarray(rig.projector.project(rig.T_projector_camera.apply(p)))
            + rng.normal(0, 0.05, (len(X), 2))
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate_procam([X] * N_VIEWS, cams, projs, rig.camera.size, rig.projector.size,
                                  ProcamOptions(fix_camera=True), camera=camera)  # fmt: skip
    assert result.distortion_models["projector"] == "k1k2p1p2"
    np.testing.assert_array_equal(np.asarray(result.camera.dist), dist)
    assert result.rms_px["camera"] < 0.04  # the 0.02 px per axis drawn: the camera model is the true one
    with pytest.raises(ValueError, match="can only be held fixed"):
        calibrate_procam([X] * N_VIEWS, cams, projs, rig.camera.size, rig.projector.size, camera=camera)
