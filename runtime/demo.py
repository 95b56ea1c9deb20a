"""The main job on the simulated rig, end to end: ``make demo`` / ``diffprocam demo``.

1. ``diffprocam simulate procam``: the default camera + lens-shifted projector rig photographs a
   chessboard in several poses under the project's Gray codes (a capture set and its ``truth.json``).
2. ``diffprocam calibrate procam``: decode, corners → projector, one joint bundle adjustment.
3. The calibration against the truth: intrinsics, pose, and the error of the mapping that matters —
   camera pixel + depth → projector pixel — on random scene points.
4. Live projection mapping: the calibrated camera doubles as the depth sensor (the simulator renders its
   noisy depth of a moving scene); the live loop warps camera-space content (a grid locked to the
   surfaces, a spotlight and a label following the ball) into projector frames with the *estimated*
   calibration; fps and capture-to-output latency are measured on the null sink.
5. What the camera sees when the projector shows those frames, rendered with the *true* rig: the
   picture of alignment, and the mapping error on the live scene's surfaces the projector can light.

Everything is written to ``OUT`` (``report.md`` and its pictures); nothing is faked: every number in the
report is computed in this run.
"""

import json
import pathlib
import time

import cv2
import jax
import jax.numpy as jnp
import numpy as np

import diffprocam
from diffprocam.models import RigidTransform
from diffprocam.pipelines import calibrate_procam, decode_view, simulate_procam_capture
from diffprocam.render import Warper
from diffprocam.sim import (
    Box,
    ImagingModel,
    Plane,
    RgbdRig,
    Sphere,
    camera_rays,
    scale_camera,
    shade,
    trace_procam_geometry,
)

from .content import Grid, Layers, Spotlight
from .frames import Frame
from .loop import LiveLoop
from .sinks import open_sink
from .sources.sim import SimSource


def demo_scene(t):
    """A wall 1.6 m in front of the rig, a box on the left and a ball swinging in front: camera frame."""
    t = jnp.asarray(t, dtype=jnp.float32)
    eye = jnp.eye(3)
    wall = Plane(RigidTransform(eye, jnp.array([0.0, 0.0, 1.6])), albedo=(0.8, 0.78, 0.72))
    # A slim box: smaller in the image than the ball, so the spotlight's largest-blob start picks the ball.
    box = Box(RigidTransform(eye, jnp.array([-0.35, 0.1, 1.3])), (0.05, 0.1, 0.05), albedo=(0.55, 0.6, 0.7))
    ball_centre = jnp.stack(
        [0.25 * jnp.sin(1.3 * t), -0.05 + 0.08 * jnp.cos(0.9 * t), 1.0 + 0.1 * jnp.sin(0.7 * t)]
    )
    ball = Sphere(ball_centre, 0.09, albedo=(0.85, 0.5, 0.4))
    return (wall, box, ball)


def mapping_errors(truth, estimate, uv, depth) -> np.ndarray:
    """``|q_estimate − q_truth|`` in projector pixels for camera pixels ``uv`` ``(N, 2)`` at z-depths ``(N,)``."""
    points = truth.camera.unproject(uv, depth)
    q_true = truth.rig.projector_pixel_of_camera_point(points)
    q_est = estimate.rig.projector_pixel_of_camera_point(estimate.camera.unproject(uv, depth))
    return np.linalg.norm(np.asarray(q_est - q_true), axis=-1)


def _lit_by_projector(truth, uv, depth) -> np.ndarray:
    """Which camera pixels + depths the projector can light: their true projector pixel is in its image.

    Elsewhere a mapping error only says how a distortion model extrapolates beyond the calibrated field.
    """
    proj = truth.projector
    q = np.asarray(truth.rig.projector_pixel_of_camera_point(truth.camera.unproject(uv, depth)))
    return (q[:, 0] >= 0) & (q[:, 0] <= proj.width - 1) & (q[:, 1] >= 0) & (q[:, 1] <= proj.height - 1)


