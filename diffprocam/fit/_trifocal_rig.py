"""A stereo camera pair + projector calibrated as three views, and spotlighting (Shen et al. 2013, §III, §IV-C).

**Calibration.** The projector throws a checkerboard onto boards at several positions; the stereo
cameras see its corners, which the projector knows, so every corner is a triplet ``x ↔ x′ ↔ x″``
(left, right, projector). :func:`calibrate_trifocal_rig` fits the tensor (Gold Standard by default,
robust to bad corners), recovers the projective cameras, and upgrades them to metric with the known
intrinsics (the paper calibrates intrinsics first):

1. ``F21``, ``F31`` from the tensor, and the essential matrices ``E = K_vᵀ F K₁``; each gives a rotation
   and a translation direction (the one of the four that puts the points in front of both views,
   ``cv2.recoverPose``).
2. The tensor fixes the one scale the two essential matrices leave open — the ratio of the two
   baselines: with ``P₁ = K₁[I | 0]``, ``P₂ = K₂[R₂ | t₂]``, ``P₃ = K₃[R₃ | s t₃]`` the tensor is affine in
   ``s`` (each camera row enters its determinants once), so ``λ T̂ = T(0) + s (T(1) − T(0))`` is a linear
   least-squares problem in ``(λ, s)``.
3. A metric bundle adjustment (intrinsics fixed; poses of views 2 and 3 shared, 3-D points as blocks,
   on :mod:`diffprocam.fit._lm`) refines the lot; the overall scale comes from the stereo baseline.

**Spotlighting.** A point seen at ``x`` and ``x′`` in the cameras lands at the projector pixel
``transfer_point(T, x, x′)`` (point–line–point, the paper's eq. 6). :func:`spotlight_ellipse` does this
for an object: it fits an ellipse to the object's contour in each camera, pairs the view-1 centre,
vertices and co-vertices with view-2 points, transfers the five pairs to the projector and draws the
ellipse they span there (transferred vertex and co-vertex are conjugate semi-diameters of it), which
lights most of the object. The paper pairs the vertices of the two ellipses as they are; they are not
images of one 3-D point, and with a short stereo baseline the mismatch along the epipolar line is a
disparity error that moves the projector ellipse's axes — and for a nearly
round outline (a ball) the two ellipses' axes point in unrelated directions, which broke the pairing
entirely in the simulated rig (``experiments/trifocal_rig_sim.py``). We pair each view-1 vertex with
the point where its epipolar line crosses the view-2 outline on the same side of the object (exact for
a rim that is a curve in space, like a disc's edge; for a ball, whose two silhouettes are different
circles on it, the transferred points lie on the ball's visual hull, just outside its projector outline).
"""

import cv2
import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..models import Camera
from ..models._lie import so3_log
from ..models._transform import RigidTransform
from ..models._trifocal import fundamental_from_trifocal, transfer_point, trifocal_from_cameras
from ._lm import make_block_problem, solve_block_least_squares
from ._parameters import PoseParameters
from ._trifocal import TrifocalFit, fit_trifocal

# The bundle adjustment projects with pinhole cameras built from K alone: it never reads an image size,
# and none is given, so the cameras carry this one.
_UNKNOWN_SIZE = 1

__all__ = ["Ellipse", "TrifocalRig", "calibrate_trifocal_rig", "fit_ellipse", "spotlight_ellipse"]


class TrifocalRig(eqx.Module):
    """A metric three-view rig (two cameras and a projector), in the frame of view 1.

    **Fields:**

    - ``K`` ``(3, 3, 3)``: the intrinsics used (views 1, 2, 3).
    - ``T_view2_view1``, ``T_view3_view1``: :class:`RigidTransform` s taking view-1 points into the frames
      of view 2 (right camera) and view 3 (projector); metres when a baseline was given.
    - ``P`` ``(3, 3, 4)``: the metric cameras ``K_v [R_v | t_v]``.
    - ``T`` ``(3, 3, 3)``: their trifocal tensor (pixels, ``‖T‖_F = 1``), for spotlighting.
    - ``points`` ``(n, 3)``: the triangulated points in view 1's frame.
    - ``rms_px``: per-point 2-D RMS reprojection error over the three views and the inliers.
    - ``projective``: the :class:`TrifocalFit` the rig was upgraded from.
    """

    K: Float[Array, "3 3 3"]
    T_view2_view1: RigidTransform
    T_view3_view1: RigidTransform
    P: Float[Array, "3 3 4"]
    T: Float[Array, "3 3 3"]
    points: Float[Array, "n 3"]
    rms_px: float
    projective: TrifocalFit


