"""End-to-end photometric refinement on the simulator, at the sizes users run it: a 640×480 RGB-D camera and a
1280×800 projector bumped by 0.8° and 8 mm with its focal length 1 % off. The simulator's true rig is the
reference; the mapping error is the distance between the projector pixels that the refined and the true
calibration give every lit camera pixel at its true depth."""

import contextlib
import io
import json
import time

import jax
import numpy as np
import pytest

import diffprocam
from diffprocam.cli import main
from diffprocam.fit import PhotometricOptions, refine_photometric
from diffprocam.io import Calibration, save
from diffprocam.models import ProcamRig, Projector
from diffprocam.pipelines import RefineFrame, static_depth, write_frames
from diffprocam.render import blurred_content, projector_light, projector_mapping_error, projector_visibility
from diffprocam.sim import PhotometricScene, bump_projector, ordinary_content, photometric_rig, table_scene


def _stale(rig):
    p = rig.projector
    projector = Projector(p.fx * 1.01, p.fy * 1.01, p.cx, p.cy, p.width, p.height, dist=p.dist)
    return ProcamRig(rig.camera, projector, bump_projector(rig.T_projector_camera, 0.8, 0.008, seed=3))


@pytest.fixture(scope="module")
def world():
    rig = photometric_rig()
    scene = PhotometricScene(table_scene(0), rig.camera)
    geometry = scene.geometry(rig)
    content = ordinary_content(rig.projector.size, 4, seed=1)
    key = jax.random.PRNGKey(0)
    frames = [scene.frame(geometry, image, jax.random.fold_in(key, k)) for k, image in enumerate(content)]
    frames = [RefineFrame(np.asarray(f.projector), np.asarray(f.camera), np.asarray(f.depth)) for f in frames]
    lit = projector_visibility(rig, scene.true_depth)
    return {
        "rig": rig,
        "scene": scene,
        "geometry": geometry,
        "content": content,
        "frames": frames,
        "lit": lit,
    }


@pytest.fixture(scope="module")
def refined(world, tmp_path_factory):
    """``diffprocam refine`` on the frames folder, timed (the one full-size refinement of this module)."""
    folder = tmp_path_factory.mktemp("refine")
    write_frames(folder / "frames", world["frames"])
    save(Calibration.from_rig(_stale(world["rig"])), folder / "stale.json")
    argv = ["refine", "--calib", str(folder / "stale.json"), "--frames", str(folder / "frames")]
    stdout = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(stdout):
        code = main([*argv, "--out", str(folder / "refined.json"), "--json"])
    return {
        "code": code,
        "seconds": time.perf_counter() - start,
        "folder": folder,
        "stdout": stdout.getvalue(),
    }


def _error(calibration, world):
    return projector_mapping_error(calibration, world["rig"], world["scene"].true_depth, world["lit"])


def test_refine_brings_a_bumped_projector_below_a_tenth_of_a_pixel(world, refined):
    before = _error(_stale(world["rig"]), world)
    assert np.nanmean(before) > 5.0  # the bump is worth several to tens of projector pixels
    assert refined["code"] == 0
    summary = json.loads(refined["stdout"])
    assert summary["frames"] == 4 and summary["pixels"] > 10000
    after = _error(diffprocam.load(refined["folder"] / "refined.json"), world)
    print(f"mapping error {np.nanmean(before):.2f} -> {np.nanmean(after):.3f} px mean, "
          f"p95 {np.nanpercentile(after, 95):.3f} px, in {refined['seconds']:.1f} s")  # fmt: skip
    assert np.nanmean(after) <= 0.1 and np.nanpercentile(after, 95) <= 0.3
    assert refined["seconds"] <= 60.0


def test_visibility_agrees_with_the_simulators_shadow_rays(world):
    # The simulator decides light by tracing a shadow ray to the projector; the model by the warp's z-buffer.
    truth = np.asarray(world["geometry"].lit_albedo[..., 0]) > 0
    lit, valid = world["lit"], world["scene"].true_depth > 0
    agree = np.mean((lit == truth)[valid])
    assert agree >= 0.97 and lit.sum() > 0.4 * valid.sum()


