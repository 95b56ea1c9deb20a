"""Softmax splatting: the z-test it softens, and its gradients against central finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffprocam.models import Camera, ProcamRig, Projector, RigidTransform
from diffprocam.render import soft_forward_warp

CAMERA, PROJECTOR = (40, 30), (64, 48)


def _rig(p):
    camera = Camera(
        p["cfx"], p["cfx"] * 1.01, p["ccx"], 14.7, *CAMERA, dist=jnp.stack([p["ck1"], -0.05, 0.001, 0.0, 0.0])
    )
    projector = Projector(
        p["pfx"], p["pfx"], 31.2, p["pcy"], *PROJECTOR, dist=jnp.stack([p["pk1"], 0.0, 0.0, 0.0, 0.0])
    )
    base = RigidTransform.from_rvec_tvec(jnp.array([0.02, -0.08, 0.01]), jnp.array([-0.12, -0.05, 0.01]))
    return ProcamRig(camera, projector, RigidTransform.exp(p["xi"]) @ base)


PARAMS = {
    "cfx": jnp.asarray(38.0), "ccx": jnp.asarray(19.3), "ck1": jnp.asarray(0.05),
    "pfx": jnp.asarray(70.0), "pcy": jnp.asarray(47.5), "pk1": jnp.asarray(0.02), "xi": jnp.zeros(6),
}  # fmt: skip


def _scene():
    u, v = np.meshgrid(np.arange(CAMERA[0]), np.arange(CAMERA[1]))
    depth = 1.0 + 0.004 * u + 0.15 * np.exp(-((u - 22) ** 2 + (v - 15) ** 2) / 30.0)
    colour = np.stack([np.sin(u / 5.0), np.cos(v / 4.0), (u * v) / 1200.0], -1)
    return jnp.asarray(depth), jnp.asarray(colour)


@jax.jit
def _loss(params, depth, colour, probe):
    image, _ = soft_forward_warp(_rig(params), depth, colour, tau=0.02)
    return jnp.sum(image * probe)


def test_gradients_match_finite_differences():
    depth, colour = _scene()
    probe = jnp.asarray(np.random.default_rng(0).normal(size=(PROJECTOR[1], PROJECTOR[0], 3)))
    grads = jax.jit(jax.grad(_loss, argnums=(0, 1, 2)))(PARAMS, depth, colour, probe)
    # Bilinear splats have kinks where a point crosses a pixel line, and a pixel's colour jumps when a
    # point first reaches it: keep the step far below the points' motion between such events.
    h = 1e-8

    def central(f):
        return float(f(h) - f(-h)) / (2 * h)

    for name in ("cfx", "ccx", "ck1", "pfx", "pcy", "pk1"):
        fd = central(lambda e, name=name: _loss({**PARAMS, name: PARAMS[name] + e}, depth, colour, probe))
        assert float(grads[0][name]) == pytest.approx(fd, rel=1e-4, abs=1e-6), name
    for k in range(6):
        fd = central(lambda e, k=k: _loss({**PARAMS, "xi": PARAMS["xi"].at[k].add(e)}, depth, colour, probe))
        assert float(grads[0]["xi"][k]) == pytest.approx(fd, rel=1e-4, abs=1e-6), f"pose twist {k}"
    for v, u in ((15, 22), (7, 30), (20, 10)):
        fd = central(lambda e, v=v, u=u: _loss(PARAMS, depth.at[v, u].add(e), colour, probe))
        assert float(grads[1][v, u]) == pytest.approx(fd, rel=1e-4, abs=1e-6), f"depth {v, u}"
        fd = central(lambda e, v=v, u=u: _loss(PARAMS, depth, colour.at[v, u, 1].add(e), probe))
        assert float(grads[2][v, u, 1]) == pytest.approx(fd, rel=1e-4, abs=1e-6), f"colour {v, u}"
    assert all(np.all(np.isfinite(np.asarray(g))) for g in jax.tree_util.tree_leaves(grads))


def test_nearest_surface_dominates_and_invalid_depth_is_ignored():
    rig = _rig(PARAMS)
    h, w = CAMERA[1], CAMERA[0]
    near_half = jnp.arange(w)[None, :] >= w // 2  # the projector sits to the right: near shifts left
    depth = jnp.where(near_half, 0.7, 1.0) * jnp.ones((h, 1))
    colour = jnp.where(near_half, 1.0, 0.0)[..., None] * jnp.ones((h, 1, 1))
    image, _ = soft_forward_warp(rig, depth, colour)
    near_weight = soft_forward_warp(rig, jnp.where(near_half, depth, jnp.nan), colour)[1]
    far_weight = soft_forward_warp(rig, jnp.where(near_half, jnp.nan, depth), colour)[1]
    both = (near_weight > 0.2) & (far_weight > 0.2)
    assert int(both.sum()) > 10  # the near half really overlaps the far half in the projector
    np.testing.assert_allclose(np.asarray(image[..., 0])[np.asarray(both)], 1.0, atol=1e-4)
    holes = depth.at[:, :10].set(jnp.nan).at[:5].set(0.0).at[-3:].set(jnp.inf)
    image, weight = soft_forward_warp(rig, holes, colour)
    grad = jax.grad(lambda d: jnp.sum(soft_forward_warp(rig, d, colour)[0]))(holes)
    assert np.all(np.isfinite(np.asarray(image))) and np.all(np.isfinite(np.asarray(grad)))
    assert np.all(np.asarray(grad)[:, :10] == 0)