def _pose_from_essential(E, K1, Kv, x1, xv):
    n1 = cv2.undistortPoints(np.ascontiguousarray(x1[:, None]), K1, None)[:, 0]
    nv = cv2.undistortPoints(np.ascontiguousarray(xv[:, None]), Kv, None)[:, 0]
    E = np.asarray(E, np.float64)
    _, R, t, _ = cv2.recoverPose(E, n1, nv, np.eye(3))
    return R, t[:, 0]


def _baseline_ratio(T_measured, K, R2, t2, R3, t3):
    """The ``s`` in ``P₃ = K₃[R₃ | s t₃]`` that makes the cameras' tensor match the measured one (up to scale)."""
    P1 = K[0] @ np.hstack([np.eye(3), np.zeros((3, 1))])
    P2 = K[1] @ np.hstack([R2, t2[:, None]])

    def tensor(s):
        return np.asarray(trifocal_from_cameras(P1, P2, K[2] @ np.hstack([R3, s * t3[:, None]])))

    T0, T1 = tensor(0.0), tensor(1.0)
    A = np.stack([np.ravel(T_measured), -np.ravel(T1 - T0)], axis=1)
    (_, s), *_ = np.linalg.lstsq(A, np.ravel(T0), rcond=None)
    return float(s)


def _metric_residual(rig, X, observed):
    """Pixel residuals ``(3, 2)`` of one point ``X`` (view-1 frame) seen by the three pinhole cameras,
    ``rig = (cameras, T_view2_view1, T_view3_view1)``."""
    cameras, T2, T3 = rig
    points = (X, T2.transform().apply(X), T3.transform().apply(X))
    return jnp.stack([camera.project(p) for camera, p in zip(cameras, points, strict=True)]) - observed


def _triangulate_metric(P, x):
    """DLT points ``(n, 3)`` from pixel cameras ``P`` ``(3, 3, 4)`` and pixels ``x`` ``(3, n, 2)``."""
    rows = x[:, :, :, None] * P[:, None, 2:3, :] - P[:, None, :2, :]  # (v, n, 2, 4)
    rows = np.transpose(rows, (1, 0, 2, 3)).reshape(x.shape[1], 6, 4)
    rows = rows / np.linalg.norm(rows, axis=-1, keepdims=True)
    X = np.linalg.svd(rows)[2][:, -1]
    return X[:, :3] / X[:, 3:]


