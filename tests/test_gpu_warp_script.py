"""``bench/gpu_warp.py``, the GPU check of the warp, run on the CPU: its all-on-device pipeline must give
the warper's image, so that the timing it reports on a GPU is of the real warp."""

import jax
import numpy as np

from bench.bench_warp import rig_and_frame
from bench.gpu_warp import agreement, device_warp
from diffprocam.render import Warper


def test_device_pipeline_gives_the_warpers_image():
    rig, depth, content = rig_and_frame((128, 106), (320, 200))
    jax_warper, cpu_warper = Warper(rig, backend="jax"), Warper(rig, backend="cpu")
    with jax.enable_x64(True):
        image = np.asarray(device_warp(jax_warper)(jax.device_put(depth), jax.device_put(content)))
    reference = jax_warper(depth, content)
    assert image.shape == reference.shape and image.dtype == np.uint8
    lit = reference.any(axis=-1)
    assert 0.5 < lit.mean() < 1.0  # the frame has lit and dark parts (its occluders' shadows, the border)
    np.testing.assert_array_equal(image.any(axis=-1), lit)
    # The same lookup; the colour is bilinear in float here, in OpenCV's 1/32-pixel fixed point there.
    assert agreement(image, reference) >= 0.999
    assert agreement(image, cpu_warper(depth, content)) >= 0.97  # and the CPU rasteriser's, but for edges


def test_agreement_counts_pixels_within_three_levels():
    a = np.zeros((2, 2, 3), np.uint8)
    b = a.copy()
    b[0, 0, 1], b[1, 1, 2] = 3, 4
    assert agreement(a, b) == 0.75
