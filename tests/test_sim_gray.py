"""Gray-code patterns rendered by the simulator and decoded back to projector pixels."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.models import RigidTransform
from diffprocam.sim import (
    Chessboard,
    ImagingModel,
    camera_rays,
    capture,
    default_procam_rig,
    sample_board_poses,
    trace_procam_geometry,
)
from diffprocam.structured_light import decode_gray, gray_code_patterns


@pytest.fixture(scope="module")
def half_rig_view():
    rig = default_procam_rig(scale=0.5)
    pose = sample_board_poses(rig, Chessboard(RigidTransform.identity()), 1, seed=3)[0]
    model = ImagingModel(supersample=2)
    geometry = trace_procam_geometry((Chessboard(pose),), rig, camera_rays(rig.camera, 2), model)
    patterns, manifest = gray_code_patterns(rig.projector.width, rig.projector.height)
    images = np.stack(
        [
            np.asarray(capture(geometry, jnp.asarray(p, jnp.float32), jax.random.key(i), model))
            for i, p in enumerate(patterns)
        ]
    )
    return rig, pose, geometry, images, manifest


def test_gray_decode_recovers_true_projector_pixel(half_rig_view):
    rig, pose, geometry, images, manifest = half_rig_view
    decoded = decode_gray(images, manifest)
    truth = np.asarray(geometry.projector_uv)
    # Board pixels two pixels inside its silhouette (defocus mixes a pixel with its neighbours, so at a
    # silhouette the truth is a mixture of two surfaces).
    lit = np.asarray(jnp.mean(geometry.lit_albedo, axis=-1)) > 0.0
    lit = cv2.erode(lit.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    valid = np.asarray(decoded.valid) & lit
    assert valid.sum() > 0.4 * lit.sum()  # the black squares fail the contrast test
    du = np.asarray(decoded.u)[valid] - truth[valid, 0]
    dv = np.asarray(decoded.v)[valid] - truth[valid, 1]
    # A Gray code names the projector pixel whose square contains the point: uniform error in ±½ px,
    # RMS 1/√12 ≈ 0.29 px; a few pixels on stripe edges blurred by defocus are one column off.
    print(
        f"Gray decode vs true projector pixel: rms u {np.sqrt(np.mean(du**2)):.3f} v {np.sqrt(np.mean(dv**2)):.3f} px, "
        f"{100 * np.mean((np.abs(du) > 1.5) | (np.abs(dv) > 1.5)):.2f}% beyond 1.5 px, {valid.sum()} pixels"
    )
    assert np.sqrt(np.mean(du**2)) < 0.4 and np.sqrt(np.mean(dv**2)) < 0.4
    assert np.mean((np.abs(du) > 1.5) | (np.abs(dv) > 1.5)) < 0.01
    # The shadow mask against the simulator's truth: pixels the projector cannot reach (lit albedo 0,
    # two pixels from any lit one) are shadow, and the board's white squares are not.
    shadow = np.asarray(decoded.shadow)
    reached = np.asarray(jnp.mean(geometry.lit_albedo, axis=-1)) > 0.0
    unreachable = cv2.erode((~reached).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    bright = lit & (np.asarray(jnp.mean(geometry.lit_albedo, axis=-1)) > 0.5)
    confidence = np.asarray(decoded.confidence)
    print(f"shadow on {100 * shadow[unreachable].mean():.1f}% of unreachable pixels, {100 * shadow[bright].mean():.2f}% "
          f"of white squares; median confidence {np.median(confidence[valid]):.2f}")  # fmt: skip
    assert shadow[unreachable].mean() > 0.99 and shadow[bright].mean() < 0.01
    assert np.all(confidence[shadow] == 0) and np.median(confidence[valid]) > 0.2  # the finest bit, defocused


def test_gray_decode_variants_of_the_manifest():
    images, manifest = gray_code_patterns(100, 37)
    u, v = np.meshgrid(np.arange(100), np.arange(37))
    exact = decode_gray(images, manifest)
    assert np.array_equal(np.asarray(exact.u), u) and np.array_equal(np.asarray(exact.v), v)
    # Positives only, against the white/black mid-level.
    keep = [i for i, e in enumerate(manifest.images) if not e.inverted]
    positives = type(manifest)(manifest.kind, 100, 37, [manifest.images[i] for i in keep])
    assert np.array_equal(np.asarray(decode_gray(images[keep], positives).u), u)
    # Lowest two bits missing: the centre of the 4-pixel stripe.
    keep = [i for i, e in enumerate(manifest.images) if e.bit is None or e.bit >= 2]
    coarse = type(manifest)(manifest.kind, 100, 37, [manifest.images[i] for i in keep])
    result = decode_gray(images[keep], coarse)
    assert np.all(np.abs(np.asarray(result.u) - u) <= 1.5)
    # A hole in the middle (bit 3 missing): the bits above it decode, to the centre of 16-px stripes
    # (the last one cut to columns 96-99).
    keep = [i for i, e in enumerate(manifest.images) if e.bit != 3]
    holey = type(manifest)(manifest.kind, 100, 37, [manifest.images[i] for i in keep])
    result = decode_gray(images[keep], holey)
    assert np.array_equal(np.asarray(result.u), np.minimum((u // 16) * 16 + 7.5, 97.5)) and np.all(
        np.asarray(result.valid)
    )
    # Without the most significant bit the code repeats across the projector.
    keep = [i for i, e in enumerate(manifest.images) if not (e.axis == "x" and e.bit == 6)]
    periodic = type(manifest)(manifest.kind, 100, 37, [manifest.images[i] for i in keep])
    with pytest.raises(ValueError, match="most significant"):
        decode_gray(images[keep], periodic)
