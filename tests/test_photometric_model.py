"""The forward image model and the refinement's residual: derivatives against finite differences, the
eliminated affine fit against a least-squares solve, and the frames' bad-input errors (nothing written)."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.fit import eliminate_affine
from diffprocam.io import Calibration, save
from diffprocam.models import Camera, ProcamRig, Projector, RigidTransform, so3_exp
from diffprocam.pipelines import FrameError, RefineFrame, refine
from diffprocam.render import projector_light, sample_content

CAMERA = Camera(50.0, 50.0, 19.5, 14.5, 40, 30, dist=[0.05, -0.01, 0.0, 0.0, 0.0])
PROJECTOR = Projector(70.0, 71.0, 31.5, 38.0, 64, 40, dist=[0.02, 0.0, 0.0, 0.0, 0.0])
T = RigidTransform(so3_exp(jnp.array([0.02, -0.05, 0.01])), jnp.array([0.08, -0.02, 0.01]))
RIG = ProcamRig(CAMERA, PROJECTOR, T)


def _content(k=3, seed=0):
    rng = np.random.default_rng(seed)
    frames = [cv2.GaussianBlur(rng.uniform(size=(40, 64)), (0, 0), 3.0) for _ in range(k)]
    return jnp.asarray(np.stack([(f - f.min()) / (f.max() - f.min()) for f in frames]))


def _pixels():
    u, v = np.meshgrid(np.arange(4.0, 36.0, 3.0), np.arange(4.0, 26.0, 3.0))
    uv = np.stack([u.ravel(), v.ravel()], axis=-1)
    depth = 1.0 + 0.1 * uv[:, 0] / 40.0  # a slanted plane
    return jnp.asarray(uv), jnp.asarray(depth)


def _parameters(rig):
    p, t = rig.projector, rig.T_projector_camera
    return jnp.stack([p.fx, p.fy, p.cx, p.cy, *RigidTransform(t.R, t.t).rvec(), *t.t])


def _rig(theta):
    p = PROJECTOR
    projector = Projector(theta[0], theta[1], theta[2], theta[3], p.width, p.height, dist=p.dist)
    return ProcamRig(CAMERA, projector, RigidTransform(so3_exp(theta[4:7]), theta[7:10]))


def test_image_model_gradients_match_finite_differences():
    content, (uv, depth) = _content(), _pixels()

    @jax.jit
    def light(x):
        return projector_light(_rig(x[:10]), x[10], uv, depth, content)[0]

    x0 = jnp.concatenate([_parameters(RIG), jnp.array([2.2])])
    J = jax.jit(jax.jacfwd(light))(x0)
    steps = np.array([1e-4] * 4 + [1e-7] * 6 + [1e-6])
    for i, h in enumerate(steps):
        e = jnp.zeros(11).at[i].set(h)
        numeric = (light(x0 + e) - light(x0 - e)) / (2 * h)
        scale = float(jnp.max(jnp.abs(numeric))) + 1e-12
        assert float(jnp.max(jnp.abs(J[..., i] - numeric))) <= 1e-4 * scale + 1e-9, i


def test_refinement_residual_gradients_match_finite_differences():
    content, (uv, depth) = _content(4, seed=1), _pixels()
    true_light = np.asarray(projector_light(RIG, 2.2, uv, depth, content)[0]).T
    rng = np.random.default_rng(2)
    observed = jnp.asarray(rng.uniform(20, 120, (len(uv), 1)) * true_light + rng.uniform(5, 30, (len(uv), 1)))
    x0 = jnp.concatenate([_parameters(RIG), jnp.array([2.2])]) * (1 + 1e-3)  # off the optimum

    @jax.jit
    def residual(x):
        return eliminate_affine(projector_light(_rig(x[:10]), x[10], uv, depth, content)[0].T, observed)

    J = jax.jit(jax.jacfwd(residual))(x0)
    for i, h in enumerate([1e-4] * 4 + [1e-7] * 6 + [1e-6]):
        e = jnp.zeros(11).at[i].set(h)
        numeric = (residual(x0 + e) - residual(x0 - e)) / (2 * h)
        scale = float(jnp.max(jnp.abs(numeric))) + 1e-12
        assert float(jnp.max(jnp.abs(J[..., i] - numeric))) <= 1e-4 * scale + 1e-8, i


def test_sample_content_is_opencv_bilinear():
    content = _content(2)
    uv = jnp.asarray(np.random.default_rng(3).uniform([0, 0], [63, 39], (50, 2)))
    mine = np.asarray(sample_content(content, uv))
    for k in range(2):
        ref = cv2.remap(np.asarray(content[k], np.float32), np.asarray(uv[:, 0], np.float32)[None],
                        np.asarray(uv[:, 1], np.float32)[None], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        np.testing.assert_allclose(mine[k], ref[0], atol=2e-2 / 32 + 1e-5)  # OpenCV: 5-bit sub-pixel weights


def test_eliminate_affine_is_the_least_squares_residual():
    rng = np.random.default_rng(4)
    light, observed = rng.uniform(size=(20, 5)), rng.uniform(0, 255, (20, 5))
    mine = np.asarray(eliminate_affine(jnp.asarray(light), jnp.asarray(observed)))
    for x in range(20):
        A = np.stack([light[x], np.ones(5)], axis=-1)
        coef, *_ = np.linalg.lstsq(A, observed[x], rcond=None)
        np.testing.assert_allclose(mine[x], observed[x] - A @ coef, atol=1e-9)


# --- bad input --------------------------------------------------------------------------------------------


def _frames(n=3):
    rng = np.random.default_rng(5)
    return [RefineFrame(rng.integers(0, 255, (40, 64), dtype=np.uint8), rng.integers(0, 255, (30, 40), dtype=np.uint8),
                        np.full((30, 40), 1.0, np.float32), f"frame {k}") for k in range(n)]  # fmt: skip


def _write(folder, frames):
    for k, f in enumerate(frames):
        sub = folder / f"{k:03d}"
        sub.mkdir(parents=True)
        cv2.imwrite(str(sub / "projector.png"), f.projector)
        cv2.imwrite(str(sub / "camera.png"), f.camera)
        cv2.imwrite(str(sub / "depth.png"), np.round(np.asarray(f.depth) * 1000).astype(np.uint16))


@pytest.mark.parametrize(
    "break_it, message",
    [
        (lambda fs: fs.__setitem__(1, RefineFrame(fs[1].projector, fs[1].camera[:20], fs[1].depth)),
         "001: camera image is 40x20, the calibrated camera is 40x30"),
        (lambda fs: fs.__setitem__(2, RefineFrame(fs[2].projector, fs[2].camera, 0 * fs[2].depth)),
         "002: the depth image has no valid reading"),
        (lambda fs: fs.__setitem__(0, RefineFrame(0 * fs[0].projector + 128, fs[0].camera, fs[0].depth)),
         "000: the projector image is uniform"),
        (lambda fs: fs.__setitem__(1, RefineFrame(fs[1].projector[:, :50], fs[1].camera, fs[1].depth)),
         "001: projector image is 50x40, the calibrated projector is 64x40"),
    ],
)  # fmt: skip
def test_refine_cli_names_the_bad_frame_and_writes_nothing(break_it, message, tmp_path, capsys):
    frames = _frames()
    break_it(frames)
    _write(tmp_path / "frames", frames)
    save(Calibration.from_rig(RIG), tmp_path / "stale.json")
    out = tmp_path / "refined.json"
    argv = [
        "refine",
        "--calib",
        str(tmp_path / "stale.json"),
        "--frames",
        str(tmp_path / "frames"),
        "--out",
        str(out),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("diffprocam refine: error: ") and message in err and "\n" not in err
    assert not out.exists()


def test_refine_rejects_too_few_frames_and_missing_files(tmp_path):
    with pytest.raises(FrameError, match="at least 3 frames"):
        refine(RIG, _frames(2))
    _write(tmp_path, _frames())
    (tmp_path / "001" / "depth.png").unlink()
    with pytest.raises(FrameError, match="001: depth.png is missing"):
        refine(RIG, tmp_path)