def _visible_random_points(truth, n: int, seed: int):
    """Random camera pixels at depths 0.5–1.5 m whose projector pixel lies inside the projector image."""
    rng = np.random.default_rng(seed)
    cam = truth.camera
    uv = rng.uniform([0, 0], [cam.width - 1, cam.height - 1], (4 * n, 2))
    depth = rng.uniform(0.5, 1.5, 4 * n)
    inside = _lit_by_projector(truth, uv, depth)
    return uv[inside][:n], depth[inside][:n]


def _intrinsics_table(truth, estimate) -> list[str]:
    rows = ["| device | parameter | truth | estimate | error | 1σ |", "|---|---|---:|---:|---:|---:|"]
    std = (estimate.std or {}).get("parameters", {})  # "device.name" -> 1σ, as calibrate procam writes it
    for device in ("camera", "projector"):
        t, e = getattr(truth, device), getattr(estimate, device)
        for name in ("fx", "fy", "cx", "cy"):
            a, b = float(getattr(t, name)), float(getattr(e, name))
            sigma = std.get(f"{device}.{name}")
            sigma_text = f"{float(sigma):.3f}" if sigma is not None else ""
            rows.append(f"| {device} | {name} | {a:.3f} | {b:.3f} | {b - a:+.3f} | {sigma_text} |")
    T_t, T_e = truth.T_projector_camera, estimate.T_projector_camera
    dR = np.asarray((T_e @ T_t.inverse()).rvec())
    rows.append(
        f"| rig | baseline (mm) | {1e3 * np.linalg.norm(np.asarray(T_t.t)):.3f} "
        f"| {1e3 * np.linalg.norm(np.asarray(T_e.t)):.3f} "
        f"| {1e3 * np.linalg.norm(np.asarray(T_e.t - T_t.t)):.3f} (vector) | |"
    )
    rows.append(f"| rig | rotation error (deg) | | | {np.degrees(np.linalg.norm(dR)):.4f} | |")
    return rows


def _save_png(path: pathlib.Path, image: np.ndarray) -> None:
    image = np.asarray(image)
    if image.ndim == 3:
        image = image[..., ::-1]  # RGB → OpenCV's BGR
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write {path}")


def _decode_picture(capture: pathlib.Path, view: str) -> np.ndarray:
    """False-colour projector column (left) and row (right) decoded at every camera pixel of one view."""
    manifest = diffprocam.load(capture)
    _, projector_map, valid = decode_view(capture, manifest, view, min_contrast=10.0)
    maps = []
    for axis, size in ((0, manifest.projector_width), (1, manifest.projector_height)):
        grey = np.clip(np.nan_to_num(projector_map[..., axis]) / size * 255, 0, 255).astype(np.uint8)
        colour = cv2.applyColorMap(grey, cv2.COLORMAP_TURBO)[..., ::-1].copy()
        colour[~valid] = 0
        maps.append(colour)
    return np.concatenate(maps, axis=1)


def _live_rig(truth, depth_scale: float) -> RgbdRig:
    """The true rig with its camera as the depth sensor, at ``depth_scale`` × the camera's resolution."""
    sensor = scale_camera(truth.camera, depth_scale)
    return RgbdRig(sensor, sensor, truth.projector, RigidTransform.identity(), truth.T_projector_camera)


DEMO_DISTORTION = "k1k2p1p2"
"""The lens model the demo calibrates (``calibrate procam --distortion``): k3 held at zero, as the
simulated lenses have it."""


