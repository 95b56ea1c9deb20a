"""Hard forward warp: depth image + camera-space content → projector image (Kinect report §4.4).

The depth image is a triangle mesh: each 2×2 block of depth pixels is a quad, split along its
``(u+1, v)–(u, v+1)`` diagonal into two triangles whose vertices are taken to the projector (camera
model with distortion, ``T_projector_camera``, projector model with distortion — or a direct matrix).
A projector pixel is lit by the front-most triangle that covers it, with the camera coordinate found by
barycentric interpolation, and the colour is the content sampled bilinearly there. Quads with a vertex
without depth, with a relative depth jump above ``max_depth_jump`` (they span an occlusion: the
report's geometry shader drops them) or seen from behind by the projector (their projector-space
orientation is flipped: the projector cannot light the side the camera sees) are dropped, so nothing
is lit where the camera cannot see; each depth pixel still stands for the surface within half a pixel
of its centre, so surfaces reach halfway across a dropped quad.

Two rasterisers do this job. On the CPU, :func:`~diffprocam.render.rasterize_depth_mesh` (compiled
with numba) rasterises the triangles into a z-buffer: XLA's CPU backend runs scatters serially, far
too slowly for a frame budget. On an accelerator, :func:`forward_warp_lookup` does it in JAX, as
described next.

*The JAX rasteriser.* Visibility is resolved on a coarse grid of ``cell × cell`` projector
pixels (``cell`` ≈ the projected size of a depth pixel) with one scatter-min of packed
``(depth bits << 32) | quad`` keys, one per quad at its centre — a deterministic z-buffer. From the
front-most quad of each cell, the cell centre *walks the mesh in camera space*: it inverts the affine
map of the current quad's triangles (exact for a triangle) and, if not inside, moves to the quad the
inverse points to; on a continuous surface it lands in the covering triangle in a step or two, across
an occlusion it steps over the dropped quads onto the surface behind or ends in one (dark). Each
projector pixel then extrapolates the affine models of the four cell centres around it (a broadcast),
keeps those whose camera point has a depth measurement at a consistent depth within half a pixel
and takes the nearest to the projector: a per-pixel z-test.

The colour lookup is ``cv2.remap`` on the CPU. Content with another resolution than the depth image
(a 1920×1080 colour image registered to 512×424 depth) is assumed to cover the same field of view as
the depth camera: camera pixel ``u`` maps to content pixel ``(u + 0.5)·W/w − 0.5`` (pixel centres,
DESIGN §1).
"""

import functools
from typing import NamedTuple

import cv2
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..models import Camera, DirectMatrix, ProcamRig, Projector, RigidTransform, as_numpy_array
from ._mesh_raster import rasterize_depth_mesh

_XLA_ALIGNMENT = 64  # bytes: XLA on CPU reads numpy arrays aligned to this in place
_INSIDE_EPS = 1e-4  # barycentric slack: neighbouring triangles share edges, so no pixel falls between


class RigMapping(eqx.Module):
    """Camera pixel + z-depth → projector pixel + projector depth through a calibrated rig.

    **Fields:** ``rays_x``, ``rays_y``: undistorted normalised camera coordinates of every depth pixel,
    ``(h, w)`` each (undistortion is iterative, so it is done once here, not per frame); ``projector``;
    ``T_projector_camera``.

    Calling it with a depth image gives the projector ``u``, ``v`` and depth, ``(h, w)`` each: planes, not
    ``(..., 2)`` arrays, because XLA's CPU loops are slow on a short minor axis.
    """

    rays_x: Float[Array, "h w"]
    rays_y: Float[Array, "h w"]
    projector: Projector
    T_projector_camera: RigidTransform

    def __call__(self, depth: Float[Array, "h w"]):
        R, t = self.T_projector_camera.R, self.T_projector_camera.t
        x, y = self.rays_x * depth, self.rays_y * depth
        xp, yp, zp = (R[i, 0] * x + R[i, 1] * y + R[i, 2] * depth + t[i] for i in range(3))
        # One reciprocal, not two divisions: XLA keeps divisions out of shared fusions, so two quotients
        # would be three loops over the image, each re-reading it; one reciprocal and two products are one.
        inverse_z = 1.0 / zp
        uv = self.projector.pixel_from_normalized(jnp.stack([xp * inverse_z, yp * inverse_z], axis=-1))
        return uv[..., 0], uv[..., 1], zp


class DirectMapping(eqx.Module):
    """Camera pixel + z-depth → projector pixel + projector depth (up to scale) through a direct matrix.

    **Fields:** ``pixels_u``, ``pixels_v``: the column and row of every depth pixel, ``(h, w)`` each (planes,
    as in :class:`RigMapping`); ``matrix``: a :class:`~diffprocam.models.DirectMatrix`; ``output_scale``:
    ``(sx, sy)`` from the matrix's projector size to the output size (1 unless ``projector_size`` differs
    from the file's).
    """

    pixels_u: Float[Array, "h w"]
    pixels_v: Float[Array, "h w"]
    matrix: DirectMatrix
    output_scale: Float[Array, " 2"]

    def __call__(self, depth: Float[Array, "h w"]):
        pixels = jnp.stack([self.pixels_u, self.pixels_v], axis=-1)
        uv = self.matrix(pixels, depth)
        z = self.matrix.projector_depth(pixels, depth)  # the same M q: XLA computes it once
        u = (uv[..., 0] + 0.5) * self.output_scale[0] - 0.5
        return u, (uv[..., 1] + 0.5) * self.output_scale[1] - 0.5, z


