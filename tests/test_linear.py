"""Linear solvers and the fits built on them: exactness on every problem, OpenCV agreement, degeneracies."""

import re
import warnings

import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.fit import (
    CollinearPointsError,
    CoplanarPointsError,
    IllConditionedWarning,
    InsufficientDepthRangeError,
    NonFiniteInputError,
    ShapeMismatchError,
    TooFewPointsError,
    affine_direct_matrix,
    direct_matrix_dlt,
    direct_matrix_two_subset,
    fit_direct_matrix,
    fit_homography,
    homography_dlt,
    projection_dlt,
    projection_two_subset,
)
from diffprocam.models import DirectMatrix

# --- problems: noise-free data from a known model ------------------------------------------------


def _apply(P, points):
    h = np.concatenate([points, np.ones((len(points), 1))], axis=1) @ P.T
    return h[:, :2] / h[:, 2:3]


def _homography_problem(H, size, n=60, seed=0):
    src = np.random.default_rng(seed).uniform(0, size, (n, 2))
    return {
        "kind": "homography",
        "src": src,
        "dst": _apply(np.asarray(H, float), src),
        "H": np.asarray(H, float),
    }


def _ofx_matrix(shared_data, name):
    """A real Kinect-v1 → projector DLT from ofxKinectProjectorToolkit (11 coefficients, mm, [0, 1])."""
    text = (shared_data / "ofxKinectProjectorToolkit" / name).read_text()
    x = np.array([float(v) for v in re.findall(r"<COEFF\d+>([^<]+)<", text)])
    return np.array([x[0:4], x[4:8], [x[8], x[9], x[10], 1.0]])


def _direct_problem(P_world, width, height, f=525.0, n=80, seed=0):
    """Kinect-v1-like pixels and depths (0.8–3.8 m) mapped through a world-point projection ``P_world``
    (3-D points in mm, projector in pixels); returns the direct matrix it implies."""
    rng = np.random.default_rng(seed)
    cx, cy = 319.5, 239.5
    A = np.array(
        [[1000 / f, 0, -1000 * cx / f, 0], [0, 1000 / f, -1000 * cy / f, 0], [0, 0, 1000, 0], [0, 0, 0, 1]]
    )
    M = P_world @ A  # q = (u d, v d, d, 1) → X_mm = A q
    uv, d, p = [], [], []
    while len(uv) < n:
        u = rng.uniform([0, 0], [639, 479])
        z = rng.uniform(0.8, 3.8)
        pp = _apply(M, np.array([[u[0] * z, u[1] * z, z]]))[0]
        if np.all((pp >= 0) & (pp <= [width - 1, height - 1])):
            uv.append(u), d.append(z), p.append(pp)
    M = M / np.linalg.norm(M)
    q = np.c_[np.array(uv) * np.array(d)[:, None], d, np.ones(n)]
    M = -M if np.median(q @ M[2]) < 0 else M
    return {"kind": "direct", "uv_c": np.array(uv), "depth": np.array(d), "uv_p": np.array(p), "M": M,
            "size": (width, height)}  # fmt: skip


def _rig_direct_problem():
    """A synthetic camera 0.2 m beside a lens-shifted 1280×800 projector, rotated 5°."""
    f_p, c = 1400.0, np.cos(np.deg2rad(5))
    s = np.sin(np.deg2rad(5))
    Kp = np.array([[f_p, 0, 639.5], [0, f_p, 799.5], [0, 0, 1]])
    Rt = np.array([[c, 0, s, -200.0], [0, 1, 0, 250.0], [-s, 0, c, 30.0]])
    return _direct_problem(Kp @ Rt, 1280, 800)


def _ofx_direct_problem(name):
    def build(shared_data):
        S = np.diag([1024.0, 768.0, 1.0])  # their projector coordinates are normalised to [0, 1]
        return _direct_problem(S @ _ofx_matrix(shared_data, name), 1024, 768)

    return build


def _projection_problem(P_world_fn):
    def build(shared_data):
        prob = P_world_fn(shared_data)
        q = np.c_[prob["uv_c"] * prob["depth"][:, None], prob["depth"]]
        return {"kind": "projection", "X": q, "uv": prob["uv_p"], "P": prob["M"]}

    return build


