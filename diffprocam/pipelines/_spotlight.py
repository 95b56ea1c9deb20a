"""The spotlight workflow: salient objects in a stereo pair, matched, and their projector pixels.

:func:`spotlight` reads the left and right images and a ``diffprocam.trifocal/1`` calibration (views in
the order left camera, right camera, projector; pinhole pixels), finds the salient objects of both
cameras (:func:`diffprocam.perceive.spotlight_salient_objects`) and returns them, most salient first,
with their projector pixels. From two still images there is no projector to verify a match with, so
the matches are those of the shape/area pre-filter and the epipolar constraint; the live application
(``diffprocam live --app spotlight``) and :func:`spotlight_simulated_scene` verify every match with a
projected spot.

The tensor is checked before any work: it must be a valid trifocal tensor (the tensor of the three
cameras it itself determines, to 5 % of its norm; an algebraically fitted tensor is exact, a linear fit
on good data within about 1 %), and the camera matrices beside it must give the same tensor.
"""

import dataclasses
import pathlib
from types import SimpleNamespace

import numpy as np

from ..io import load
from ..io._trifocal import TrifocalCalibration

# A tensor is valid when it equals the tensor of the cameras recovered from it to this relative norm.
TRIFOCAL_TOLERANCE = 0.05


class InvalidTrifocalError(ValueError):
    """A ``diffprocam.trifocal/1`` calibration whose tensor cannot be used to transfer points."""


def _unit(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, np.float64)
    return T / np.linalg.norm(T)


def _aligned_distance(A: np.ndarray, B: np.ndarray) -> float:
    A, B = _unit(A), _unit(B)
    return float(min(np.linalg.norm(A - B), np.linalg.norm(A + B)))


def check_trifocal(calibration: TrifocalCalibration, name: str = "calibration") -> np.ndarray:
    """The unit-norm tensor of ``calibration`` after checking that it is a valid trifocal tensor.

    **Raises:** :class:`InvalidTrifocalError` naming ``name`` when the tensor is not the tensor of any
    three cameras (tolerance :data:`TRIFOCAL_TOLERANCE`), or when the camera matrices ``P`` beside it
    give another tensor.
    """
    import jax.numpy as jnp

    from ..models import cameras_from_trifocal, trifocal_from_cameras, trifocal_from_canonical_cameras

    T = _unit(calibration.T)
    P = np.asarray(cameras_from_trifocal(jnp.asarray(T)))
    own = np.asarray(trifocal_from_canonical_cameras(jnp.asarray(P[1]), jnp.asarray(P[2])))
    distance = _aligned_distance(T, own) if np.all(np.isfinite(own)) and np.any(own) else np.inf
    if not distance <= TRIFOCAL_TOLERANCE:
        raise InvalidTrifocalError(
            f"{name}: T is not a valid trifocal tensor (it differs from the tensor of the cameras it "
            f"determines by {distance:.2g} of its norm, more than {TRIFOCAL_TOLERANCE}); fit it with "
            "`diffprocam fit trifocal` from point triplets"
        )
    from_P = np.asarray(trifocal_from_cameras(*(jnp.asarray(p) for p in calibration.P)))
    if not (np.any(from_P) and _aligned_distance(T, from_P) <= TRIFOCAL_TOLERANCE):
        raise InvalidTrifocalError(
            f"{name}: the cameras P do not give the tensor T (P must be the left, right and projector "
            "cameras of T, in that order)"
        )
    return T


def read_colour(path: pathlib.Path) -> np.ndarray:
    """An image file as RGB ``(H, W, 3)`` uint8 (grey images are repeated into three channels).

    **Raises:** ``OSError`` naming the file when it is missing or not an image.
    """
    import cv2

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such image file")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise OSError(f"{path}: not an image OpenCV can read")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


