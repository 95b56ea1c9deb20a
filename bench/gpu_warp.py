"""GPU check for the forward warp (goal: ≤ 1 ms per frame on a GPU). Run on a machine with a GPU:

    .venv/bin/python -m bench.gpu_warp            # prints one line per case; JSON to $OUT/gpu_warp.json if set
    PYTHONPATH=. python3 -m bench.gpu_warp        # on a lent device machine, whose python3 has JAX for CUDA

Each case prints ``median_ms`` on the device against ``goal_ms``, the CPU warp's median in the same run
and the share of pixels within 3 levels of the CPU warp's image (the two rasterisers differ at edges).

Everything stays on the device: :func:`diffprocam.render.forward_warp_lookup`, the dual-cell →
image interleave (done by numpy on CPU, where XLA is slow at it) and the bilinear colour lookup
(``cv2.remap`` on CPU). Frames as in ``bench_warp``; median of 50 calls after 3 warm-ups, each call
synchronised with ``block_until_ready``. In the same run, the CPU warp (the numba rasteriser, on this
machine's cores) is timed the same way as the baseline, and the device's image is compared with it
(``tests/test_gpu_warp_script.py`` checks on the CPU that the device pipeline gives the warper's image).
"""

import json
import os
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from bench.bench_warp import rig_and_frame
from bench.timing import median_ms
from diffprocam.render import Warper, forward_warp_lookup

GOAL_MS = 1.0  # per frame on a GPU


def device_warp(warper: Warper):
    """A jitted ``warp(depth, content) -> projector image`` that runs wholly on JAX's default device: the
    warper's lookup (:func:`~diffprocam.render.forward_warp_lookup`) and a bilinear colour lookup."""
    W, H = warper.projector_size

    @jax.jit
    def warp(depth, content):
        u, v = forward_warp_lookup(
            warper.mapping,
            depth,
            warper.projector_size,
            warper.max_depth_jump,
            warper.cell,
            warper.steps,
            warper.orientation,
        )
        S, _, gh1, gw1 = u.shape
        start = S - S // 2

        def image(a):
            return jnp.transpose(a, (2, 0, 3, 1)).reshape(gh1 * S, gw1 * S)[
                start : start + H, start : start + W
            ]

        u, v = image(u), image(v)
        lit = u > -1e3
        hc, wc = content.shape[:2]
        scale_u, scale_v = wc / warper.camera_size[0], hc / warper.camera_size[1]
        x = jnp.clip((u + 0.5) * scale_u - 0.5, 0, wc - 1)
        y = jnp.clip((v + 0.5) * scale_v - 0.5, 0, hc - 1)
        x0 = jnp.minimum(jnp.floor(x), wc - 2).astype(jnp.int32)
        y0 = jnp.minimum(jnp.floor(y), hc - 2).astype(jnp.int32)
        fx, fy = (x - x0)[..., None], (y - y0)[..., None]
        img = content.astype(jnp.float32)
        top = img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx
        bottom = img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx
        colour = jnp.round(top * (1 - fy) + bottom * fy).astype(jnp.uint8)
        return jnp.where(lit[..., None], colour, jnp.uint8(0))

    return warp


def agreement(image: np.ndarray, reference: np.ndarray) -> float:
    """Fraction of pixels of two ``(H, W, 3)`` uint8 images whose channels all differ by at most 3 levels."""
    return float((np.abs(image.astype(np.int16) - reference).max(axis=-1) <= 3).mean())


def _case(camera_size, projector_size) -> dict:
    """One frame size: the device warp's time, the CPU warp's in the same run, and their agreement."""
    rig, depth, content = rig_and_frame(camera_size, projector_size)
    warper, cpu_warper = Warper(rig), Warper(rig, backend="cpu")
    with jax.enable_x64(True):
        warp = device_warp(warper)
        d, c = jax.device_put(depth), jax.device_put(content)
        device_ms = median_ms(lambda: warp(d, c).block_until_ready(), repeats=50, warmup=3)
        image = np.asarray(warp(d, c))
    cpu_ms = median_ms(lambda: cpu_warper(depth, content), repeats=50, warmup=3)
    return {
        "case": f"{camera_size[0]}x{camera_size[1]} -> {projector_size[0]}x{projector_size[1]}",
        "device": str(jax.devices()[0]),
        "median_ms": device_ms,
        "goal_ms": GOAL_MS,
        "met": device_ms <= GOAL_MS,
        "cpu_warp_median_ms": cpu_ms,
        "ratio_vs_cpu": cpu_ms / device_ms,
        "agreement_with_cpu": agreement(image, cpu_warper(depth, content)),
        "cell": warper.cell,
    }


def main() -> int:
    results = []
    for camera_size, projector_size in (((512, 424), (1280, 800)), ((1920, 1080), (1920, 1080))):
        row = _case(camera_size, projector_size)
        print(row, flush=True)
        results.append(row)
    if os.environ.get("OUT"):
        pathlib.Path(os.environ["OUT"], "gpu_warp.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