class DepthSizeError(ValueError):
    """Depth images whose size is not the calibrated camera's.

    A depth image of another size is usually another camera's (a Kinect's 512×424 depth warped with the
    rig's 1280×960 colour camera): its intrinsics rescaled would give a plausible, wrong projector image.
    A depth camera of the same lens at another resolution (binned, or downscaled on purpose) is warped
    only when asked for (``resize_depth=True``), and only at the calibrated aspect ratio.

    **Attributes:** ``depth_size``, ``camera_size``: ``(w, h)`` of the depth images and of the calibrated
    camera; ``same_aspect``: whether rescaling could be asked for (the sizes are one scale of each other
    to within half a pixel of rounding).
    """

    def __init__(self, depth_size, camera_size, resize_option: str = "resize_depth=True"):
        self.depth_size, self.camera_size = tuple(depth_size), tuple(camera_size)
        self.same_aspect = _same_aspect(self.depth_size, self.camera_size)
        (w, h), (cw, ch) = self.depth_size, self.camera_size
        if self.same_aspect:
            advice = (
                f"for the same lens at another resolution, pass {resize_option} to rescale the intrinsics"
            )
        else:
            advice = "another aspect ratio is another camera: calibrate the rig with the depth camera itself"
        super().__init__(f"depth images are {w}x{h} but the calibrated camera is {cw}x{ch}; {advice}")


def _same_aspect(size: tuple[int, int], native: tuple[int, int]) -> bool:
    """Whether ``size`` is ``native`` scaled by one factor ``s`` and rounded: ``|s·W − w| ≤ ½`` and ``|s·H − h| ≤ ½``
    for some ``s`` (the two intervals of ``s`` overlap)."""
    (w, h), (W, H) = size, native
    return max((w - 0.5) / W, (h - 0.5) / H) <= min((w + 0.5) / W, (h + 0.5) / H)


def _rescaled(device: Camera, size: tuple[int, int], cls):
    """The same lens at another image size (pixel-centre convention: edges map to edges)."""
    sx, sy = size[0] / device.width, size[1] / device.height
    return cls(
        device.fx * sx, device.fy * sy, (device.cx + 0.5) * sx - 0.5, (device.cy + 0.5) * sy - 0.5,
        size[0], size[1], dist=device.dist, skew=device.skew * sx, dtype=jnp.float32,
    )  # fmt: skip


@eqx.filter_jit
def _normalized_grid(camera: Camera) -> Float[Array, "h w 2"]:
    """Undistorted normalised coordinates of every pixel centre, compiled once per camera size (eagerly,
    the iterative undistortion would be traced and compiled again for every new warper)."""
    return camera.normalized_from_pixel(camera.pixel_grid())


def camera_to_projector_mapping(
    calibration, camera_size=None, projector_size=None, resize_depth: bool = False
):
    """The per-frame mapping of a calibration, in float32, and the projector size it renders.

    **Arguments:** ``calibration``: a ``diffprocam.io.Calibration`` with a projector, a
    :class:`~diffprocam.models.ProcamRig`, a ``diffprocam.io.DirectCalibration`` (anything with ``M``,
    ``projector_width``, ``projector_height`` and optional ``distortion``) or a
    :class:`~diffprocam.models.DirectMatrix`; ``camera_size``: ``(w, h)`` of
    the depth images (default: the calibrated camera's; required for a direct matrix); ``projector_size``:
    ``(W, H)`` of the output (default: the calibrated projector's; another size rescales the projector's
    intrinsics); ``resize_depth``: let a ``camera_size`` other than the calibrated camera's rescale the
    camera's intrinsics (the same lens at another resolution; the aspect ratio must be the same).

    **Returns:** ``(mapping, (W, H))`` with ``mapping(depth) -> (projector_u, projector_v, projector_z)``,
    ``(h, w)`` each.

    **Raises:** :class:`DepthSizeError` for a ``camera_size`` that is not the calibrated camera's, unless
    ``resize_depth`` and of the same aspect ratio.
    """
    if hasattr(calibration, "M"):
        if camera_size is None:
            raise ValueError(
                "camera_size=(w, h): required with a direct matrix, which does not know the depth image size"
            )
        if isinstance(calibration, DirectMatrix):  # the model itself, e.g. a fit's
            native, distortion = (calibration.width, calibration.height), calibration.distortion_dict()
        else:
            native = (int(calibration.projector_width), int(calibration.projector_height))
            distortion = getattr(calibration, "distortion", None)
        out = tuple(int(s) for s in (projector_size or native))
        matrix = DirectMatrix.from_distortion_dict(
            np.asarray(calibration.M), *native, distortion, dtype=jnp.float32
        )
        w, h = (int(s) for s in camera_size)
        u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        scale = jnp.asarray([out[0] / native[0], out[1] / native[1]], dtype=jnp.float32)
        return DirectMapping(jnp.asarray(u), jnp.asarray(v), matrix, scale), out
    rig = calibration.rig if hasattr(calibration, "rig") else calibration
    if not hasattr(rig, "T_projector_camera"):
        raise ValueError(
            f"calibration: expected a camera+projector Calibration, a ProcamRig or a DirectCalibration, "
            f"got {type(calibration).__name__}"
        )
    camera = rig.camera
    camera_size = tuple(int(s) for s in (camera_size or camera.size))
    if camera_size != camera.size:
        if not resize_depth or not _same_aspect(camera_size, camera.size):
            raise DepthSizeError(camera_size, camera.size)
        camera = _rescaled(camera, camera_size, Camera)
    out = tuple(int(s) for s in (projector_size or rig.projector.size))
    projector = _rescaled(rig.projector, out, Projector)  # also casts to float32
    rays_xy = _normalized_grid(camera)
    T = RigidTransform(
        jnp.asarray(rig.T_projector_camera.R, jnp.float32), jnp.asarray(rig.T_projector_camera.t, jnp.float32)
    )
    rays_xy = jnp.asarray(rays_xy, jnp.float32)
    return RigMapping(rays_xy[..., 0], rays_xy[..., 1], projector, T), out


