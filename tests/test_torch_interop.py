"""Torch tensors into the models and the warp without copies (DLPack)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import jax.numpy as jnp  # noqa: E402

from diffprocam.models import Camera, as_jax_array, as_numpy_array, from_torch, to_torch  # noqa: E402
from diffprocam.perceive import ModelSegmenter  # noqa: E402


def test_from_torch_aliases_the_buffer():
    tensor = torch.arange(12, dtype=torch.float32).reshape(3, 4)
    array = from_torch(tensor)
    assert array.unsafe_buffer_pointer() == tensor.data_ptr()
    tensor[1, 2] = -7.0  # written through torch, read through JAX: the same memory
    assert float(np.asarray(array)[1, 2]) == -7.0
    assert as_jax_array(tensor).unsafe_buffer_pointer() == tensor.data_ptr()


def test_to_torch_aliases_the_buffer():
    array = jnp.linspace(0.0, 1.0, 8)
    tensor = to_torch(array)
    assert tensor.data_ptr() == array.unsafe_buffer_pointer()
    assert tensor.numpy() == pytest.approx(np.asarray(array))


def test_requires_grad_is_detached_and_numpy_aliases():
    tensor = torch.ones(4, 5, requires_grad=True)
    assert from_torch(tensor).unsafe_buffer_pointer() == tensor.data_ptr()
    image = torch.zeros(6, 7, 3, dtype=torch.uint8)
    view = as_numpy_array(image)
    image[2, 3, 1] = 200
    assert view[2, 3, 1] == 200 and view.ctypes.data == image.data_ptr()


def test_camera_projects_torch_points_like_numpy():
    camera = Camera(500.0, 510.0, 320.0, 240.0, 640, 480, dist=[0.1, -0.05, 0.001, 0.0, 0.0])
    points = torch.tensor([[0.1, -0.2, 1.5], [0.0, 0.0, 2.0]], dtype=torch.float64)
    assert np.asarray(camera.project(as_jax_array(points))) == pytest.approx(
        np.asarray(camera.project(jnp.asarray(points.numpy()))), abs=1e-12
    )


def test_model_segmenter_takes_torch_masks():
    def model(rgb):
        masks = torch.zeros(2, 1, *rgb.shape[:2])
        masks[0, 0, 10:20, 10:30] = 0.9
        masks[1, 0, 40:50, 5:15] = 0.7
        return masks

    rgb = np.zeros((60, 80, 3), np.uint8)
    saliency = np.zeros((60, 80))
    saliency[40:50, 5:15] = 1.0
    regions = ModelSegmenter(model)(rgb, saliency)
    assert [int(mask.sum()) for mask, _ in regions] == [100, 200]  # the salient one first
    with pytest.raises(ValueError, match="segmentation model"):
        ModelSegmenter(lambda rgb: torch.zeros(2, 5, 5))(rgb)


def test_warper_takes_torch_depth_and_image():
    from warp_scenes import content_image, make_rig, make_scene, render_depth

    from diffprocam.render import Warper

    rig = make_rig(camera_size=(128, 106), projector_size=(160, 100))
    depth = render_depth(rig, make_scene())
    image = content_image(128, 106)
    warper = Warper(rig)
    expected = warper(depth, image)
    got = warper(torch.from_numpy(depth.copy()), torch.from_numpy(image.copy()))
    assert np.array_equal(got, expected)