PROBLEMS = {
    "homography-mild": lambda _: _homography_problem(
        [[1.1, 0.05, 30], [-0.03, 0.95, 20], [1e-4, -5e-5, 1]], 640
    ),
    "homography-strong-perspective": lambda _: _homography_problem(
        [[0.6, -0.3, 400], [0.2, 0.9, -50], [8e-4, 6e-4, 1]], 640
    ),
    "homography-4k-image": lambda _: _homography_problem(
        [[2.0, 0.1, 5], [0.0, 2.1, 7], [1e-5, 2e-5, 1]], 4000
    ),
    "direct-rig": lambda _: _rig_direct_problem(),
    "direct-ofxkinect": _ofx_direct_problem("calibration_ofxkinect.xml"),
    "direct-openni": _ofx_direct_problem("calibration_openni.xml"),
    "projection-rig": _projection_problem(lambda _: _rig_direct_problem()),
    "projection-ofxkinect": _projection_problem(_ofx_direct_problem("calibration_ofxkinect.xml")),
}


def _h_check(H, prob):
    assert np.allclose(_apply(H, prob["src"]), prob["dst"], atol=1e-7)
    assert np.allclose(H, prob["H"] / prob["H"][2, 2], rtol=1e-7, atol=1e-10)


def _m_check(M, prob):
    assert np.isclose(np.linalg.norm(M), 1.0)
    np.testing.assert_allclose(M, prob["M"], rtol=1e-6, atol=1e-9)  # same scale *and* sign


def _direct_fit_check(fit, prob):
    assert fit.inliers.all()
    assert fit.rms_px < 1e-6
    _m_check(np.asarray(fit.model.M), prob)


def _with_outliers(prob, fraction=0.2, seed=3):
    prob = dict(prob)
    rng = np.random.default_rng(seed)
    key = "dst" if prob["kind"] == "homography" else "uv_p"
    out = rng.random(len(prob[key])) < fraction
    bad = prob[key].copy()
    bad[out] += rng.uniform(50, 200, (out.sum(), 2)) * rng.choice([-1, 1], (out.sum(), 2))
    prob[key] = bad
    return prob, ~out


def _ransac_homography(prob):
    noisy, good = _with_outliers(prob)
    fit = fit_homography(noisy["src"], noisy["dst"], method="ransac")
    assert np.array_equal(fit.inliers, good)
    _h_check(fit.H, prob)


def _ransac_direct(model):
    def solve(prob):
        noisy, good = _with_outliers(prob)
        fit = fit_direct_matrix(noisy["uv_c"], noisy["depth"], noisy["uv_p"], prob["size"], model=model)
        assert np.array_equal(fit.inliers, good)
        assert fit.rms_px < 1e-6
        if model == "direct+distortion":
            assert np.all(np.abs(np.asarray(fit.model.k)) < 1e-8)
        np.testing.assert_allclose(np.asarray(fit.model.M), prob["M"], rtol=1e-6, atol=1e-9)

    return solve


SOLVERS = {
    "homography_dlt": ("homography", lambda p: _h_check(homography_dlt(p["src"], p["dst"]), p)),
    "fit_homography-lsq": ("homography", lambda p: _h_check(fit_homography(p["src"], p["dst"]).H, p)),
    "fit_homography-ransac": ("homography", _ransac_homography),
    "projection_dlt": ("projection", lambda p: _m_check(projection_dlt(p["X"], p["uv"]), {"M": p["P"]})),
    "projection_two_subset": (
        "projection",
        lambda p: _m_check(projection_two_subset(p["X"], p["uv"]), {"M": p["P"]}),
    ),
    "direct_matrix_dlt": (
        "direct",
        lambda p: _m_check(direct_matrix_dlt(p["uv_c"], p["depth"], p["uv_p"]), p),
    ),
    "direct_matrix_dlt-raw": (
        "direct",
        lambda p: _m_check(direct_matrix_dlt(p["uv_c"], p["depth"], p["uv_p"], normalize=False), p),
    ),
    "direct_matrix_two_subset": (
        "direct",
        lambda p: _m_check(direct_matrix_two_subset(p["uv_c"], p["depth"], p["uv_p"], n1=50), p),
    ),
    "fit_direct_matrix-direct": (
        "direct",
        lambda p: _direct_fit_check(fit_direct_matrix(p["uv_c"], p["depth"], p["uv_p"], p["size"]), p),
    ),
    "fit_direct_matrix-direct+distortion-no-ransac": (
        "direct",
        lambda p: _direct_fit_check(
            fit_direct_matrix(
                p["uv_c"], p["depth"], p["uv_p"], p["size"], model="direct+distortion", robust=False
            ),
            p,
        ),
    ),
    "fit_direct_matrix-direct-ransac-outliers": ("direct", _ransac_direct("direct")),
    "fit_direct_matrix-direct+distortion-ransac-outliers": ("direct", _ransac_direct("direct+distortion")),
}