@dataclasses.dataclass(frozen=True, eq=False)
class SpotlightResult:
    """**Fields:** ``objects``: the :class:`~diffprocam.perceive.SpotlitObject` s, most salient first;
    ``image_size``: ``(width, height)`` of the camera images."""

    objects: list
    image_size: tuple[int, int]

    def to_json(self) -> dict:
        """``{"objects": [{"left": [u, v], "right": [u, v], "projector": [u, v], "saliency", "verified",
        "area_px": [left, right], "ellipse"}, ...]}`` (the spotlight command's output)."""
        out = []
        for o in self.objects:
            entry = {
                "left": [round(float(x), 3) for x in o.left.centroid],
                "right": [round(float(x), 3) for x in o.right.centroid],
                "projector": [round(float(x), 3) for x in o.projector],
                "saliency": round(float(o.saliency), 4),
                "verified": bool(o.verified),
                "area_px": [int(o.left.area), int(o.right.area)],
            }
            if o.ellipse is not None:
                entry["ellipse"] = {
                    "centre": [round(float(x), 3) for x in np.asarray(o.ellipse.centre)],
                    "semi_axes": [round(float(x), 3) for x in np.asarray(o.ellipse.semi_axes)],
                    "angle_rad": round(float(o.ellipse.angle), 5),
                }
            out.append(entry)
        return {"objects": out}


def spotlight(left, right, calibration, projector_size: tuple[int, int] | None = None) -> SpotlightResult:
    """Salient objects of a stereo pair and where the projector lights them.

    **Arguments:** ``left``, ``right``: image paths or RGB arrays ``(H, W, 3)`` of the two cameras, the
    same size; ``calibration``: a ``diffprocam.trifocal/1`` path or :class:`TrifocalCalibration`;
    ``projector_size``: ``(width, height)`` to drop objects whose projector pixel falls outside the
    projector image (default: the calibration's ``"projector"`` entry if it has one, else no check).

    **Returns:** a :class:`SpotlightResult`; empty when nothing is salient in both views.

    **Raises:** :class:`InvalidTrifocalError`; ``ValueError`` for images of different sizes;
    ``OSError`` for unreadable files; :class:`~diffprocam.io.FileFormatError` for a malformed file.
    """
    import jax

    from ..perceive import spotlight_salient_objects

    jax.config.update("jax_enable_x64", True)
    name = str(calibration) if isinstance(calibration, str | pathlib.Path) else "calibration"
    if isinstance(calibration, str | pathlib.Path):
        calibration = load(calibration)
    if not isinstance(calibration, TrifocalCalibration):
        raise InvalidTrifocalError(
            f"{name}: expected a diffprocam.trifocal/1 calibration, got {type(calibration).__name__}"
        )
    T = check_trifocal(calibration, name)
    images = []
    for label, image in (("left", left), ("right", right)):
        image = read_colour(image) if isinstance(image, str | pathlib.Path) else np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"{label} image: expected an (H, W, 3) RGB image, got shape {image.shape}")
        images.append(image)
    if images[0].shape != images[1].shape:
        (hl, wl), (hr, wr) = images[0].shape[:2], images[1].shape[:2]
        raise ValueError(
            f"images of different sizes: {left} is {wl}x{hl}, {right} is {wr}x{hr}; "
            "the two cameras' images must have the same size"
        )
    if projector_size is None:
        projector = (calibration.extra or {}).get("projector")
        if isinstance(projector, dict) and {"width", "height"} <= projector.keys():
            projector_size = (int(projector["width"]), int(projector["height"]))
    objects = spotlight_salient_objects(images[0], images[1], T, projector_size)
    return SpotlightResult(objects, (images[0].shape[1], images[0].shape[0]))


@dataclasses.dataclass(frozen=True)
class SpotlightScore:
    """Spotlights against a simulated scene's truth. **Fields:** ``both``: objects both cameras see;
    ``spotlit``: of them, those with a spotlight whose left point is on the object in the left image,
    right point on it in the right image and projector point on it in the projector image; ``reported``:
    spotlights reported; ``bad``: reported spotlights on no object, on an object one camera only sees,
    or on an object already spotlit."""

    both: int
    spotlit: int
    reported: int
    bad: int

    @property
    def recall(self) -> float:
        return self.spotlit / self.both if self.both else 1.0

    @property
    def bad_fraction(self) -> float:
        return self.bad / self.reported if self.reported else 0.0

    def __add__(self, other: "SpotlightScore") -> "SpotlightScore":
        return SpotlightScore(
            *(a + b for a, b in zip(dataclasses.astuple(self), dataclasses.astuple(other), strict=True))
        )


