"""Gradients of rendered images with respect to rig and pose parameters vs finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from diffprocam.models import Camera, ProcamRig, RigidTransform
from diffprocam.sim import (
    Chessboard,
    ImagingModel,
    camera_rays,
    default_procam_rig,
    sample_board_poses,
    shade,
    trace_procam_geometry,
)


def test_image_gradients_match_finite_differences():
    """Noiseless float64 renders with a soft-edged board: d(image)/d(rig and pose) vs central differences."""
    rig = default_procam_rig(scale=0.08)
    pose = sample_board_poses(default_procam_rig(), Chessboard(RigidTransform.identity()), 1, seed=0)[0]
    model = ImagingModel(supersample=1, camera_blur_px=0.0)
    v, u = np.mgrid[0 : rig.projector.height, 0 : rig.projector.width]
    pattern = jnp.asarray(127 + 100 * np.sin(u / 3.0) * np.cos(v / 4.0))
    weights = jax.random.normal(jax.random.key(0), (rig.camera.height, rig.camera.width), jnp.float64)

    def loss(params):
        fx, t_pc, t_cb = params
        camera = Camera(
            fx,
            rig.camera.fy,
            rig.camera.cx,
            rig.camera.cy,
            rig.camera.width,
            rig.camera.height,
            dist=rig.camera.dist,
        )
        r = ProcamRig(camera, rig.projector, RigidTransform(rig.T_projector_camera.R, t_pc))
        board = Chessboard(RigidTransform(pose.R, t_cb), edge_width=0.004)
        rays = camera_rays(camera, 1, dtype=jnp.float64)
        image = shade(trace_procam_geometry((board,), r, rays, model), pattern, model)
        return jnp.sum(weights * image)

    params = (rig.camera.fx, rig.T_projector_camera.t, pose.t)
    flat, unravel = ravel_pytree(params)
    flat_loss = jax.jit(lambda x: loss(unravel(x)))
    g = np.asarray(jax.jit(jax.grad(flat_loss))(flat))
    steps = np.array([1e-3, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6])
    for i, h in enumerate(steps):
        e = jnp.zeros_like(flat).at[i].set(h)
        fd = float(flat_loss(flat + e) - flat_loss(flat - e)) / (2 * h)
        assert np.isfinite(g[i]) and abs(g[i] - fd) <= 1e-3 * abs(fd) + 1e-6 * np.max(np.abs(g)), (
            i,
            g[i],
            fd,
        )