def _quad_mesh(mapping, depth, max_depth_jump, orientation):
    """The depth mesh in projector space, per quad ``q = v·(w−1) + u``.

    **Returns:** ``record``: 18 arrays ``(N,)``: for the lower triangle ``(a, b, c)`` the inverse of its affine map
    (4), ``p_a`` (2), for the upper triangle ``(d, c, b)`` the same (4 + 2), then projector depths
    ``z_a, z_b − z_a, z_c − z_a, z_d, z_c − z_d, z_b − z_d``; ``quad_depth (N,)``: projector depth at
    the quad centre, ``inf`` for a dropped quad; ``centre``: ``(u, v)`` of the quad centres, ``(N,)`` each;
    ``pixel_depth (h·w,)``: projector depth of each depth pixel, ``inf`` where it has none.
    """
    h, w = depth.shape
    ok_depth = jnp.isfinite(depth) & (depth > 0)
    depth = jnp.where(ok_depth, depth, 1.0)
    # Materialised once: XLA would otherwise fuse (recompute) the mapping into each of the outputs.
    pu, pv, zp = jax.lax.optimization_barrier(mapping(depth))
    ok = ok_depth & (zp > 0) & jnp.isfinite(pu) & jnp.isfinite(pv)

    def corners(a):
        return a[:-1, :-1], a[:-1, 1:], a[1:, :-1], a[1:, 1:]

    (ua, ub, uc, ud), (va, vb, vc, vd) = corners(pu), corners(pv)
    za, zb, zc, zd = depth[:-1, :-1], depth[:-1, 1:], depth[1:, :-1], depth[1:, 1:]
    z_lo = jnp.minimum(jnp.minimum(za, zb), jnp.minimum(zc, zd))
    z_hi = jnp.maximum(jnp.maximum(za, zb), jnp.maximum(zc, zd))
    ok_quad = ok[:-1, :-1] & ok[:-1, 1:] & ok[1:, :-1] & ok[1:, 1:] & (z_hi <= z_lo * (1 + max_depth_jump))

    def inverse(e1u, e1v, e2u, e2v):
        # p = origin + f1·e1 + f2·e2  ⇒  f = A⁻¹ (p − origin), A = [e1 e2].
        det = e1u * e2v - e2u * e1v
        r = 1.0 / jnp.where(det == 0, jnp.inf, det)
        return [e2v * r, -e2u * r, -e1v * r, e1u * r], det * orientation

    inv1, det1 = inverse(ub - ua, vb - va, uc - ua, vc - va)  # f = (Δu, Δv) from a
    inv2, det2 = inverse(uc - ud, vc - vd, ub - ud, vb - vd)  # g = (−Δu, −Δv) from d
    # A flipped triangle is seen from behind by the projector: it cannot light the side the camera sees.
    ok_quad = ok_quad & (det1 > 0) & (det2 > 0)
    qa, qb, qc, qd = zp[:-1, :-1], zp[:-1, 1:], zp[1:, :-1], zp[1:, 1:]
    columns = [
        *inv1,
        ua,
        va,
        *inv2,
        ud,
        vd,
        qa,
        qb - qa,
        qc - qa,
        qd,
        qc - qd,
        qb - qd,
    ]
    record = tuple(c.reshape(-1) for c in columns)  # separate arrays: XLA's CPU concatenate is slow
    quad_depth = jnp.where(ok_quad, 0.25 * (qa + qb + qc + qd), jnp.inf).reshape(-1)
    pixel_depth = jnp.where(ok, zp, jnp.inf).reshape(-1)
    centre_u, centre_v = 0.25 * (ua + ub + uc + ud), 0.25 * (va + vb + vc + vd)
    return record, quad_depth, (centre_u.reshape(-1), centre_v.reshape(-1)), pixel_depth