def run_demo(out: pathlib.Path, views: int = 9, frames: int = 150, seed: int = 0, scale: float = 1.0,
             log=print) -> dict:  # fmt: skip
    """Run the main job into ``out`` and return the summary written to ``out/summary.json``."""
    jax.config.update("jax_enable_x64", True)
    out.mkdir(parents=True, exist_ok=True)
    capture, rig_path = out / "capture", out / "rig.json"
    started = time.perf_counter()

    log(f"demo: simulating {views} views of a chessboard under Gray-code patterns into {capture}")
    simulate_procam_capture(capture, views=views, seed=seed, scale=scale, progress=log)
    log(f"demo: calibrating the rig from {capture}")
    # The simulated lenses have no k3, and boards that never reach the image corners cannot tell that:
    # chosen from the data, k3 would stay free (correlated with k2) and the corners extrapolate by pixels.
    estimate = calibrate_procam(
        capture,
        figures=rig_path.with_suffix(""),
        progress=lambda text: log(f"calibrate procam: {text}"),
        distortion=DEMO_DISTORTION,
    )
    diffprocam.save(estimate, rig_path)
    for note in estimate.extra["warnings"]:
        log(f"demo: calibration warning: {note}")
    truth = diffprocam.load(capture / "truth.json")

    uv, depth = _visible_random_points(truth, 20000, seed)
    errors = mapping_errors(truth, estimate, uv, depth)
    log(f"demo: mapping error on random scene points: mean {errors.mean():.3f} px, "
        f"95th percentile {np.percentile(errors, 95):.3f} px")  # fmt: skip

    # Live projection mapping with the estimated calibration; the truth only renders the world.
    live_rig = _live_rig(truth, depth_scale=0.5)
    source = SimSource(scene_at=demo_scene, rig=live_rig, fps=30.0, cycle=30, seed=seed)  # a Kinect's rate
    # The depth sensor is the calibrated camera's lens at half its resolution: rescaling is asked for.
    warper = Warper(estimate, camera_size=source.camera_size, resize_depth=True)
    content = Layers(
        Grid(spacing=24, thickness=2, colour=(0, 200, 60)), Spotlight(label="ball", colour=(255, 230, 120))
    )
    sink = open_sink("null", warper.projector_size)
    log(f"demo: live loop, {frames} frames of {source.camera_size[0]}x{source.camera_size[1]} depth -> "
        f"{warper.projector_size[0]}x{warper.projector_size[1]} projector, null sink")  # fmt: skip
    live = LiveLoop(source, content, warper, sink).run(frames=frames).summary()
    log(f"demo: live {live['fps']:.1f} fps, latency p50 {live['latency_ms']['p50']:.1f} ms, "
        f"p95 {live['latency_ms']['p95']:.1f} ms")  # fmt: skip

    # What the true camera sees when the projector shows the warped frames.
    model = ImagingModel(ambient=0.1, gain=2.5, noise_sigma=0.0, supersample=1)
    rays = camera_rays(truth.camera, 1)
    frame_errors, pictures = [], []
    for k in (0, 10, 20):
        depth_k, colour_k = source.frames[k]
        frame = Frame(k, 0.0, depth_k, colour_k)
        projector_image = warper(depth_k, content(frame))
        geometry = trace_procam_geometry(demo_scene(k / 30.0), truth.rig, rays, model)
        seen = np.asarray(shade(geometry, jnp.asarray(projector_image, jnp.float32), model, grey=False))
        seen = np.clip(seen, 0, 255).astype(np.uint8)
        intended = cv2.resize(
            content(frame), (truth.camera.width, truth.camera.height), interpolation=cv2.INTER_NEAREST
        )
        _save_png(out / f"projector_{k:02d}.png", projector_image)
        _save_png(out / f"camera_view_{k:02d}.png", np.concatenate([seen, intended], axis=1))
        pictures.append(k)
        valid = depth_k > 0
        v, u = np.nonzero(valid)
        uv_k = (np.stack([u, v], -1) + 0.5) / 0.5 - 0.5  # depth pixel centres → full-resolution camera pixels
        z_k = depth_k[valid].astype(np.float64)
        lit = _lit_by_projector(truth, uv_k, z_k)  # surfaces the projector can light
        frame_errors.append(mapping_errors(truth, estimate, uv_k[lit], z_k[lit]))
    scene_errors = np.concatenate(frame_errors)
    _save_png(
        out / "capture_white.png", cv2.imread(str(capture / "view_00" / "white.png"), cv2.IMREAD_GRAYSCALE)
    )
    _save_png(out / "decode_view_00.png", _decode_picture(capture, "view_00"))

    summary = {
        "calibration": {
            "rms_px": estimate.rms_px,
            "mapping_error_px": {
                "mean": float(errors.mean()),
                "p95": float(np.percentile(errors, 95)),
                "n": int(len(errors)),
            },
        },
        "live": live,
        "live_scene_mapping_error_px": {
            "mean": float(scene_errors.mean()),
            "p95": float(np.percentile(scene_errors, 95)),
        },
        "seconds": time.perf_counter() - started,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    sizes = {"views": views, "scale": scale, "depth": source.camera_size}
    _write_report(out, truth, estimate, summary, pictures, sizes)
    log(f"demo: report written to {out / 'report.md'} ({summary['seconds']:.0f} s)")
    return summary


def _write_report(out, truth, estimate, summary, pictures, sizes) -> None:
    cal, live = summary["calibration"], summary["live"]
    camera, projector = truth.camera, truth.projector
    scale = f", image sizes × {sizes['scale']:g}" if sizes["scale"] != 1.0 else ""
    rms = ", ".join(f"{device} {float(value):.3f} px" for device, value in cal["rms_px"].items())
    lines = [
        "# diffprocam demo: the simulated projector–camera rig, end to end",
        "",
        "Every number below was computed in this run (`diffprocam demo`); the rig is the simulator's default"
        f"{scale}: a {camera.width}×{camera.height} camera and a {projector.width}×{projector.height} projector "
        "with its principal point below the bottom edge, distortion on both. "
        f"{sizes['views']} board poses were captured; the live loop reads {sizes['depth'][0]}×{sizes['depth'][1]} "
        "depth images.",
        "",
        "## 1. Capture",
        "",
        "![white image of view 0](capture_white.png)",
        "",
        "Decoded projector column (left) and row (right) of every camera pixel, view 0:",
        "",
        "![decode maps](decode_view_00.png)",
        "",
        "## 2. Calibration against the truth",
        "",
        f"Reprojection RMS: {rms}. Lens model: `{DEMO_DISTORTION}` on both devices (k3 held at zero, as the "
        "simulated lenses have it; `diffprocam calibrate procam` chooses the terms from the data unless "
        "`--distortion` forces them, and on views that never reach the image corners keeps k3 free, with "
        "the larger uncertainty it brings there).",
        "",
        *_intrinsics_table(truth, estimate),
        "",
        f"**Mapping error** (camera pixel + depth → projector pixel, {cal['mapping_error_px']['n']} random scene points "
        f"0.5–1.5 m away): mean **{cal['mapping_error_px']['mean']:.3f} px**, 95th percentile "
        f"**{cal['mapping_error_px']['p95']:.3f} px**.",
        "",
        "![residuals](rig.residuals.png)",
        "",
        "Projector-space 1σ of the mapping:",
        "",
        "![uncertainty](rig.uncertainty.png)",
        "",
        "## 3. Live projection mapping",
        "",
        f"{live['frames']} frames, **{live['fps']:.1f} fps**, capture-to-output latency p50 "
        f"**{live['latency_ms']['p50']:.1f} ms**, p95 **{live['latency_ms']['p95']:.1f} ms**, dropped {live['dropped']}, "
        f"errors {live['errors']} (null sink, this machine's CPU).",
        "",
        f"Mapping error on the live scene's surfaces the projector can light: mean {summary['live_scene_mapping_error_px']['mean']:.3f} px, "
        f"95th percentile {summary['live_scene_mapping_error_px']['p95']:.3f} px.",
        "",
        "Left: what the camera sees when the projector shows the frame (rendered with the true rig); "
        "right: the camera-space content that was asked for.",
        "",
    ]
    for k in pictures:
        lines += [
            f"![camera view, frame {k}](camera_view_{k:02d}.png)",
            "",
            f"![projector frame {k}](projector_{k:02d}.png)",
            "",
        ]
    (out / "report.md").write_text("\n".join(lines))
