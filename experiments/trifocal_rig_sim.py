"""Stereo pair + projector calibrated through the trifocal tensor, end to end on simulated images.

Run: ``.venv/bin/python -m experiments.trifocal_rig_sim [--scale 1] [--planes 6] [--frames 5]
[--out experiments]``. Writes ``trifocal_rig_sim.md`` and two PNGs (``trifocal_rig_sim_corners.png``,
``trifocal_rig_sim_spotlight.png``) to the output folder; the committed ``experiments/trifocal_rig_sim.md``
records one run. ``tests/test_trifocal_rig_sim.py`` runs the same steps on half-size images.

The paper's method (Shen et al. 2013) on the simulator's images, nothing taken from the truth but the
intrinsics (the paper calibrates them first) and the stereo baseline (the metric scale):

1. **Calibration (§III).** The projector of :func:`~diffprocam.sim.default_stereo_procam_rig` shows a
   checkerboard (:func:`~diffprocam.structured_light.checker_pattern`) onto a white plane at several poses;
   both cameras' 8-bit images (blur, noise, supersampling, lens distortion) are searched with OpenCV
   (``findChessboardCornersSB``), the corners undistorted with the known lenses, and each corner gives a
   triplet left ↔ right ↔ projector with the projector's exact corner pixel.
   :func:`~diffprocam.fit.calibrate_trifocal_rig` fits the tensor (Gold Standard) and
   upgrades it to the metric rig, which is compared with the simulator's poses.
2. **Spotlighting (§IV-C).** A ball moves in front of a wall. Each frame, under room light, both
   cameras segment it against the empty wall; its centroid is transferred to the projector through the
   tensor (eq. 6) and the ellipse through its contour's centre, vertices and co-vertices
   (:func:`~diffprocam.fit.spotlight_ellipse`) is compared with the projector pixel of the
   ball's centre and with the ball's true outline as the projector sees it. Then the projector shows
   the filled ellipse and the cameras check that it lights the ball (the paper's feedback loop).

``render`` and ``fit`` never import each other; this script composes them.
"""

import argparse
import datetime
import os
import pathlib
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import cv2  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from diffprocam.fit._trifocal_rig import calibrate_trifocal_rig, fit_ellipse, spotlight_ellipse  # noqa: E402
from diffprocam.models import RigidTransform  # noqa: E402
from diffprocam.models._trifocal import transfer_point  # noqa: E402
from diffprocam.sim import (  # noqa: E402
    ImagingModel,
    Plane,
    Sphere,
    capture_stereo,
    default_stereo_procam_rig,
    projector_points_on_plane,
    sample_plane_poses,
    stereo_camera_rays,
    trace_stereo_geometry,
)
from diffprocam.structured_light import checker_pattern  # noqa: E402

INNER_CORNERS = (9, 6)
# Room light for segmenting objects (flat ambient shading, no projector shadows), the projector's
# spotlight seen under dim room light.
ROOM_LIGHT = ImagingModel(reference_distance=1.8, ambient=0.5, gain=0.4)
BALL_RADIUS = 0.07
BALL_ALBEDO, WALL_ALBEDO = 0.85, 0.3


# ---------------------------------------------------------------------------------------------- detection
def detect_projected_corners(image: np.ndarray, inner_corners=INNER_CORNERS) -> np.ndarray | None:
    """Inner corners ``(n, 2)`` of a projected checkerboard in OpenCV order, or ``None``.

    ``findChessboardCornersSB`` (sub-pixel by itself; ``(n, 1, 2)`` or ``(n, 2)`` accepted). Its
    numbering may start at either end of a symmetric board; the pattern's square on the first corner's
    outer diagonal is black (:func:`checker_pattern`) and the neighbouring outer square white, so the
    order is reversed when the image says otherwise.
    """
    found, corners = cv2.findChessboardCornersSB(image, inner_corners, flags=cv2.CALIB_CB_ACCURACY)
    if not found:
        return None
    c = np.asarray(corners, np.float64).reshape(-1, 2)
    nx = inner_corners[0]
    dx, dy = c[1] - c[0], c[nx] - c[0]

    def grey(p):
        u, v = int(round(p[0])), int(round(p[1]))
        inside = 0 <= v < image.shape[0] and 0 <= u < image.shape[1]
        return float(image[v, u]) if inside else np.nan

    if grey(c[0] - 0.5 * dx - 0.5 * dy) > grey(c[0] - 0.5 * dx + 0.5 * dy):
        c = c[::-1].copy()
    return c