def calibrate_trifocal_rig(
    x1: Float[ArrayLike, "n 2"],
    x2: Float[ArrayLike, "n 2"],
    x3: Float[ArrayLike, "n 2"],
    K: Float[ArrayLike, "3 3 3"],
    baseline_m: float | None = None,
    method: str = "gold",
    robust: bool | None = None,
    threshold_px: float = 3.0,
) -> TrifocalRig:
    """Calibrate a camera pair + projector from corner triplets and known intrinsics (paper §III).

    **Arguments:**

    - ``x1``, ``x2``, ``x3``: pixels ``(n, 2)`` of the same points in the left camera, the right camera
      and the projector (undistorted: the model is pinhole), ``n ≥ 7``, not all on one plane.
    - ``K``: the three intrinsic matrices ``(3, 3, 3)``.
    - ``baseline_m``: the distance between the two cameras' centres, which sets the metric scale;
      ``None`` gives a unit baseline.
    - ``method``, ``robust``, ``threshold_px``: as :func:`diffprocam.fit.fit_trifocal`.

    **Returns:** a :class:`TrifocalRig`.

    **Raises:** ``ValueError`` when the triplets do not determine a rig in front of the cameras.
    """
    K = np.asarray(K, np.float64)
    if K.shape != (3, 3, 3):
        raise ValueError(f"K: expected three 3×3 intrinsic matrices (3, 3, 3), got {K.shape}")
    fit = fit_trifocal(x1, x2, x3, method=method, robust=robust, threshold_px=threshold_px)
    inliers = np.asarray(fit.inliers)
    x = np.stack([np.asarray(v, np.float64)[inliers] for v in (x1, x2, x3)])
    F21, F31 = (np.asarray(F) for F in fundamental_from_trifocal(fit.T))
    R2, t2 = _pose_from_essential(K[1].T @ F21 @ K[0], K[0], K[1], x[0], x[1])
    R3, t3 = _pose_from_essential(K[2].T @ F31 @ K[0], K[0], K[2], x[0], x[2])
    s = _baseline_ratio(np.asarray(fit.T), K, R2, t2, R3, t3)
    if not s > 0:
        raise ValueError(
            f"the tensor puts the third view's centre behind the first two (baseline ratio {s:.3g}): "
            "check the triplets' order (left, right, projector) and the intrinsics"
        )
    P0 = np.einsum(
        "vab,vbc->vac",
        K,
        np.stack(
            [
                np.hstack([np.eye(3), np.zeros((3, 1))]),
                np.hstack([R2, t2[:, None]]),
                np.hstack([R3, s * t3[:, None]]),
            ]
        ),
    )
    X0 = _triangulate_metric(P0, x)
    cameras = tuple(Camera.from_opencv(K_v, None, _UNKNOWN_SIZE, _UNKNOWN_SIZE) for K_v in K)
    poses = (
        PoseParameters(np.asarray(so3_log(jnp.asarray(R2))), t2),
        PoseParameters(np.asarray(so3_log(jnp.asarray(R3))), s * t3),
    )
    shared0, constants = eqx.partition((cameras, *poses), (False, True, True))  # the intrinsics stay fixed
    problem = make_block_problem(
        _metric_residual, np.transpose(x, (1, 0, 2)), shared0, X0, constants=constants
    )
    result = solve_block_least_squares(problem, shared0, X0, max_steps=200)
    T2, T3 = (pose.transform() for pose in result.shared[1:])
    R2, R3 = np.asarray(T2.R), np.asarray(T3.R)
    scale = (1.0 if baseline_m is None else float(baseline_m)) / np.linalg.norm(np.asarray(T2.t))
    t2, t3, X = scale * np.asarray(T2.t), scale * np.asarray(T3.t), scale * np.asarray(result.blocks)
    P = np.einsum(
        "vab,vbc->vac",
        K,
        np.stack(
            [
                np.hstack([np.eye(3), np.zeros((3, 1))]),
                np.hstack([R2, t2[:, None]]),
                np.hstack([R3, t3[:, None]]),
            ]
        ),
    )
    T = np.asarray(trifocal_from_cameras(*P))
    T = T / np.linalg.norm(T) * np.sign(T.flat[np.argmax(np.abs(T))])
    return TrifocalRig(
        K=jnp.asarray(K),
        T_view2_view1=RigidTransform(jnp.asarray(R2), jnp.asarray(t2)),
        T_view3_view1=RigidTransform(jnp.asarray(R3), jnp.asarray(t3)),
        P=jnp.asarray(P),
        T=jnp.asarray(T),
        points=jnp.asarray(X),
        rms_px=float(result.rms),
        projective=fit,
    )


class Ellipse(eqx.Module):
    """An ellipse in an image: ``centre`` ``(2,)``, ``semi_axes`` ``(a, b)`` with ``a ≥ b`` (pixels) and
    ``angle``: the major axis' direction, radians from the +u axis towards +v."""

    centre: Float[Array, "2"]
    semi_axes: Float[Array, "2"]
    angle: Float[Array, ""]

    def features(self) -> Float[Array, "5 2"]:
        """Centre, the two vertices (ends of the major axis) and the two co-vertices."""
        u = jnp.stack([jnp.cos(self.angle), jnp.sin(self.angle)])
        v = jnp.stack([-jnp.sin(self.angle), jnp.cos(self.angle)])
        a, b = self.semi_axes[0], self.semi_axes[1]
        c = self.centre
        return jnp.stack([c, c + a * u, c - a * u, c + b * v, c - b * v])

    def polygon(self, n: int = 64) -> Float[Array, "n 2"]:
        """``n`` points on the ellipse, to draw or fill it in the projector image."""
        phi = jnp.linspace(0.0, 2 * jnp.pi, n, endpoint=False)
        local = jnp.stack([self.semi_axes[0] * jnp.cos(phi), self.semi_axes[1] * jnp.sin(phi)], axis=1)
        c, s = jnp.cos(self.angle), jnp.sin(self.angle)
        R = jnp.array([[c, -s], [s, c]])
        return self.centre[None] + local @ R.T


def fit_ellipse(contour: Float[ArrayLike, "n 2"]) -> Ellipse:
    """The least-squares ellipse of a contour (``cv2.fitEllipse``; ``(n, 2)`` or OpenCV's ``(n, 1, 2)``)."""
    points = np.asarray(contour, np.float64).reshape(-1, 2)
    if points.shape[0] < 5:
        raise ValueError(f"contour: an ellipse needs at least 5 points, got {points.shape[0]}")
    (cx, cy), (w, h), angle_deg = cv2.fitEllipse(points.astype(np.float32))
    angle = np.radians(angle_deg)
    if h > w:  # OpenCV's width lies along `angle`; put the major axis first
        w, h, angle = h, w, angle + np.pi / 2
    return Ellipse(jnp.array([cx, cy]), jnp.array([w / 2, h / 2]), jnp.asarray(np.mod(angle, np.pi)))


