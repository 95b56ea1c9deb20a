"""Simulator throughput: one 1280×960 capture image of the default rig (goal: ≤ 100 ms after compile).

A capture set lights one board pose with ~44 patterns, so the simulator traces each view once
(rays, first hits, shadow rays, projector pixels, 2×2 supersampling) and then renders each pattern
image from that (projector gamma, bilinear lookup, ambient + projector light, defocus, noise, 8 bits).
Cases: the per-pattern image (the goal's number), against the same computation in NumPy; and the
whole view from scratch (geometry + one image), against the same without supersampling.
"""

import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from diffprocam.models import RigidTransform
from diffprocam.sim import (
    Chessboard,
    ImagingModel,
    board_scene,
    camera_rays,
    capture,
    default_procam_rig,
    sample_board_poses,
    trace_procam_geometry,
)
from diffprocam.structured_light import gray_code_patterns

from .timing import median_ms


def _median_cpu_ms(fn, repeats: int = 15) -> float:
    """Median process CPU time of ``fn()`` (all threads), a check on wall times taken on a shared machine."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.process_time()
        fn()
        times.append((time.process_time() - start) * 1e3)
    return statistics.median(times)


def _numpy_capture(albedo, lit_albedo, uv, pattern, model, rng):
    """The per-pattern step of :func:`diffprocam.sim.capture` in NumPy (grey camera)."""
    radiance = (pattern.astype(np.float32) / 255.0) ** model.projector_gamma
    h, w = radiance.shape
    u = np.clip(uv[..., 0], 0, w - 1)
    v = np.clip(uv[..., 1], 0, h - 1)
    u0 = np.clip(np.floor(u), 0, w - 2).astype(np.int32)
    v0 = np.clip(np.floor(v), 0, h - 2).astype(np.int32)
    fu, fv = u - u0, v - v0
    light = (radiance[v0, u0] * (1 - fu) + radiance[v0, u0 + 1] * fu) * (1 - fv) + (
        radiance[v0 + 1, u0] * (1 - fu) + radiance[v0 + 1, u0 + 1] * fu
    ) * fv
    exposure = model.ambient * albedo + model.gain * lit_albedo * light
    radius = max(1, int(3.0 * model.camera_blur_px + 0.5))
    x = np.arange(-radius, radius + 1, dtype=np.float32)
    kernel = np.exp(-0.5 * (x / model.camera_blur_px) ** 2)
    kernel /= kernel.sum()
    hh, ww = exposure.shape
    padded = np.pad(exposure, ((radius, radius), (0, 0)), mode="edge")
    exposure = sum(k * padded[i : i + hh] for i, k in enumerate(kernel))
    padded = np.pad(exposure, ((0, 0), (radius, radius)), mode="edge")
    exposure = sum(k * padded[:, i : i + ww] for i, k in enumerate(kernel))
    image = 255.0 * np.clip(exposure, 0.0, 1.0) + model.noise_sigma * rng.standard_normal(
        exposure.shape, np.float32
    )
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def run() -> list[dict]:
    rig = default_procam_rig()
    pose = sample_board_poses(rig, Chessboard(RigidTransform.identity(jnp.float32)), 1, seed=0)[0]
    scene = board_scene(Chessboard(pose))
    model = ImagingModel(supersample=2)
    rays = camera_rays(rig.camera, 2)
    geometry = trace_procam_geometry(scene, rig, rays, model).grey()
    patterns, _ = gray_code_patterns(rig.projector.width, rig.projector.height)
    pattern = jnp.asarray(patterns[10])
    key = jax.random.key(0)

    def one_image():
        return capture(geometry, pattern, key, model).block_until_ready()

    per_image = median_ms(one_image, repeats=15)
    per_image_cpu = _median_cpu_ms(one_image)
    albedo = np.asarray(jnp.mean(geometry.albedo, axis=-1))
    lit = np.asarray(jnp.mean(geometry.lit_albedo, axis=-1))
    uv = np.asarray(geometry.projector_uv)
    rng = np.random.default_rng(0)
    numpy_ms = median_ms(lambda: _numpy_capture(albedo, lit, uv, patterns[10], model, rng), repeats=5)

    def whole(m, r):
        return capture(trace_procam_geometry(scene, rig, r, m).grey(), pattern, key, m).block_until_ready()

    model_1 = ImagingModel(supersample=1)
    rays_1 = camera_rays(rig.camera, 1)
    whole_ms = median_ms(lambda: whole(model, rays), repeats=5)
    whole_1_ms = median_ms(lambda: whole(model_1, rays_1), repeats=5)
    return [
        {
            "case": "render: 1280x960 capture image from a traced view (shade+noise+8 bit)",
            "median_ms": per_image,
            "baseline": "same in NumPy",
            "baseline_ms": numpy_ms,
            "note": f"float32, CPU time {per_image_cpu:.0f} ms; goal <= 100 ms",
        },
        {
            "case": "render: 1280x960 view from scratch (trace 2x2 ss + shadows + 1 image)",
            "median_ms": whole_ms,
            "baseline": "same without supersampling",
            "baseline_ms": whole_1_ms,
            "note": "rays cached per camera",
        },
    ]
