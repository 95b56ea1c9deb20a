"""Itti–Koch saliency with the disparity channel and information weights: closed forms and synthetic images."""

import cv2
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.perceive import (
    ModelSegmenter,
    information_weight,
    itti_koch_saliency,
    itti_normalise,
    salient_candidates,
)


def test_information_weight_closed_form():
    m = np.zeros((10, 10))
    m[2:4, 2:4] = 1.0  # 4 pixels at 1
    m[6, 6] = 0.3  # one below τ
    assert information_weight(m, tau=0.5) == pytest.approx(-np.log(4.0 / 100.0))
    assert information_weight(np.ones((5, 5)), tau=0.5) == 0.0  # p = 1: no information
    assert information_weight(np.zeros((5, 5))) == 0.0


def test_itti_normalise_promotes_a_single_peak():
    one = np.zeros((40, 40), np.float32)
    one[20, 20] = 1.0
    many = one.copy()
    for k in range(5, 40, 8):
        many[k, 5] = 1.0
    assert itti_normalise(one).max() == pytest.approx(1.0)
    assert itti_normalise(many).max() < 0.05  # equal peaks everywhere: suppressed, (1 − m̄)² ≈ 0
    assert not itti_normalise(np.full((8, 8), 3.0)).any()


def test_uniform_image_has_no_saliency_and_no_candidates():
    image = np.full((120, 160, 3), 128, np.uint8)
    maps = itti_koch_saliency(image)
    assert not maps.saliency.any()
    assert salient_candidates(image, maps.saliency) == []


def test_a_red_disc_on_grey_is_found():
    rng = np.random.default_rng(0)
    image = np.clip(rng.normal(110, 3, (240, 320, 3)), 0, 255).astype(np.uint8)
    cv2.circle(image, (210, 90), 16, (220, 30, 25), -1)
    maps = itti_koch_saliency(image)
    v, u = np.unravel_index(np.argmax(maps.saliency), maps.saliency.shape)
    assert np.hypot(u - 210, v - 90) < 16
    assert maps.weights["colour"] > 0
    candidates = salient_candidates(image, maps.saliency)
    assert len(candidates) == 1
    assert candidates[0].centroid == pytest.approx([210.0, 90.0], abs=1.0)
    assert candidates[0].area == pytest.approx(np.pi * 16**2, rel=0.15)


def test_disparity_channel_separates_alike_colours():
    """Two grey boxes on a grey table differ only in depth: the disparity channel finds the near one."""
    image = np.full((240, 320, 3), 120, np.uint8)
    disparity = np.zeros((240, 320))
    disparity[100:140, 60:100] = 8.0
    without = itti_koch_saliency(image)
    with_depth = itti_koch_saliency(image, disparity)
    assert not without.saliency.any()
    v, u = np.unravel_index(np.argmax(with_depth.saliency), with_depth.saliency.shape)
    assert 100 <= v < 140 and 60 <= u < 100
    with pytest.raises(ValueError, match="disparity"):
        itti_koch_saliency(image, disparity[:100])
    with pytest.raises(ValueError, match="RGB"):
        itti_koch_saliency(image[..., 0])


@pytest.mark.parametrize("as_array", [np.asarray, jnp.asarray], ids=["numpy", "jax"])
def test_segmentation_model_returning_numpy_or_jax_masks(as_array):
    """A plug-in model may return numpy or JAX masks, booleans or probabilities, with or without the
    channel axis; the regions come back as masks of the image, most salient first."""
    rgb = np.zeros((30, 40, 3), np.uint8)
    probabilities = np.zeros((2, 1, 30, 40), np.float32)
    probabilities[0, 0, 2:6, 3:13] = 0.8  # 40 px
    probabilities[1, 0, 20:28, 20:30] = 0.9  # 80 px
    saliency = np.zeros((30, 40))
    saliency[2:6, 3:13] = 1.0
    regions = ModelSegmenter(lambda image: as_array(probabilities))(rgb, saliency)
    assert [int(m.sum()) for m, _ in regions] == [40, 80]
    regions = ModelSegmenter(lambda image: as_array(probabilities[:, 0] > 0.5))(rgb)
    assert sorted(int(m.sum()) for m, _ in regions) == [40, 80]