def test_coarse_to_fine_is_what_converges(world):
    """Without the pyramid the same solver, from the same bump, stays pixels away."""
    rig, frames = world["rig"], world["frames"]
    camera = np.stack([f.camera for f in frames]).astype(np.float64)
    single = refine_photometric(_stale(rig), world["content"], camera, static_depth(frames), projector_light,
                                projector_visibility, blurred_content, PhotometricOptions(levels=(1,)))  # fmt: skip
    assert np.nanmean(_error(single.rig, world)) > 1.0


def test_covariance_matches_monte_carlo_repeats(world):
    """Re-render the camera images with new noise, refine from the truth each time: the spread of the
    estimates is what the covariance predicts (two-sided).

    The covariance's scale σ² is estimated from the residuals, which hold the model's misfit (the camera's
    own blur, depth noise, albedo edges) besides the sensor noise; the misfit is the same in every repeat,
    so it inflates the prediction, not the spread. The test checks that the estimated σ errs on the safe
    side by less than a factor 2; for every refined parameter, that the standard deviation the refined
    file holds (at the estimated σ) is not overconfident and, at the sensor noise, not too cautious; and
    the shape ``(JᵀWJ)⁻¹`` at the sensor noise two-sided for all but the rotations about y and z, whose
    spread it underestimates by about 1.5 times (the experiment's 20 repeats): the estimated σ covers it."""
    rig, scene, geometry, content = world["rig"], world["scene"], world["geometry"], world["content"]
    depth = static_depth(world["frames"])
    options = PhotometricOptions(levels=(1,), max_pixels=4096, max_steps=10)
    names = ("projector.fx", "projector.fy", "projector.cx", "projector.cy", "T.rx", "T.ry", "T.rz", "T.tx", "T.ty",
             "T.tz", "gamma")  # fmt: skip
    estimates, predicted = [], None
    for seed in range(8):
        key = jax.random.PRNGKey(100 + seed)
        camera = np.stack([np.asarray(scene.frame(geometry, c, jax.random.fold_in(key, k)).camera)
                           for k, c in enumerate(content)]).astype(np.float64)  # fmt: skip
        result = refine_photometric(rig, content, camera, depth, projector_light, projector_visibility,
                                    blurred_content, options)  # fmt: skip
        p, T = result.rig.projector, result.rig.T_projector_camera
        rvec = np.asarray(diffprocam.RigidTransform(T.R, T.t).rvec())
        estimates.append(
            [float(p.fx), float(p.fy), float(p.cx), float(p.cy), *rvec, *np.asarray(T.t), result.gamma]
        )
        predicted = predicted or [result.std[n] for n in names]
    noise = np.hypot(scene.model.noise_sigma, np.sqrt(1 / 12))  # sensor noise and 8-bit rounding
    assert noise <= result.sigma <= 2 * noise
    spread = np.std(np.asarray(estimates), axis=0, ddof=1)
    ratio_file = spread / np.asarray(predicted)
    ratio_noise = ratio_file * result.sigma / noise
    print(
        f"Monte-Carlo std / predicted std ({', '.join(names)}): at the estimated sigma {np.round(ratio_file, 2)}, "
        f"at the sensor noise {np.round(ratio_noise, 2)}; sigma {result.sigma:.2f} vs noise {noise:.2f}"
    )
    # 8 repeats: the sample std's 95 % range is about 0.5-1.5 times the true one. Every parameter: the
    # file's std is not overconfident, nor more cautious than the σ's inflation by the misfit makes it.
    assert np.all(ratio_file < 1.6) and np.all(ratio_noise > 0.5)
    shape = np.array([n not in ("T.ry", "T.rz") for n in names])
    assert np.all(ratio_noise[shape] < 1.6)