def _ellipse_from_conjugate_diameters(centre, vertices):
    """The ellipse ``c + p cos φ + q sin φ`` with conjugate semi-diameters ``p``, ``q``.

    A vertex and a co-vertex are conjugate semi-diameters of the camera ellipse; the plane homography
    between the views is locally affine and affinities keep conjugacy, so their transfers are conjugate
    semi-diameters of the projector ellipse (``vertices``: major ends, then minor ends). Its axes are the
    singular vectors and values of ``M = [p q]`` (``(x − c)ᵀ (M Mᵀ)⁻¹ (x − c) = 1``).
    """
    p = (vertices[0] - vertices[1]) / 2
    q = (vertices[2] - vertices[3]) / 2
    U, S, _ = np.linalg.svd(np.stack([p, q], axis=1))
    if not S[1] > 1e-9 * S[0]:
        raise ValueError(
            "the transferred vertices do not bound an ellipse in the projector (degenerate view)"
        )
    return Ellipse(
        jnp.asarray(centre), jnp.asarray(S), jnp.asarray(np.mod(np.arctan2(U[1, 0], U[0, 0]), np.pi))
    )


def _on_epipolar_lines(ellipse: Ellipse, F21, centre1, points1):
    """For rim points of view 1, their partners on the view-2 outline ``ellipse``: where the epipolar line
    of each meets the outline, on the same side of the centre (``(x′ − c′)·(x − c) > 0``).

    The vertices of the two camera ellipses are not images of one 3-D point, and the transfer is
    sensitive to a mismatch along the epipolar line (it is a disparity error); the epipolar line of a
    view-1 rim point meets the view-2 outline at its true match (for a rim that is a curve in space,
    such as a disc's edge). Of the two crossings, the match lies on the same side of the object as in
    view 1 (the cameras are not turned half a circle against each other). Choosing by side, not by the
    view-2 ellipse's own vertices, keeps a nearly circular outline — whose axes point anywhere — right.
    Where the line misses the outline (a tangent point and noise) the outline's point nearest it is used.
    """
    c = np.asarray(ellipse.centre)
    a, b = np.asarray(ellipse.semi_axes)
    u = np.array([np.cos(ellipse.angle), np.sin(ellipse.angle)])
    M = np.stack([a * u, b * np.array([-u[1], u[0]])], axis=1)  # x = c + M (cos t, sin t)
    out = np.empty((len(points1), 2))
    for k, p in enumerate(points1):
        line = F21 @ np.array([p[0], p[1], 1.0])
        A, B = line[:2] @ M
        C = line[:2] @ c + line[2]
        r = np.hypot(A, B)  # along the outline the line's value is r cos(t − base) + C
        base = np.arctan2(B, A)
        if r <= abs(C):
            angles = (base + np.pi if C > 0 else base,)
        else:
            spread = np.arccos(-C / r)
            angles = (base + spread, base - spread)
        hits = [c + M @ np.array([np.cos(t), np.sin(t)]) for t in angles]
        out[k] = max(hits, key=lambda h: float(np.dot(h - c, p - centre1)))
    return out


def spotlight_ellipse(
    T: Float[ArrayLike, "3 3 3"], contour1: Float[ArrayLike, "n 2"], contour2: Float[ArrayLike, "m 2"]
) -> Ellipse:
    """The projector ellipse that spotlights an object seen with these contours in views 1 and 2 (§IV-C).

    **Arguments:** ``T``: the rig's tensor (view 3 = projector); ``contour1``, ``contour2``: the object's
    outline in the two cameras (pinhole pixels; any number of points ≥ 5 each; they need not correspond).

    **Returns:** the :class:`Ellipse` in projector pixels.

    **Raises:** ``ValueError`` when a feature point cannot be transferred (it lies at an epipole) or the
    transferred points do not bound an ellipse.
    """
    T = jnp.asarray(T, jnp.float64)
    f1 = np.asarray(fit_ellipse(contour1).features())
    outline2 = fit_ellipse(contour2)
    F21, _ = fundamental_from_trifocal(T)
    f2 = np.concatenate(
        [np.asarray(outline2.centre)[None], _on_epipolar_lines(outline2, np.asarray(F21), f1[0], f1[1:])]
    )
    x3, valid = transfer_point(T, jnp.asarray(f1), jnp.asarray(f2))
    if not bool(jnp.all(valid)):
        raise ValueError("an ellipse feature point lies at an epipole: the object is on the camera baseline")
    x3 = np.asarray(x3)
    return _ellipse_from_conjugate_diameters(x3[0], x3[1:])