def _seed_grid(centre, quad_depth, grid_shape, cell):
    """Front-most quad per coarse cell: one scatter-min of ``(z bits << 32) | quad`` (x64 keys)."""
    gh, gw = grid_shape
    if not jax.config.jax_enable_x64:
        raise ValueError(
            "forward_warp_lookup: needs 64-bit z-buffer keys; call it under jax.enable_x64(True)"
        )
    cx = jnp.floor((centre[0] + 0.5) / cell).astype(jnp.int32)
    cy = jnp.floor((centre[1] + 0.5) / cell).astype(jnp.int32)
    inside = jnp.isfinite(quad_depth) & (cx >= 0) & (cx < gw) & (cy >= 0) & (cy < gh)
    flat = jnp.where(inside, cy * gw + cx, gh * gw)  # out of range: dropped by the scatter
    # Positive float32 values compare like their bit patterns read as integers.
    z = jnp.where(inside, quad_depth, 1.0).astype(jnp.float32)
    z_bits = jax.lax.bitcast_convert_type(z, jnp.int32).astype(jnp.int64)
    key = (z_bits << 32) | jnp.arange(z.shape[0], dtype=jnp.int64)
    empty = jnp.iinfo(jnp.int64).max
    best = jnp.full(gh * gw, empty, jnp.int64).at[flat].min(key, mode="drop")
    seed = jnp.where(best == empty, -1, best & 0xFFFFFFFF).astype(jnp.int32).reshape(gh, gw)
    # An empty cell (a surface edge cut by the cell) borrows a neighbour's quad; the walk corrects it.
    for axis, shift in ((1, 1), (1, -1), (0, 1), (0, -1)):
        seed = jnp.where(seed < 0, jnp.roll(seed, shift, axis=axis), seed)
    return seed