def score_spotlights(scene, objects) -> SpotlightScore:
    """Score ``objects`` (:class:`~diffprocam.perceive.SpotlitObject` s) against ``scene``'s ground-truth
    masks (:class:`~diffprocam.sim.StereoObjectScene`)."""

    def at(mask, point):
        u, v = np.round(np.asarray(point, float)).astype(int)
        return int(mask[v, u]) if 0 <= v < mask.shape[0] and 0 <= u < mask.shape[1] else -1

    both = set(np.flatnonzero(scene.visibility.all(axis=1)).tolist())
    left, right, projector = scene.masks
    lit: set[int] = set()
    bad = 0
    for o in objects:
        ids = at(left, o.left.centroid), at(right, o.right.centroid), at(projector, o.projector)
        if ids[0] == ids[1] == ids[2] and ids[0] in both and ids[0] not in lit:
            lit.add(ids[0])
        else:
            bad += 1
    return SpotlightScore(len(both), len(lit), len(objects), bad)


def score_overlay(scene, masks, projector_uv: np.ndarray, camera: int = 0) -> np.ndarray:
    """Score a segmentation overlay against a simulated scene's truth: each camera mask pushed into the
    projector (:func:`~diffprocam.perceive.masks_to_projector` through ``projector_uv``, the camera's
    stripe decoding) against the simulator's projector mask of the object the camera mask is on.

    **Arguments:** ``scene``: a :class:`~diffprocam.sim.StereoObjectScene`; ``masks``: ``(H, W)`` booleans
    of camera ``camera`` (0 left, 1 right); ``projector_uv``: ``(H, W, 2)``.

    **Returns:** ``(n, 4)``: per mask, the object id it is on (the majority of its pixels; −1 when fewer
    than 95 % of them are on that one object), the fraction of its projector pixels that light that
    object (precision), the fraction of the object's projector mask it lights (recall), and whether
    the projector lights the object (1 or 0: at least as many of its pixels as a camera must see of an
    object to count as seeing it; outside the projection a mask has nothing to light).
    """
    from ..perceive import masks_to_projector
    from ..sim._stereo_objects import MIN_VISIBLE_PX

    ids_camera, projector = scene.masks[camera], scene.masks[2]
    labels = masks_to_projector(list(masks), projector_uv, projector.shape[::-1])
    rows = []
    for k, mask in enumerate(masks):
        ids = ids_camera[np.asarray(mask, bool)]
        obj = int(np.bincount(ids + 1).argmax()) - 1 if ids.size else -1
        if obj >= 0 and np.mean(ids == obj) < 0.95:
            obj = -1
        truth = projector == obj if obj >= 0 else np.zeros(projector.shape, bool)
        lit = labels == k + 1
        precision = float(np.mean(projector[lit] == obj)) if lit.any() and obj >= 0 else 0.0
        recall = float(np.mean(lit[truth])) if truth.any() else 0.0
        rows.append((obj, precision, recall, float(np.count_nonzero(truth) >= MIN_VISIBLE_PX)))
    return np.array(rows, float).reshape(-1, 4)


def stereo_scene_trifocal(scene) -> np.ndarray:
    """The unit-norm trifocal tensor of a simulated rig's true cameras (left, right, projector)."""
    import jax
    import jax.numpy as jnp

    from ..models import trifocal_from_cameras

    return _unit(jax.jit(trifocal_from_cameras)(*(jnp.asarray(P) for P in stereo_scene_cameras(scene))))