CASES = [(s, p) for s, (kind, _) in SOLVERS.items() for p in PROBLEMS if p.startswith(kind)]


@pytest.mark.parametrize("solver,problem", CASES)
def test_every_solver_recovers_the_exact_model(solver, problem, request):
    """Every solver, on every noise-free problem of its kind, returns the generating model (scale and
    sign conventions included); the robust ones also with 20 % gross outliers, finding exactly them."""
    build = PROBLEMS[problem]
    shared = request.getfixturevalue("shared_data") if "ofx" in problem or "openni" in problem else None
    SOLVERS[solver][1](build(shared))


def test_affine_baseline_is_exact_on_affine_data():
    rng = np.random.default_rng(1)
    uv = rng.uniform(0, 512, (30, 2))
    A = np.array([[2.1, 0.2, 100.0], [-0.1, 1.9, 50.0]])
    M = affine_direct_matrix(uv, uv @ A[:, :2].T + A[:, 2])
    model = DirectMatrix(M, 1280, 800)
    for d in (0.5, 2.0):
        got = np.asarray(model(jnp.asarray(uv), jnp.full(30, d)))
        np.testing.assert_allclose(got, uv @ A[:, :2].T + A[:, 2], atol=1e-9)
    assert np.isclose(np.linalg.norm(M), 1.0) and M[2, 2] > 0


# --- OpenCV agreement -----------------------------------------------------------------------------


