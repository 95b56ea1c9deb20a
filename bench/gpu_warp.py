"""GPU check for the forward warp (issue 6: ≤ 1 ms per frame on a GPU). Run on a machine with a GPU:

    .venv/bin/python -m bench.gpu_warp            # prints one line per case; JSON to $OUT/gpu_warp.json if set

Everything stays on the device: :func:`diffprocam.render.forward_warp_lookup`, the dual-cell →
image interleave (done by numpy on CPU, where XLA is slow at it) and the bilinear colour lookup
(``cv2.remap`` on CPU). Frames as in ``bench_warp``; median of 50 calls after 3 warm-ups, each call
synchronised with ``block_until_ready``.
"""

import json
import os
import pathlib
import statistics
import time

import jax
import jax.numpy as jnp

from bench.bench_warp import rig_and_frame
from diffprocam.render import Warper, forward_warp_lookup


def _device_warp(warper: Warper):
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


def main() -> int:
    results = []
    for camera_size, projector_size in (((512, 424), (1280, 800)), ((1920, 1080), (1920, 1080))):
        rig, depth, content = rig_and_frame(camera_size, projector_size)
        warper = Warper(rig)
        with jax.enable_x64(True):
            warp = _device_warp(warper)
            d, c = jax.device_put(depth), jax.device_put(content)
            for _ in range(3):
                warp(d, c).block_until_ready()
            times = []
            for _ in range(50):
                start = time.perf_counter()
                warp(d, c).block_until_ready()
                times.append((time.perf_counter() - start) * 1e3)
        row = {
            "case": f"{camera_size[0]}x{camera_size[1]} -> {projector_size[0]}x{projector_size[1]}",
            "device": str(jax.devices()[0]),
            "median_ms": statistics.median(times),
            "min_ms": min(times),
            "cell": warper.cell,
        }
        print(row, flush=True)
        results.append(row)
    if os.environ.get("OUT"):
        pathlib.Path(os.environ["OUT"], "gpu_warp.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
