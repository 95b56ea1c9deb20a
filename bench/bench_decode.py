"""Structured-light decoding and corner location: a 1280×1024, 42-image Gray-code capture.

Method: the OpenCV ``GrayCodePattern(1024, 768)`` set (10 + 10 complementary bit pairs, white, black:
42 images, the layout of the bundled real data) seen by a 1280×1024 camera through a smooth
projective map with 2 grey levels of noise, as uint8 images in host memory. ``decode_gray``
(:func:`diffprocam.structured_light.decode_gray`) is timed from the host stack to the dense maps on the host,
after one warm-up (compile) call, median of 7; CPU, float32; also with ``robust=True`` and from
16-bit images (twice the bytes to move). The corner step times
:func:`diffprocam.fit.projector_corners` for a 9×7 board (63 local homographies with
RANSAC) on those maps. Baseline: a budget of 1 s for decoding a capture; the upstream Python script
of the real data (kamino410/procam-calibration) spends 5.1 s on 5 poses, mostly in its per-corner loop.
"""

import jax.numpy as jnp
import numpy as np

from diffprocam.fit._procam_corners import projector_corners  # noqa: E402
from diffprocam.structured_light import decode_gray, gray_code_patterns  # noqa: E402

from .timing import median_ms  # noqa: E402

CAMERA = (1280, 1024)
PROJECTOR = (1024, 768)


def synthetic_capture(seed: int = 0):
    """``(images (42, H, W) uint8, manifest, projector map (H, W, 2))`` of a tilted plane."""
    patterns, manifest = gray_code_patterns(*PROJECTOR)
    v, u = np.mgrid[0 : CAMERA[1], 0 : CAMERA[0]].astype(np.float64)
    w = 1.0 + 1e-4 * u - 5e-5 * v
    pu = (0.75 * u + 0.02 * v + 40.0) / w
    pv = (-0.01 * u + 0.7 * v + 30.0) / w
    inside = (pu >= 0) & (pu < PROJECTOR[0] - 0.5) & (pv >= 0) & (pv < PROJECTOR[1] - 0.5)
    iu = np.clip(np.round(pu), 0, PROJECTOR[0] - 1).astype(int)
    iv = np.clip(np.round(pv), 0, PROJECTOR[1] - 1).astype(int)
    rng = np.random.default_rng(seed)
    images = np.empty((len(patterns), CAMERA[1], CAMERA[0]), np.uint8)
    for k, pattern in enumerate(patterns):
        lit = np.where(inside, pattern[iv, iu], 0).astype(np.float64)
        images[k] = np.clip(20 + 0.7 * lit + rng.normal(0, 2.0, lit.shape), 0, 255).astype(np.uint8)
    return images, manifest, np.stack([pu, pv], axis=-1)


def run() -> list[dict]:
    images, manifest, _ = synthetic_capture()

    def decode(stack=images, **options):
        d = decode_gray(jnp.asarray(stack), manifest, **options)
        return np.asarray(d.u), np.asarray(d.v), np.asarray(d.valid)

    decode_ms = median_ms(decode)
    robust_ms = median_ms(lambda: decode(robust=True))
    deep = images.astype(np.uint16) * 257
    deep_ms = median_ms(lambda: decode(deep))
    u, v, valid = decode()
    proj_map = np.stack([u, v], axis=-1).astype(np.float64)
    gu, gv = np.meshgrid(np.linspace(200, 1000, 9), np.linspace(200, 800, 7))
    corners = np.stack([gu.ravel(), gv.ravel()], axis=-1) + 0.3
    corner_ms = median_ms(lambda: projector_corners(corners, proj_map, valid))
    return [
        {"case": "decode_gray 1280x1024, 42 images (20 complementary bit pairs)", "median_ms": decode_ms,
         "baseline": "budget: 1 s", "baseline_ms": 1000.0, "note": f"{100 * valid.mean():.0f}% pixels decoded"},
        {"case": "decode_gray robust=True (direct/global separation, Moreno-Taubin rule), same capture",
         "median_ms": robust_ms, "baseline": "budget: 1 s", "baseline_ms": 1000.0, "note": ""},
        {"case": "decode_gray, same capture as 16-bit images", "median_ms": deep_ms,
         "baseline": "budget: 1 s", "baseline_ms": 1000.0, "note": "uint16 in host memory"},
        {"case": "projector_corners 63 corners, 25x25 windows, RANSAC", "median_ms": corner_ms,
         "baseline": "upstream procam-calibration, per pose incl. decode", "baseline_ms": 5100.0 / 5,
         "note": "per pose"},
    ]  # fmt: skip


if __name__ == "__main__":
    for row in run():
        print(row)