def undistorted_pixels(camera, uv) -> np.ndarray:
    """Pinhole pixels ``K · undistort(K⁻¹ uv)`` ``(n, 2)``: what the trifocal model (no lens) expects.

    Padded to a power of two so that contours of every length reuse a few compiled undistortions.
    """
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    n = len(uv)
    padded = np.concatenate([uv, np.repeat(uv[:1], (1 << max(n - 1, 1).bit_length()) - n, axis=0)])
    xy = np.asarray(camera.normalized_from_pixel(jnp.asarray(padded)))[:n]
    return xy @ np.asarray(camera.K)[:2, :2].T + np.asarray(camera.K)[:2, 2]


def _relative_errors(estimate: RigidTransform, truth: RigidTransform) -> tuple[float, float]:
    """Rotation error (degrees) and translation error (mm) of ``estimate`` against ``truth``."""
    dR = np.asarray(estimate.R) @ np.asarray(truth.R).T
    angle = np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
    return float(angle), float(1000 * np.linalg.norm(np.asarray(estimate.t) - np.asarray(truth.t)))


# -------------------------------------------------------------------------------------------- calibration
def calibration_captures(rig, n_planes: int, seed: int = 0, supersample: int = 2):
    """Render the projected checkerboard on ``n_planes`` plane poses in both cameras.

    **Returns:** a list of dicts: ``images`` (left, right uint8), ``truth`` (true camera pixels
    ``(2, n, 2)``), ``projector_uv`` ``(n, 2)``.
    """
    pattern, corners, _ = checker_pattern(rig.projector.width, rig.projector.height, INNER_CORNERS)
    rays = stereo_camera_rays(rig, supersample)
    captures = []
    for i, T_world_plane in enumerate(sample_plane_poses(rig, corners, n_planes, seed=seed)):
        geometry = trace_stereo_geometry((Plane(T_world_plane, albedo=0.8),), rig, rays)
        images = capture_stereo(geometry, jnp.asarray(pattern), jax.random.PRNGKey(1000 * seed + i))
        X = projector_points_on_plane(rig, T_world_plane, jnp.asarray(corners))
        truth = [
            np.asarray(camera.project(T.apply(X)))
            for camera, T in zip(rig.cameras, rig.T_cameras_world, strict=True)
        ]
        captures.append(
            {"images": [np.asarray(im) for im in images], "truth": np.stack(truth), "projector_uv": corners}
        )
    return captures