def stereo_scene_cameras(scene) -> np.ndarray:
    """``P`` ``(3, 3, 4)``: the pinhole cameras ``K[R | t]`` of a simulated stereo rig, left camera first
    (``P1 = K1[I | 0]``), then the right camera and the projector."""
    rig = scene.rig
    poses = (np.eye(4), np.asarray(rig.T_right_left.matrix()), np.asarray(rig.T_projector_left.matrix()))
    return np.stack(
        [
            np.asarray(d.K, np.float64) @ T[:3]
            for d, T in zip((rig.left, rig.right, rig.projector), poses, strict=True)
        ]
    )


def spotlight_simulated_scene(scene, T: np.ndarray | None = None, use_disparity: bool = True, seed: int = 0):
    """Run the verified spotlight loop on a simulated :class:`~diffprocam.sim.StereoObjectScene`.

    The projector shows the Gray stripes (both cameras decode them into disparity, when
    ``use_disparity``), then each candidate pair's spot and each object's ellipse; ``scene.capture``
    plays the cameras. ``T`` defaults to the rig's true tensor (pass a calibrated one to study
    calibration error).

    **Returns:** ``(objects, score, observations)``: the :class:`~diffprocam.perceive.SpotlitObject` s,
    their :class:`SpotlightScore` and how many projector images were shown for verification.
    """
    import jax

    from ..perceive import spotlight_salient_objects, stripe_disparity
    from ..structured_light import gray_code_patterns

    jax.config.update("jax_enable_x64", True)
    rig = scene.rig
    size = (rig.projector.width, rig.projector.height)
    T = stereo_scene_trifocal(scene) if T is None else np.asarray(T)
    disparity = None
    if use_disparity:
        patterns, manifest = gray_code_patterns(*size)
        disparity = stripe_disparity(*scene.gray_stripes(patterns, seed=seed), manifest)
    shown = [0]

    def observe(projector_image):
        shown[0] += 1
        return scene.capture(projector_image, seed=seed + 1000 + shown[0])

    left, right = scene.capture(seed=seed)
    objects = spotlight_salient_objects(left, right, T, size, disparity, observe)
    return objects, score_spotlights(scene, objects), shown[0]


@dataclasses.dataclass(frozen=True, eq=False)
class ServoRun:
    """One simulated grasp approach. **Fields:** ``errors_m``, ``errors_deg``: the true gripper pose's
    distance to the grasp pose per frame; ``offsets_m`` ``(frames, 3)``: the true gripper position minus
    the grasp position per frame (left camera's axes, the paper's Fig. 8); ``estimated_m``: the distance
    from the tracked fiducial; ``final_m``, ``final_deg``: at the end; ``converged``: whether the tracked
    error settled."""

    errors_m: np.ndarray
    errors_deg: np.ndarray
    offsets_m: np.ndarray
    estimated_m: np.ndarray
    final_m: float
    final_deg: float
    converged: bool


# The fiducial sits 60 mm from the gripper's centre (as the paper's marker), above it rather than to its
# left, so that it stays in both views for objects anywhere in their common field of view; facing the cameras.
T_GRIPPER_FIDUCIAL = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, -0.06], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])