def _walk(record, quad_depth, q, x, y, camera_size, steps):
    """Walk the mesh from quad ``q`` to the triangle covering projector point ``(x, y)``.

    **Returns:** ``found`` and, where found, the local affine model of the covering triangle at the
    point: camera ``(u, v)``, ``∂(u, v)/∂(x, y)`` (4), projector depth and its gradient (2).
    """
    w, h = camera_size
    alive = q >= 0
    q = jnp.maximum(q, 0)
    found = jnp.zeros(q.shape, bool)
    out = [jnp.zeros(q.shape, jnp.float32) for _ in range(9)]
    for _ in range(steps):
        i0, i1, i2, i3, ax, ay, j0, j1, j2, j3, dx_, dy_, za, dzb, dzc, zd, dzc2, dzb2 = (
            r[q] for r in record
        )
        valid = jnp.isfinite(quad_depth[q])
        qu = (q % (w - 1)).astype(jnp.float32)
        qv = (q // (w - 1)).astype(jnp.float32)
        ex, ey = x - ax, y - ay
        fu, fv = i0 * ex + i1 * ey, i2 * ex + i3 * ey
        ex, ey = x - dx_, y - dy_
        gu, gv = j0 * ex + j1 * ey, j2 * ex + j3 * ey
        in1 = (fu >= -_INSIDE_EPS) & (fv >= -_INSIDE_EPS) & (fu + fv <= 1 + _INSIDE_EPS)
        in2 = (gu >= -_INSIDE_EPS) & (gv >= -_INSIDE_EPS) & (gu + gv <= 1 + _INSIDE_EPS)
        use1 = jnp.where(in1 | in2, in1, fu + fv < 1)
        du = jnp.where(use1, fu, 1 - gu)
        dv = jnp.where(use1, fv, 1 - gv)
        du = jnp.where(jnp.isfinite(du), du, 0.5)
        dv = jnp.where(jnp.isfinite(dv), dv, 0.5)
        model1 = (i0, i1, i2, i3, za + fu * dzb + fv * dzc, dzb * i0 + dzc * i2, dzb * i1 + dzc * i3)
        model2 = (
            -j0,
            -j1,
            -j2,
            -j3,
            zd + gu * dzc2 + gv * dzb2,
            dzc2 * j0 + dzb2 * j2,
            dzc2 * j1 + dzb2 * j3,
        )
        values = (qu + du, qv + dv) + tuple(
            jnp.where(use1, a, b) for a, b in zip(model1, model2, strict=True)
        )
        new = ~found & alive & valid & (in1 | in2)
        out = [jnp.where(new, v, o) for v, o in zip(values, out, strict=True)]
        found = found | new
        # Not inside: step to the quad the current triangle's inverse points to.
        nu = jnp.clip(jnp.floor(qu + du), 0, w - 2).astype(jnp.int32)
        nv = jnp.clip(jnp.floor(qv + dv), 0, h - 2).astype(jnp.int32)
        q = jnp.where(found, q, nv * (w - 1) + nu)
        q, found, out = jax.lax.optimization_barrier((q, found, out))  # one step at a time, not re-fused
    return found, out


def _per_pixel(found, model, pixel_depth, projector_size, camera_size, cell, max_depth_jump):
    """Each projector pixel from the affine models of the 2×2 cells whose centres surround it.

    The pixels between four neighbouring cell centres form a *dual cell*; each of the four models is
    extrapolated to them (a broadcast, no gather). A candidate is accepted where the depth pixel nearest
    to its camera point has a measurement at a consistent depth (one gather): each depth pixel stands
    for the surface within half a pixel of its centre, so surfaces reach halfway into the dropped quads
    at an occlusion, and a model never reaches across one onto another surface. Among accepted
    candidates the nearest to the projector wins (the per-pixel z-test).
    """
    W, H = projector_size
    w, h = camera_size
    gh, gw = found.shape
    S = cell
    k = jnp.arange(S, dtype=jnp.float32) + (S // 2 - (S - 1) / 2)  # pixel minus the lower cell centre
    fields = [jnp.pad(f, 1, constant_values=0.0) for f in [found.astype(jnp.float32), *model]]
    best_z = best_u = best_v = None
    for top in (True, False):
        for left in (True, False):
            rows = slice(0, gh + 1) if top else slice(1, gh + 2)
            cols = slice(0, gw + 1) if left else slice(1, gw + 2)
            # Layout (S, S, gh + 1, gw + 1): the long axis last, so XLA vectorises along it.
            ok, cu, cv, j00, j01, j10, j11, z0, gzx, gzy = (f[None, None, rows, cols] for f in fields)
            dy = (k if top else k - S)[:, None, None, None]
            dx = (k if left else k - S)[None, :, None, None]
            u = cu + j00 * dx + j01 * dy
            v = cv + j10 * dx + j11 * dy
            z = z0 + gzx * dx + gzy * dy
            inside = (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
            iu = jnp.clip(jnp.round(u), 0, w - 1).astype(jnp.int32)
            iv = jnp.clip(jnp.round(v), 0, h - 1).astype(jnp.int32)
            zq = pixel_depth[iv * w + iu]
            accept = (ok > 0) & inside & jnp.isfinite(zq) & (jnp.abs(z - zq) <= max_depth_jump * zq)
            z = jnp.where(accept, z, jnp.inf)
            if best_z is None:
                best_z, best_u, best_v = z, u, v
            else:
                nearer = z < best_z
                best_z = jnp.where(nearer, z, best_z)
                best_u = jnp.where(nearer, u, best_u)
                best_v = jnp.where(nearer, v, best_v)
            best_z, best_u, best_v = jax.lax.optimization_barrier((best_z, best_u, best_v))
    lit = jnp.isfinite(best_z)
    # Two planes, not one (…, 2) array: a short minor axis makes XLA's CPU loops slow.
    return jnp.where(lit, best_u, -1e4), jnp.where(lit, best_v, -1e4)


def _dual_to_image(u: np.ndarray, v: np.ndarray, projector_size) -> np.ndarray:
    """``(S, S, gh+1, gw+1)`` dual-cell planes ``u, v`` → ``(H, W, 2)`` image layout (one numpy copy).

    XLA on CPU is slow at computing in a layout whose minor axis is short (``S``, or 2), so the
    interleaving is left to numpy.
    """
    W, H = projector_size
    S, _, gh1, gw1 = u.shape
    dual = np.stack([u, v], axis=-1)
    start = S - S // 2  # the first dual cell starts left of / above pixel 0
    image = np.transpose(dual, (2, 0, 3, 1, 4)).reshape(gh1 * S, gw1 * S, 2)
    return np.ascontiguousarray(image[start : start + H, start : start + W])


@functools.partial(jax.jit, static_argnames=("projector_size", "cell", "steps", "orientation"))
def forward_warp_lookup(
    mapping, depth: Float[Array, "h w"], projector_size: tuple[int, int], max_depth_jump: float = 0.05,
    cell: int = 4, steps: int = 4, orientation: float = 1.0,
) -> tuple[Float[Array, "S S gh1 gw1"], Float[Array, "S S gh1 gw1"]]:  # fmt: skip
    """For every projector pixel, the camera pixel coordinate it lights (far outside where it lights none).

    **Arguments:** ``mapping``: from :func:`camera_to_projector_mapping`; ``depth``: z-depth in metres
    (0, NaN, inf: no measurement); ``projector_size``: ``(W, H)``; ``max_depth_jump``: relative depth
    range above which a quad spans an occlusion and is dropped; ``cell``: coarse z-buffer cell in
    projector pixels (about the projected size of a depth pixel); ``steps``: mesh-walk steps;
    ``orientation``: ``+1``, or ``−1`` for a mirrored (rear-projection) rig.

    **Returns:** the camera ``u`` and ``v`` (sub-pixel, in depth-image pixels; −10⁴ where unlit) of each
    projector pixel in the dual-cell layout ``(S, S, gh + 1, gw + 1)``; :func:`_dual_to_image` makes
    them one ``(H, W, 2)`` map. Needs 64-bit integers for the z-buffer keys; :class:`Warper` turns them on.
    """
    h, w = depth.shape
    W, H = projector_size
    record, quad_depth, centre, pixel_depth = _quad_mesh(
        mapping, depth.astype(jnp.float32), max_depth_jump, orientation
    )
    gh, gw = -(-H // cell), -(-W // cell)
    # Stage boundaries: each stage's outputs are materialised, not fused into the next stage's gathers.
    record, quad_depth, centre, pixel_depth = jax.lax.optimization_barrier(
        (record, quad_depth, centre, pixel_depth)
    )
    seed = _seed_grid(centre, quad_depth, (gh, gw), cell)
    centre_x = jnp.broadcast_to(jnp.arange(gw, dtype=jnp.float32)[None, :] * cell + (cell - 1) / 2, (gh, gw))
    centre_y = jnp.broadcast_to(jnp.arange(gh, dtype=jnp.float32)[:, None] * cell + (cell - 1) / 2, (gh, gw))
    found, model = jax.lax.optimization_barrier(
        _walk(record, quad_depth, seed, centre_x, centre_y, (w, h), steps)
    )
    return _per_pixel(found, model, pixel_depth, projector_size, (w, h), cell, max_depth_jump)


def _aligned_empty(shape: tuple[int, ...], dtype) -> np.ndarray:
    """An uninitialised C-contiguous array whose data starts at a multiple of ``_XLA_ALIGNMENT`` bytes."""
    nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
    raw = np.empty(nbytes + _XLA_ALIGNMENT, np.uint8)
    start = -raw.ctypes.data % _XLA_ALIGNMENT
    return raw[start : start + nbytes].view(dtype).reshape(shape)


@jax.jit
def _projector_planes(mapping, depth: Float[Array, "h w"]) -> Float[Array, "3 h w"]:
    """``mapping`` on a depth image whose missing measurements are stood in for (the rasteriser drops
    them), as one ``(3, h, w)`` array: one hand-over to numpy per frame, not three."""
    return jnp.stack(mapping(jnp.where(jnp.isfinite(depth) & (depth > 0), depth, 1.0)))


class Warper:
    """Depth-driven forward warp of camera-space content into projector pixels.

    **Arguments:** ``calibration``: what ``diffprocam.load`` returns for a ``diffprocam.calibration/1``
    rig (a ``Calibration`` with a projector) or a ``diffprocam.direct/1`` file (a ``DirectCalibration``);
    a :class:`~diffprocam.models.ProcamRig` or a :class:`~diffprocam.models.DirectMatrix` works too. ``camera_size``: ``(w, h)`` of the depth images
    (default: the calibrated camera's; another size raises :class:`DepthSizeError` unless ``resize_depth``);
    ``projector_size``: ``(W, H)`` of the output (default: the calibrated projector's).
    ``resize_depth``: warp depth images of another size than the calibrated camera's by rescaling its
    intrinsics — right only for the same lens at another resolution, so only at the same aspect ratio.
    ``max_depth_jump``: relative depth range above which a quad of the depth mesh is taken to span an
    occlusion and dropped; by default that of a surface seen at ``max_grazing_deg`` (87°) from the
    camera ray, ``tan 87° / f`` (5 % for a Kinect v2 at 512×424): steeper surfaces cannot be told from
    depth steps, and a step nearer than that to its background lights a thin band of its shadow.
    ``backend``: ``"cpu"`` (the numba rasteriser, :func:`~diffprocam.render.rasterize_depth_mesh`),
    ``"jax"`` (:func:`forward_warp_lookup`, for an accelerator), or ``"auto"``: ``"jax"`` where JAX's default
    device is not a CPU. ``cell``, ``steps``: the JAX rasteriser's coarse z-buffer cell, in projector
    pixels (default: the projected size of a depth pixel at the image centre, 2 to 8), and mesh-walk steps.
    ``merge_tol``: the CPU rasteriser draws smooth 2×2 (and, where quads are small, 4×4) blocks of quads as
    one where that moves no content by more than this many projector pixels (0 or negative: never; see
    :func:`~diffprocam.render.rasterize_depth_mesh`).

    Calling ``warper(depth_m, image)`` with ``depth_m`` float32 ``(h, w)`` (metres; 0, NaN and inf
    project nothing) and ``image`` uint8 ``(h, w, 3)`` or ``(H, W, 3)`` of the same field of view returns
    the projector image, numpy uint8 ``(H_p, W_p, 3)``, black where nothing is lit. The colour lookup
    is ``cv2.remap`` (bilinear), which on CPU is far faster than an XLA gather. The call is
    :meth:`prepare` (the lookup maps) then :meth:`finish` (the colour); a warper reuses the maps of
    finished frames, so prepare one frame at a time per warper. In a real-time process of your own, set
    ``OMP_WAIT_POLICY=PASSIVE`` before the first warp (``runtime`` does): numba's idle OpenMP workers
    otherwise spin on the cores that OpenCV and XLA need next, which slows every frame on a machine with
    few cores.
    """

    def __init__(
        self, calibration, camera_size=None, projector_size=None, max_depth_jump: float | None = None,
        max_grazing_deg: float = 87.0, backend: str = "auto", cell: int | None = None, steps: int = 4,
        merge_tol: float = 0.01, resize_depth: bool = False,
    ):  # fmt: skip
        self.mapping, self.projector_size = camera_to_projector_mapping(
            calibration, camera_size, projector_size, resize_depth=resize_depth
        )
        self._resize_depth = resize_depth
        grid = self.mapping.rays_x if isinstance(self.mapping, RigMapping) else self.mapping.pixels_u
        h, w = grid.shape
        if w < 2 or h < 2:
            raise ValueError(f"camera_size: expected at least 2x2 depth pixels, got {w}x{h}")
        self.camera_size = (w, h)
        if max_depth_jump is None:
            # A surface seen at angle θ from the camera ray changes depth by tan θ / f per pixel: steeper
            # than the grazing limit is taken as an occlusion. A direct matrix hides f; assume a 70° field.
            rig = getattr(calibration, "rig", calibration)
            f = (
                float(rig.camera.fx) * w / rig.camera.width
                if isinstance(self.mapping, RigMapping)
                else 0.714 * w
            )
            max_depth_jump = np.tan(np.radians(max_grazing_deg)) / f
        self.max_depth_jump = float(max_depth_jump)
        self.steps = int(steps)
        self.merge_tol = float(merge_tol)
        step, self.orientation = self._probe()
        self.cell = int(cell) if cell is not None else int(np.clip(np.round(step), 2, 8))
        if backend == "auto":
            backend = "cpu" if jax.default_backend() == "cpu" else "jax"
        if backend not in ("cpu", "jax"):
            raise ValueError(f"backend: expected 'cpu', 'jax' or 'auto', got {backend!r}")
        self.backend = backend
        W, H = self.projector_size
        self._zbuf = np.empty((H, W), np.float32)
        self._depth_in_place = _aligned_empty((h, w), np.float32)  # see _readable_in_place
        self._free_maps: list[tuple[np.ndarray, np.ndarray]] = []  # lookup maps of finished frames
        # finish's four-channel images of finished frames, by shape
        self._free_rgba: dict[tuple[int, ...], list[np.ndarray]] = {}

    def set_calibration(self, calibration) -> None:
        """Warp with ``calibration`` from the next frame on (a refined rig, say), atomically.

        The new mapping is built in full before it replaces the old one in a single assignment, so a
        frame being prepared in another thread uses one calibration or the other, never a mix. The image
        sizes, depth-jump threshold and rasteriser cell stay; the calibration must be of the same kind
        (a rig for a rig, a direct matrix for a direct matrix) and its mesh orientation (the side of the
        surface the projector sees) the same, which any refinement of a working calibration keeps.

        **Raises:** ``ValueError`` when the new calibration flips the orientation or is of another kind.
        """
        mapping, _ = camera_to_projector_mapping(
            calibration, self.camera_size, self.projector_size, resize_depth=self._resize_depth
        )
        if type(mapping) is not type(self.mapping):
            raise ValueError("calibration: expected the same kind of calibration as the warper's")
        if self._probe(mapping)[1] != self.orientation:
            raise ValueError("calibration: its projector sees the surface from the other side; not swapped")
        self.mapping = mapping

    def _probe(self, mapping=None) -> tuple[float, float]:
        """Projected size of a depth pixel and the mesh orientation, for a plane 2 m in front of the camera,
        of ``mapping`` (default: the warper's)."""
        w, h = self.camera_size
        pu, pv, _ = _projector_planes(
            mapping if mapping is not None else self.mapping, jnp.full((h, w), 2.0, jnp.float32)
        )
        uvp = np.stack([np.asarray(pu, np.float64), np.asarray(pv, np.float64)], axis=-1)
        i, j = h // 2, w // 2
        e1, e2 = uvp[i, j + 1] - uvp[i, j], uvp[i + 1, j] - uvp[i, j]
        det = e1[0] * e2[1] - e1[1] * e2[0]
        if not np.isfinite(det) or det == 0:
            return 4.0, 1.0
        return float(np.sqrt(abs(det))), float(np.sign(det))

    def _check_depth(self, depth) -> np.ndarray:
        w, h = self.camera_size
        depth = as_numpy_array(depth)  # a CPU torch tensor is taken without a copy (DLPack)
        if depth.shape != (h, w):
            raise ValueError(f"depth: expected shape (h, w) = ({h}, {w}) in metres, got {depth.shape}")
        if depth.dtype not in (np.float32, np.float64):
            raise ValueError(
                f"depth: expected float32 metres (0/NaN/inf = no measurement), got dtype {depth.dtype}"
            )
        return depth.astype(np.float32, copy=False)

    def lookup(self, depth_m) -> tuple[np.ndarray, np.ndarray]:
        """``(camera_uv (H, W, 2) float32, lit (H, W) bool)``: where each projector pixel looks in the camera."""
        prepared = self._prepare(self._check_depth(depth_m), None, self.camera_size)
        u, v = prepared.map_u, prepared.map_v
        uv, lit = np.stack([u, v], axis=-1), u > -1e3
        self._release(prepared)
        return uv, lit

    def prepare(self, depth_m, image) -> "PreparedWarp":
        """The first half of ``warper(depth_m, image)``: the lookup maps, rasterised; :meth:`finish` samples
        the colour. A real-time loop runs the halves of consecutive frames at the same time (the
        sampling of one frame overlaps the rasterising of the next); each prepared frame holds its own
        maps until it is finished."""
        depth = self._check_depth(depth_m)
        image = as_numpy_array(image)
        w, h = self.camera_size
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3 or min(image.shape[:2]) < 2:
            raise ValueError(
                f"image: expected uint8 (h, w, 3) = ({h}, {w}, 3) or (H, W, 3) of the same field of view, "
                f"got {image.dtype} {image.shape}"
            )
        # Same field of view at another resolution: scale about pixel edges (DESIGN §1 pixel centres).
        return self._prepare(depth, image, (image.shape[1], image.shape[0]))

    def finish(self, prepared: "PreparedWarp") -> np.ndarray:
        """The projector image of a :meth:`prepare` d frame (its maps go back to the warper for reuse)."""
        # Unlit pixels carry −10⁴: far outside, so the constant (black) border fills them. OpenCV's
        # remap has a much faster path for four channels than for three, and the padding costs far less
        # than it saves. The four-channel images are reused from frame to frame: fresh ones would be
        # allocated and paged in again every frame.
        content = self._borrow_rgba(prepared.image.shape[:2])
        sampled = self._borrow_rgba(prepared.map_u.shape)
        try:
            cv2.cvtColor(prepared.image, cv2.COLOR_RGB2RGBA, dst=content)
            cv2.remap(
                content, prepared.map_u, prepared.map_v, cv2.INTER_LINEAR, dst=sampled,
                borderMode=cv2.BORDER_CONSTANT, borderValue=0,
            )  # fmt: skip
            self._release(prepared)
            return cv2.cvtColor(sampled, cv2.COLOR_RGBA2RGB)
        finally:
            for image in (content, sampled):
                free = self._free_rgba.setdefault(image.shape, [])
                if len(free) < 2:
                    free.append(image)

    def _borrow_rgba(self, size: tuple[int, int]) -> np.ndarray:
        """A uint8 ``(h, w, 4)`` image for :meth:`finish`: a finished frame's, or a new one (two frames may be
        finished at once; ``list.pop`` hands each buffer to one of them)."""
        try:
            return self._free_rgba.get((*size, 4), []).pop()
        except IndexError:
            return np.empty((*size, 4), np.uint8)

    def __call__(self, depth_m, image) -> np.ndarray:
        return self.finish(self.prepare(depth_m, image))

    def _prepare(self, depth, image, content_size) -> "PreparedWarp":
        """Content ``(u, v)`` maps, ``(H, W)`` each, of every projector pixel, for content of ``(W_c, H_c)``
        pixels over the depth camera's field of view; −10⁴ where unlit."""
        if self.backend == "cpu":
            W, H = self.projector_size
            try:
                maps = self._free_maps.pop()
            except IndexError:  # every map pair is in flight: one more (at most one per frame in flight)
                maps = (np.empty((H, W), np.float32), np.empty((H, W), np.float32))
            depth = self._readable_in_place(depth)
            pu, pv, pz = np.asarray(_projector_planes(self.mapping, depth))
            u, v, _ = rasterize_depth_mesh(
                pu, pv, pz, depth, self.projector_size, self.max_depth_jump, self.orientation, content_size,
                merge_tol=self.merge_tol, out=(*maps, self._zbuf),
            )  # fmt: skip
            return PreparedWarp(u, v, image, maps)
        with jax.enable_x64(True):
            u, v = forward_warp_lookup(
                self.mapping, jnp.asarray(depth), self.projector_size, self.max_depth_jump, self.cell, self.steps,
                self.orientation,
            )  # fmt: skip
        uv = _dual_to_image(np.asarray(u), np.asarray(v), self.projector_size)
        scale = np.asarray(content_size, np.float32) / np.asarray(self.camera_size, np.float32)
        lit = uv[..., :1] > -1e3
        uv = np.where(lit, np.clip((uv + 0.5) * scale - 0.5, 0, np.asarray(content_size, np.float32) - 1), uv)
        return PreparedWarp(np.ascontiguousarray(uv[..., 0]), np.ascontiguousarray(uv[..., 1]), image, None)

    def _readable_in_place(self, depth: np.ndarray) -> np.ndarray:
        """``depth`` as XLA on CPU reads it without a copy of its own: 64-byte aligned and contiguous, else
        copied into the warper's buffer (numpy's usual alignment for large arrays is not XLA's, and XLA's
        own copy of a misaligned image is slower than this one)."""
        if depth.ctypes.data % _XLA_ALIGNMENT == 0 and depth.flags.c_contiguous:
            return depth
        np.copyto(self._depth_in_place, depth)
        return self._depth_in_place

    def _release(self, prepared: "PreparedWarp") -> None:
        if prepared.buffers is not None and len(self._free_maps) < 4:
            self._free_maps.append(prepared.buffers)


class PreparedWarp(NamedTuple):
    """A frame between :meth:`Warper.prepare` and :meth:`Warper.finish`: its lookup maps ``(H, W)`` (content
    pixel coordinates, −10⁴ where unlit), the content image, and the warper's buffers it borrows."""

    map_u: np.ndarray
    map_v: np.ndarray
    image: np.ndarray | None
    buffers: tuple[np.ndarray, np.ndarray] | None


def compile_warp() -> None:
    """Compile the forward warp's rasteriser now, so that the first real warp does not wait for it.

    numba caches the compiled rasteriser on disk, next to its source, for every image size alike; one
    small synthetic frame (a wall facing the camera at 1.5 m, seen by a projector beside it) runs the
    paths a warp takes. ``make install`` calls this; it takes as long as that first compilation.
    """
    camera = Camera(60.0, 60.0, 31.5, 23.5, 64, 48)
    projector = Projector(70.0, 70.0, 31.5, 39.5, 64, 40)
    T_projector_camera = RigidTransform(np.eye(3), np.array([0.1, 0.0, 0.0]))
    warper = Warper(ProcamRig(camera, projector, T_projector_camera))
    depth = np.full((48, 64), 1.5, np.float32)
    depth[20:30, 25:40] = 1.2  # an object in front of the wall: occlusion edges, holes to fill
    warper(depth, np.full((48, 64, 3), 200, np.uint8))