def calibrate(rig, captures) -> dict:
    """Detect the corners, build the triplets, calibrate; errors against the simulator's truth."""
    x1, x2, x3, corner_errors = [], [], [], []
    for cap in captures:
        detected = [detect_projected_corners(im) for im in cap["images"]]
        if any(d is None for d in detected):
            continue
        cap["detected"] = detected
        corner_errors.append(np.linalg.norm(np.stack(detected) - cap["truth"], axis=-1).ravel())
        x1.append(undistorted_pixels(rig.left, detected[0]))
        x2.append(undistorted_pixels(rig.right, detected[1]))
        x3.append(undistorted_pixels(rig.projector, cap["projector_uv"]))
    K = np.stack([np.asarray(d.K) for d in (rig.left, rig.right, rig.projector)])
    baseline = float(rig.baseline_m)
    triplets = (np.concatenate(x1), np.concatenate(x2), np.concatenate(x3))
    seconds = []
    for _ in range(2):  # the first call compiles the solvers
        start = time.perf_counter()
        calibrated = calibrate_trifocal_rig(*triplets, K, baseline_m=baseline)
        seconds.append(time.perf_counter() - start)
    rot2, trans2 = _relative_errors(calibrated.T_view2_view1, rig.T_right_left)
    rot3, trans3 = _relative_errors(calibrated.T_view3_view1, rig.T_projector_left)
    corner_errors = np.concatenate(corner_errors)
    ratio_true = np.linalg.norm(np.asarray(rig.T_projector_left.inverse().t)) / baseline
    ratio = np.linalg.norm(np.asarray(calibrated.T_view3_view1.inverse().t)) / np.linalg.norm(
        np.asarray(calibrated.T_view2_view1.inverse().t)
    )
    return {
        "rig": calibrated,
        "planes_used": len(x1),
        "triplets": int(sum(len(x) for x in x1)),
        "inliers": int(np.sum(np.asarray(calibrated.projective.inliers))),
        "x": np.stack(triplets),
        "corner_rms_px": float(np.sqrt(np.mean(corner_errors**2))),
        "corner_max_px": float(corner_errors.max()),
        "tensor_rms_px": float(calibrated.projective.rms_px),
        "metric_rms_px": float(calibrated.rms_px),
        "right_rotation_deg": rot2,
        "right_translation_mm": trans2,
        "projector_rotation_deg": rot3,
        "projector_translation_mm": trans3,
        "baseline_ratio": float(ratio),
        "baseline_ratio_true": float(ratio_true),
        "seconds_first": seconds[0],
        "seconds": seconds[1],
    }


# ------------------------------------------------------------------------------------------- spotlighting
def ball_path(n_frames: int) -> np.ndarray:
    """Ball centres ``(n, 3)`` (world = left camera): a sweep across the rig's view 1.2–1.6 m away."""
    s = np.linspace(0.0, 1.0, n_frames)
    return np.stack([-0.2 + 0.6 * s, 0.1 - 0.22 * s, 1.2 + 0.4 * s], axis=1)


def _wall():
    return Plane(RigidTransform(jnp.eye(3), jnp.array([0.0, 0.0, 1.9])), albedo=WALL_ALBEDO)


def _ball_mask(frame: np.ndarray, background: np.ndarray) -> np.ndarray:
    """The largest blob that differs from the empty wall by more than 25 grey levels, as its outer
    contour ``(m, 2)`` (pixels) and its centroid ``(2,)``."""
    mask = (np.abs(frame.astype(np.int16) - background.astype(np.int16)) > 25).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise ValueError("the ball is not visible")
    contour = max(contours, key=cv2.contourArea)
    m = cv2.moments(contour)
    return contour.reshape(-1, 2).astype(np.float64), np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])