def simulate_grasp_servoing(
    rig, T_start: np.ndarray, T_goal: np.ndarray, dt: float = 0.25, max_frames: int = 40, seed: int = 0,
    gains=None, settle_m: float = 2e-3, settle_deg: float = 0.5,
) -> ServoRun:  # fmt: skip
    """Drive a simulated gripper from ``T_start`` to the grasp pose ``T_goal`` (both ``T_camera_gripper``,
    left camera's frame) by PBVS on the fiducial tracked in both cameras of ``rig``
    (:class:`~diffprocam.sim.StereoProcamRig`, pinhole).

    Each frame: both cameras render the fiducial at the gripper's true pose
    (:func:`~diffprocam.sim.render_fiducial`), the tracker follows its corners
    (:class:`~diffprocam.control.FiducialTracker`), :func:`~diffprocam.control.pbvs_velocity` commands the
    gripper for ``dt`` seconds. Stops when the tracked error stays below ``settle_m`` / ``settle_deg``
    for three frames, or after ``max_frames``.
    """
    from ..control import (
        FiducialTracker,
        PbvsGains,
        SimulatedGripper,
        fiducial_grid,
        pbvs_velocity,
        pose_error,
    )
    from ..sim import fiducial_background, render_fiducial

    gains = PbvsGains() if gains is None else gains
    rng = np.random.default_rng(seed)
    # Pinhole stand-ins with their matrices evaluated once (the renderer reads K, width and height).
    cameras = [SimpleNamespace(K=np.asarray(c.K, float), width=c.width, height=c.height) for c in rig.cameras]
    poses = (np.eye(4), np.asarray(rig.T_right_left.matrix(), float))
    P = [np.asarray(c.K, float) @ T[:3] for c, T in zip(cameras, poses, strict=True)]
    grid = fiducial_grid()
    model = grid @ T_GRIPPER_FIDUCIAL[:3, :3].T + T_GRIPPER_FIDUCIAL[:3, 3]
    backgrounds = [fiducial_background(c, seed=seed + k) for k, c in enumerate(cameras)]
    gripper = SimulatedGripper(T_start)
    tracker = FiducialTracker(P[0], P[1], model)

    def images(frame: int):
        T_marker = [T @ gripper.pose @ T_GRIPPER_FIDUCIAL for T in poses]
        return tuple(
            render_fiducial(c, T_m, bg, supersample=3, seed=seed * 1000 + 2 * frame + k)
            for k, (c, T_m, bg) in enumerate(zip(cameras, T_marker, backgrounds, strict=True))
        )

    first = images(0)
    predicted = []
    for Pk in P:  # the robot's kinematics put the corners within a pixel or two of where they are
        x = (np.c_[model, np.ones(len(model))] @ gripper.pose.T) @ Pk.T
        predicted.append(x[:, :2] / x[:, 2:] + rng.normal(0.0, 1.0, (len(model), 2)))
    tracker.start(first, predicted)
    T_estimate = tracker.pose()
    errors, degrees, offsets, estimated = [], [], [], []
    settled = 0
    for frame in range(1, max_frames + 1):
        true_m, true_deg = pose_error(gripper.pose, T_goal)
        est_m, est_deg = pose_error(T_estimate, T_goal)
        errors.append(true_m), degrees.append(true_deg), estimated.append(est_m)
        offsets.append(gripper.pose[:3, 3] - np.asarray(T_goal, float)[:3, 3])
        settled = settled + 1 if est_m < settle_m and est_deg < settle_deg else 0
        if settled >= 3:
            break
        v, omega = pbvs_velocity(T_estimate, T_goal, gains)
        gripper.move(v, omega, dt)
        predicted = SimulatedGripper(T_estimate).move(v, omega, dt)
        T_estimate = tracker.update(images(frame), predicted)
    final_m, final_deg = pose_error(gripper.pose, T_goal)
    return ServoRun(
        np.array(errors), np.array(degrees), np.array(offsets), np.array(estimated), final_m, final_deg,
        settled >= 3,
    )  # fmt: skip


def random_servo_starts(
    T_goal: np.ndarray, n: int, seed: int = 0, reach_m: float = 0.15, max_deg: float = 25.0
):
    """``n`` start poses around ``T_goal``: offsets up to ``reach_m`` per axis (at least 5 cm away) and
    rotations up to ``max_deg`` about random axes; deterministic in ``seed``."""
    import jax.numpy as jnp

    from ..models import so3_exp

    rng = np.random.default_rng(seed)
    starts = []
    while len(starts) < n:
        offset = rng.uniform(-reach_m, reach_m, 3) * np.array([1.0, 0.6, 1.0])
        if np.linalg.norm(offset) < 0.05:
            continue
        axis = rng.normal(size=3)
        angle = np.radians(max_deg) * np.sqrt(rng.uniform())
        T = np.array(T_goal, dtype=float)
        T[:3, :3] = np.asarray(so3_exp(jnp.asarray(axis / np.linalg.norm(axis) * angle))) @ T[:3, :3]
        T[:3, 3] = T[:3, 3] + offset
        starts.append(T)
    return starts