def test_homography_dlt_equals_opencv_on_exact_data():
    p = PROBLEMS["homography-strong-perspective"](None)
    """Both recover the truth; OpenCV to ~1e-7 relative (its LM stops early), ours to rounding."""
    H_cv, _ = cv2.findHomography(p["src"], p["dst"], 0)
    H = homography_dlt(p["src"][:, None], p["dst"][:, None])  # OpenCV's (n, 1, 2) layout is accepted
    np.testing.assert_allclose(H, H_cv, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(_apply(H, p["src"]), _apply(H_cv, p["src"]), atol=1e-5)
    assert np.abs(H - p["H"]).max() <= np.abs(H_cv - p["H"]).max()
    assert np.abs(H - p["H"]).max() < 1e-10


@pytest.mark.parametrize("seed", [0, 1])
def test_fit_homography_equals_opencv_method_0_on_noisy_data(seed):
    """cv2.findHomography(method=0) is the DLT refined by LM on the transfer error; so is ours. Both land
    on the same optimum (ours at an equal or lower cost: OpenCV stops after 10 LM iterations)."""
    p = PROBLEMS["homography-mild"](None)
    rng = np.random.default_rng(seed)
    dst = p["dst"] + rng.normal(0, 0.5, p["dst"].shape)
    H_cv, _ = cv2.findHomography(p["src"], dst, 0)
    H = fit_homography(p["src"], dst).H
    np.testing.assert_allclose(_apply(H, p["src"]), _apply(H_cv, p["src"]), atol=1e-4)
    np.testing.assert_allclose(H, H_cv, rtol=1e-5, atol=1e-8)

    def cost(H_):
        return np.sum((_apply(H_, p["src"]) - dst) ** 2)

    assert cost(H) <= cost(H_cv) + 1e-9
    # The bare DLT is *not* the geometric optimum: it is further from OpenCV than the noise floor.
    assert np.abs(_apply(homography_dlt(p["src"], dst), p["src"]) - _apply(H_cv, p["src"])).max() > 1e-3


# --- degenerate input -------------------------------------------------------------------------------


def _rig():
    return PROBLEMS["direct-rig"](None)


def test_coplanar_points_raise_with_advice():
    p = _rig()
    # A tilted plane: depth is an affine function of the ray (a board seen at an angle).
    n = np.array([0.2, -0.1, -1.0])
    rays = np.c_[(p["uv_c"] - [319.5, 239.5]) / 525.0, np.ones(len(p["uv_c"]))]
    depth = 2.0 / -(rays @ n)
    for solver in (direct_matrix_dlt, lambda *a: fit_direct_matrix(*a, (1280, 800))):
        with pytest.raises(
            CoplanarPointsError, match="lie on a plane.*at least two depths or use a homography"
        ):
            solver(p["uv_c"], depth, p["uv_p"])
    X = np.c_[p["uv_c"], np.zeros(len(depth))]
    with pytest.raises(CoplanarPointsError, match="lie on a plane"):
        projection_dlt(X, p["uv_p"])


def test_constant_depth_raises_and_small_range_warns():
    p = _rig()
    with pytest.raises(InsufficientDepthRangeError, match="depth dependence is undetermined"):
        direct_matrix_dlt(p["uv_c"], np.full(len(p["depth"]), 1.5), p["uv_p"])
    d = 1.5 + 0.04 * (p["depth"] - p["depth"].min()) / np.ptp(p["depth"])  # 4 cm at 1.5 m
    with pytest.warns(IllConditionedWarning, match="depth range"):
        direct_matrix_dlt(p["uv_c"], d, p["uv_p"])


def test_nearly_coplanar_points_warn():
    p = _rig()
    q = np.c_[p["uv_c"] * p["depth"][:, None], p["depth"]]
    centred = q - q.mean(0)
    _, _, vt = np.linalg.svd(centred / centred.std(0), full_matrices=False)
    thin = q - 0.97 * np.outer(centred / centred.std(0) @ vt[2], vt[2]) * centred.std(0)
    with pytest.warns(IllConditionedWarning, match="nearly coplanar"):
        projection_dlt(thin, p["uv_p"])


def test_collinear_points_raise():
    t = np.linspace(0, 1, 20)
    src = np.c_[100 * t, 50 * t + 3]
    with pytest.raises(CollinearPointsError, match="lie on a line"):
        homography_dlt(src, src * 2)
    with pytest.raises(CollinearPointsError, match="lie on a line"):
        fit_homography(src, src * 2, method="ransac")
    with pytest.raises(CollinearPointsError):
        affine_direct_matrix(src, src)


def test_too_few_nonfinite_and_mismatched_inputs_raise():
    p = _rig()
    uv, d, pp = p["uv_c"], p["depth"], p["uv_p"]
    with pytest.raises(TooFewPointsError, match="at least 6"):
        direct_matrix_dlt(uv[:5], d[:5], pp[:5])
    with pytest.raises(TooFewPointsError, match="at least 4"):
        homography_dlt(uv[:3], pp[:3])
    with pytest.raises(TooFewPointsError, match="n1 >= 8"):
        projection_two_subset(np.c_[uv, d][:14], pp[:14], n1=11)
    bad = uv.copy()
    bad[7, 0] = np.nan
    with pytest.raises(NonFiniteInputError, match="index 7"):
        direct_matrix_dlt(bad, d, pp)
    with pytest.raises(NonFiniteInputError, match="no measurement"):
        fit_direct_matrix(uv, np.where(np.arange(len(d)) == 3, 0.0, d), pp, (1280, 800))
    with pytest.raises(ShapeMismatchError, match="same number of points"):
        direct_matrix_dlt(uv, d, pp[:-1])
    with pytest.raises(ShapeMismatchError, match=r"\(n, 2\)"):
        homography_dlt(np.c_[uv, d], pp)
    with pytest.raises(ShapeMismatchError, match="depth"):
        direct_matrix_dlt(uv, d[:-1], pp)


def test_well_spread_data_gives_no_warning():
    p = _rig()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        direct_matrix_dlt(p["uv_c"], p["depth"], p["uv_p"])
        homography_dlt(*[PROBLEMS["homography-mild"](None)[k] for k in ("src", "dst")])