def _true_outline(device, T_device_world, centre: np.ndarray, radius: float, n: int = 180) -> np.ndarray:
    """A ball's outline in a device's pixels ``(n, 2)``: the circle where the device's rays graze it."""
    c = np.asarray(T_device_world.apply(jnp.asarray(centre)))
    d = np.linalg.norm(c)
    axis = c / d
    e1 = np.cross(axis, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = c * (1 - radius**2 / d**2) + radius * np.sqrt(1 - radius**2 / d**2) * (
        np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    )
    return np.asarray(device.project(jnp.asarray(rim)))


def _fill(polygon: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A polygon ``(n, 2)`` (projector pixels) filled into a ``size = (W, H)`` uint8 image, 1/16 px exact."""
    image = np.zeros((size[1], size[0]), np.uint8)
    cv2.fillPoly(image, [np.round(np.asarray(polygon) * 16).astype(np.int32)], 255, cv2.LINE_AA, shift=4)
    return image


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a > 127, b > 127
    return float((a & b).sum() / max((a | b).sum(), 1))


def spotlight_frames(rig, T, n_frames: int, supersample: int = 1, seed: int = 0) -> list[dict]:
    """Track the ball through ``n_frames`` and spotlight it with the calibrated tensor ``T``."""
    rays = stereo_camera_rays(rig, supersample)
    dark = jnp.zeros((rig.projector.height, rig.projector.width), jnp.uint8)
    background = capture_stereo(
        trace_stereo_geometry((_wall(),), rig, rays, ROOM_LIGHT), dark, jax.random.PRNGKey(seed), ROOM_LIGHT
    )
    frames = []
    for i, centre in enumerate(ball_path(n_frames)):
        scene = (Sphere(centre, BALL_RADIUS, albedo=BALL_ALBEDO), _wall())
        geometry = trace_stereo_geometry(scene, rig, rays, ROOM_LIGHT)
        key = jax.random.PRNGKey(1000 * seed + i + 1)
        images = capture_stereo(geometry, dark, key, ROOM_LIGHT)
        found = [
            _ball_mask(np.asarray(im), np.asarray(bg)) for im, bg in zip(images, background, strict=True)
        ]
        contours = [undistorted_pixels(cam, f[0]) for cam, f in zip(rig.cameras, found, strict=True)]
        centroids = [
            undistorted_pixels(cam, f[1][None])[0] for cam, f in zip(rig.cameras, found, strict=True)
        ]
        point, valid = transfer_point(T, centroids[0], centroids[1])
        spot = spotlight_ellipse(T, contours[0], contours[1])
        truth_centre = np.asarray(rig.projector.project(rig.T_projector_left.apply(jnp.asarray(centre))))
        outline = _true_outline(rig.projector, rig.T_projector_left, centre, BALL_RADIUS)
        # The floor of the method: the true camera silhouettes' centres, transferred. A ball's silhouette
        # is an ellipse whose centre is not the image of the ball's centre (perspective pushes it outward).
        silhouette_centres = [
            fit_ellipse(undistorted_pixels(cam, _true_outline(cam, T_cw, centre, BALL_RADIUS))).centre
            for cam, T_cw in zip(rig.cameras, rig.T_cameras_world, strict=True)
        ]
        floor, _ = transfer_point(T, *silhouette_centres)
        truth = fit_ellipse(outline)
        # The feedback loop: project the filled ellipse, see whether it lights the ball.
        size = (rig.projector.width, rig.projector.height)
        spot_image = _fill(np.asarray(spot.polygon(96)), size)
        lit = capture_stereo(geometry, jnp.asarray(spot_image), key, ROOM_LIGHT)
        ball_lit, light_on_ball = [], []
        for im, unlit, (contour_px, _) in zip(lit, images, found, strict=True):
            ball = np.zeros(unlit.shape, np.uint8)
            cv2.fillPoly(ball, [np.round(contour_px).astype(np.int32)], 1)
            ball = ball.astype(bool)
            bright = np.asarray(im).astype(np.int16) - np.asarray(unlit).astype(np.int16) > 20
            ball_lit.append(float(bright[ball].mean()))
            light_on_ball.append(float(bright[ball].sum() / max(bright.sum(), 1)))
        frames.append(
            {
                "centre_m": centre,
                "valid": bool(valid),
                "truth_px": truth_centre,
                "transferred_px": np.asarray(point),
                "centroid_error_px": float(np.linalg.norm(np.asarray(point) - truth_centre)),
                "silhouette_floor_px": float(np.linalg.norm(np.asarray(floor) - truth_centre)),
                "ellipse": spot,
                "truth_ellipse": truth,
                "outline": outline,
                "ellipse_centre_error_px": float(np.linalg.norm(np.asarray(spot.centre) - truth_centre)),
                "semi_axes_error": float(
                    np.max(np.abs(np.asarray(spot.semi_axes) / np.asarray(truth.semi_axes) - 1))
                ),
                "iou": _iou(spot_image, _fill(outline, size)),
                "ball_lit": min(ball_lit),
                "light_on_ball": min(light_on_ball),
                "lit_images": [np.asarray(im) for im in lit],
                "spot_image": spot_image,
            }
        )
    return frames


# ------------------------------------------------------------------------------------------------ figures
def _point(p, scale: float) -> tuple[int, int]:
    """A sub-pixel position for OpenCV's drawing calls with ``shift=4`` (1/16 px)."""
    return (round(16 * (p[0] * scale + 0.5 * scale - 0.5)), round(16 * (p[1] * scale + 0.5 * scale - 0.5)))


def _marks(canvas, detected, truth, scale: float, size: int) -> None:
    for p, q in zip(detected, truth, strict=True):
        cv2.circle(canvas, _point(q, scale), 16 * size, (0, 0, 255), 1, cv2.LINE_AA, shift=4)
        x, y = _point(p, scale)
        for dx, dy in ((16 * size, 0), (0, 16 * size)):
            cv2.line(canvas, (x - dx, y - dy), (x + dx, y + dy), (0, 200, 0), 1, cv2.LINE_AA, shift=4)


def corners_figure(capture: dict, width: int = 760, zoom: int = 8) -> np.ndarray:
    """Both camera views of one plane pose with the detected corners (green crosses) and the truth (red
    circles), and below them, ``zoom`` × enlarged, the first corner of each view."""
    scale = width / (2 * capture["images"][0].shape[1])
    panels, insets = [], []
    for image, detected, truth in zip(capture["images"], capture["detected"], capture["truth"], strict=True):
        small = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        panel = cv2.cvtColor(small, cv2.COLOR_GRAY2BGR)
        _marks(panel, detected, truth, scale, 4)
        panels.append(panel)
        half = 8
        u0, v0 = (int(round(c)) - half for c in truth[0])
        crop = image[v0 : v0 + 2 * half, u0 : u0 + 2 * half]
        inset = cv2.cvtColor(
            cv2.resize(crop, None, fx=zoom, fy=zoom, interpolation=cv2.INTER_NEAREST), cv2.COLOR_GRAY2BGR
        )
        _marks(inset, detected[:1] - [u0, v0], truth[:1] - [u0, v0], zoom, 12)
        insets.append(inset)
    top = np.hstack(panels)
    bottom = np.zeros((insets[0].shape[0], top.shape[1], 3), np.uint8)
    for k, inset in enumerate(insets):
        x = k * panels[0].shape[1] + (panels[0].shape[1] - inset.shape[1]) // 2
        bottom[:, x : x + inset.shape[1]] = inset
    return np.vstack([top, bottom])


def spotlight_figure(rig, frames: list[dict], width: int = 900) -> np.ndarray:
    """Left: the projector image with every frame's spotlight (filled, grey), its ellipse (green), the
    ball's true outline (red) and centre (red cross). Right: the left camera under the last spotlight."""
    camera = frames[-1]["lit_images"][0]
    height = round(
        width
        * rig.projector.height
        / (rig.projector.width + camera.shape[1] * rig.projector.height / camera.shape[0])
    )
    scale = height / rig.projector.height
    fill = np.zeros((rig.projector.height, rig.projector.width), np.uint8)
    for f in frames:
        fill = np.maximum(fill, f["spot_image"])
    projector = cv2.cvtColor(
        cv2.resize(fill // 3, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA), cv2.COLOR_GRAY2BGR
    )
    for f in frames:
        outline = np.array([_point(p, scale) for p in f["outline"]], np.int32)
        cv2.polylines(projector, [outline], True, (0, 0, 255), 1, cv2.LINE_AA, shift=4)
        ellipse = np.array([_point(p, scale) for p in np.asarray(f["ellipse"].polygon(96))], np.int32)
        cv2.polylines(projector, [ellipse], True, (0, 220, 0), 1, cv2.LINE_AA, shift=4)
        x, y = _point(f["truth_px"], scale)
        for dx, dy in ((16 * 6, 0), (0, 16 * 6)):
            cv2.line(projector, (x - dx, y - dy), (x + dx, y + dy), (0, 0, 255), 1, cv2.LINE_AA, shift=4)
    camera_scale = height / camera.shape[0]
    camera = cv2.cvtColor(
        cv2.resize(camera, None, fx=camera_scale, fy=camera_scale, interpolation=cv2.INTER_AREA),
        cv2.COLOR_GRAY2BGR,
    )
    return np.hstack([projector, camera[:height]])


# --------------------------------------------------------------------------------------------------- main
def _report(args, rig, cal: dict, frames: list[dict], render_s: float) -> str:
    L = rig.left
    rows = "\n".join(
        f"| {i} | {f['centre_m'][2]:.2f} | {f['centroid_error_px']:.2f} | {f['silhouette_floor_px']:.2f} | "
        f"{f['ellipse_centre_error_px']:.2f} | "
        f"{100 * f['semi_axes_error']:.1f} % | {f['iou']:.3f} | {100 * f['ball_lit']:.0f} % | "
        f"{100 * f['light_on_ball']:.0f} % |"
        for i, f in enumerate(frames)
    )
    return f"""# Stereo + projector rig through the trifocal tensor, on simulated images

Recorded run of `python -m experiments.trifocal_rig_sim --scale {args.scale} --planes {args.planes} --frames {args.frames}`
({datetime.date.today().isoformat()}, shared 2-core CPU). The method and the composition are in the script's
docstring; `tests/test_trifocal_rig_sim.py` runs the same steps at half size.

**Rig** (`diffprocam.sim.default_stereo_procam_rig(scale={args.scale})`): two {L.width}×{L.height} cameras
(f ≈ {float(L.fx):.0f} px, radial distortion k1 ≈ −0.05) {1000 * float(rig.baseline_m):.0f} mm apart, toed in
towards a wall 1.8 m ahead; a {rig.projector.width}×{rig.projector.height} projector (throw ratio 1.3, lens shift
0.3) midway and 12 cm above. Images: supersampling {args.supersample}², camera blur σ 0.6 px, noise σ 1 grey level,
8 bits.

## 1. Calibration (§III): projected checkerboard on {cal["planes_used"]} plane poses

{INNER_CORNERS[0]}×{INNER_CORNERS[1]} inner corners per pose (`diffprocam patterns checker`), found by
`cv2.findChessboardCornersSB` in both cameras, undistorted with the known lenses; {cal["triplets"]} triplets,
{cal["inliers"]} kept by the fit. Intrinsics and the stereo baseline are given (the paper calibrates
intrinsics first); everything else comes from the tensor.

| quantity | value |
|---|---:|
| OpenCV corners vs truth, RMS / max | {cal["corner_rms_px"]:.3f} / {cal["corner_max_px"]:.3f} px |
| trifocal tensor (Gold Standard) `rms_px` | {cal["tensor_rms_px"]:.3f} px |
| metric rig (bundle-adjusted) `rms_px` | {cal["metric_rms_px"]:.3f} px |
| right camera: rotation / translation error | {cal["right_rotation_deg"]:.4f}° / {cal["right_translation_mm"]:.2f} mm |
| projector: rotation / translation error | {cal["projector_rotation_deg"]:.4f}° / {cal["projector_translation_mm"]:.2f} mm |
| baseline ratio ‖c_projector‖ / ‖c_right‖ (the scale the tensor fixes) | {cal["baseline_ratio"]:.4f} (true {cal["baseline_ratio_true"]:.4f}) |
| calibration time (tensor fit + metric upgrade): first call (compiles) / next call | {cal["seconds_first"]:.1f} s / {1000 * cal["seconds"]:.0f} ms |

The right camera's translation error is only its direction (its length is the given baseline); the
projector's includes the scale the tensor carries from the stereo pair.

![detected corners](trifocal_rig_sim_corners.png)

*Left and right camera, first plane pose: OpenCV's corners (green crosses) on the true corners (red
circles); below, the first corner of each view 8× enlarged (one block = one camera pixel).*

## 2. Spotlighting (§IV-C): a ball of radius {100 * BALL_RADIUS:.0f} cm moving in front of the wall

Each frame: both cameras segment the ball under room light against the empty wall (difference > 25 grey
levels, largest contour); its centroid is transferred to the projector (eq. 6, `transfer_point`) and
`spotlight_ellipse` builds the projector ellipse from the contours. Errors are against the projector pixel
of the ball's true centre and the ball's true outline seen from the projector (semi-axes: the larger
relative error of the two; IoU: intersection over union of the filled ellipse and outline). Then the projector shows the
filled ellipse: "ball lit" is the share of the ball's camera pixels that brighten (worse of the two cameras),
"light on ball" the share of brightened pixels that are on the ball.

| frame | depth (m) | centroid transfer error (px) | same, true silhouettes (px) | ellipse centre error (px) | semi-axes error | IoU with true outline | ball lit | light on ball |
|---|---:|---:|---:|---:|---:|---:|---:|---:|
{rows}

Median centroid transfer error {np.median([f["centroid_error_px"] for f in frames]):.2f} px, worst
{max(f["centroid_error_px"] for f in frames):.2f} px, for a ball {2 * np.mean([float(f["truth_ellipse"].semi_axes[0]) for f in frames]):.0f} px wide in the projector.
The centroid error is not detection or calibration error: transferring the *true* camera silhouettes'
centres (computed from the ball, column 4) gives the same numbers. A ball's silhouette is an ellipse whose
centre is pushed away from the image of the ball's centre by perspective, more the farther the ball is
from a camera's axis (frames 0 and 4); the spotlight aims at the silhouette. "Ball lit" misses the limb,
where the projector's light grazes the ball and brightens it by less than the threshold.
The ellipse is the paper's construction: the camera silhouettes of a ball are different circles on it, so
their vertices are not images of one 3-D point; transferring them after moving each onto its partner's
epipolar line (`spotlight_ellipse`) gives a projector ellipse close to, not equal to, the ball's outline
there. The whole run took {render_s:.0f} s on the shared CPU (rendering dominates).

![spotlight](trifocal_rig_sim_spotlight.png)

*Left: projector image, every frame's spotlight (grey fill, green outline) with the ball's true outline
(red, mostly hidden under the green) and centre (red cross). Right: the left camera under the last frame's
spotlight.*
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=1.0, help="image size factor (default 1)")
    parser.add_argument("--planes", type=int, default=6, help="plane poses (default 6)")
    parser.add_argument("--frames", type=int, default=5, help="spotlight frames (default 5)")
    parser.add_argument("--supersample", type=int, default=2, help="rays per pixel side (default 2)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parent)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rig = default_stereo_procam_rig(args.scale)
    captures = calibration_captures(rig, args.planes, args.seed, args.supersample)
    cal = calibrate(rig, captures)
    frames = spotlight_frames(rig, cal["rig"].T, args.frames, args.supersample, args.seed)
    render_s = time.perf_counter() - start
    args.out.mkdir(parents=True, exist_ok=True)
    first = next(c for c in captures if "detected" in c)
    cv2.imwrite(str(args.out / "trifocal_rig_sim_corners.png"), corners_figure(first))
    cv2.imwrite(str(args.out / "trifocal_rig_sim_spotlight.png"), spotlight_figure(rig, frames))
    (args.out / "trifocal_rig_sim.md").write_text(_report(args, rig, cal, frames, render_s))
    print((args.out / "trifocal_rig_sim.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
