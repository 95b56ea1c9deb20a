"""Hard forward warp: depth image + camera-space content → projector image (Kinect report §4.4).

The depth image is a triangle mesh: each 2×2 block of depth pixels is a quad, split along its
``(u+1, v)–(u, v+1)`` diagonal into two triangles whose vertices are taken to the projector (camera
model with distortion, ``T_projector_camera``, projector model with distortion — or a direct matrix).
A projector pixel is lit by the front-most triangle that covers it, with the camera coordinate found by
barycentric interpolation, and the colour is the content sampled bilinearly there. Quads with a vertex
without depth, with a relative depth jump above ``max_depth_jump`` (they span an occlusion: the
report's geometry shader drops them) or seen from behind by the projector (their projector-space
orientation is flipped: the projector cannot light the side the camera sees) are dropped, so nothing
is lit where the camera cannot see.

*How it is rasterised, and why.* Scatters run serially on XLA's CPU backend, so scattering every
projector pixel a triangle covers (≈ 3.5 M candidates for a 512×424 mesh in a 1280×800 projector) is
several times too slow. Instead, visibility is resolved on a coarse grid of ``cell × cell`` projector
pixels with one scatter-min of packed ``(depth bits << 32) | quad`` keys (one per quad, at the quad's
centre) — a deterministic z-buffer. Each projector pixel then starts from the front-most quad of its
cell and *walks the mesh in camera space*: it inverts the affine map of the current quad's triangles
(exact for a triangle), and if the pixel is not inside, moves to the quad that the inverse points to.
On a continuous surface this lands in the covering triangle in one or two steps; across an occlusion it
steps over the dropped quads onto the surface behind, or ends in a dropped quad (the pixel stays
dark). Everything after the scatter is gathers, which XLA runs vectorised.

Content with another resolution than the depth image (a 1920×1080 colour image registered to
512×424 depth) is assumed to cover the same field of view as the depth camera: camera pixel ``u`` maps
to content pixel ``(u + 0.5)·W/w − 0.5`` (pixel centres, DESIGN §1).
"""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ..models import Camera, DirectMatrix, Projector, RigidTransform

_INSIDE_EPS = 1e-4  # barycentric slack: neighbouring triangles share edges, so no pixel falls between


class RigMapping(eqx.Module):
    """Camera pixel + z-depth → projector pixel + projector depth through a calibrated rig.

    **Fields:** ``rays_xy``: undistorted normalised camera coordinates of every depth pixel, ``(h, w, 2)``
    (undistortion is iterative, so it is done once here, not per frame); ``projector``; ``T_projector_camera``.
    """

    rays_xy: Float[Array, "h w 2"]
    projector: Projector
    T_projector_camera: RigidTransform

    def __call__(self, depth: Float[Array, "h w"]) -> tuple[Float[Array, "h w 2"], Float[Array, "h w"]]:
        points = jnp.concatenate([self.rays_xy * depth[..., None], depth[..., None]], axis=-1)
        points_p = self.T_projector_camera.apply(points)
        return self.projector.project(points_p), points_p[..., 2]


class DirectMapping(eqx.Module):
    """Camera pixel + z-depth → projector pixel + projector depth (up to scale) through a direct matrix.

    **Fields:** ``pixels``: ``(u, v)`` of every depth pixel, ``(h, w, 2)``; ``matrix``: a
    :class:`~diffprocam.models.DirectMatrix`; ``output_scale``: ``(sx, sy)`` from the matrix's projector
    size to the output size (1 unless ``projector_size`` differs from the file's).
    """

    pixels: Float[Array, "h w 2"]
    matrix: DirectMatrix
    output_scale: Float[Array, " 2"]

    def __call__(self, depth: Float[Array, "h w"]) -> tuple[Float[Array, "h w 2"], Float[Array, "h w"]]:
        uv = self.matrix(self.pixels, depth)
        return (uv + 0.5) * self.output_scale - 0.5, self.matrix.projector_depth(self.pixels, depth)


def _rescaled(device: Camera, size: tuple[int, int], cls):
    """The same lens at another image size (pixel-centre convention: edges map to edges)."""
    sx, sy = size[0] / device.width, size[1] / device.height
    return cls(
        device.fx * sx, device.fy * sy, (device.cx + 0.5) * sx - 0.5, (device.cy + 0.5) * sy - 0.5,
        size[0], size[1], dist=device.dist, skew=device.skew * sx, dtype=jnp.float32,
    )  # fmt: skip


def camera_to_projector_mapping(calibration, camera_size=None, projector_size=None):
    """The per-frame mapping of a calibration, in float32, and the projector size it renders.

    **Arguments:** ``calibration``: a ``diffprocam.io.Calibration`` with a projector, a
    :class:`~diffprocam.models.ProcamRig`, or a ``diffprocam.io.DirectCalibration`` (anything with ``M``,
    ``projector_width``, ``projector_height`` and optional ``distortion``); ``camera_size``: ``(w, h)`` of
    the depth images (default: the calibrated camera's; required for a direct matrix); ``projector_size``:
    ``(W, H)`` of the output (default: the calibrated projector's). Sizes other than the calibrated ones
    rescale the intrinsics.

    **Returns:** ``(mapping, (W, H))`` with ``mapping(depth) -> (projector_uv (h, w, 2), projector_z (h, w))``.
    """
    if hasattr(calibration, "M"):
        if camera_size is None:
            raise ValueError("camera_size=(w, h): required with a direct matrix, which does not know the depth image size")
        native = (int(calibration.projector_width), int(calibration.projector_height))
        out = tuple(int(s) for s in (projector_size or native))
        matrix = DirectMatrix.from_distortion_dict(
            np.asarray(calibration.M), native[0], native[1], getattr(calibration, "distortion", None), dtype=jnp.float32
        )
        w, h = (int(s) for s in camera_size)
        u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        scale = jnp.asarray([out[0] / native[0], out[1] / native[1]], dtype=jnp.float32)
        return DirectMapping(jnp.asarray(np.stack([u, v], -1)), matrix, scale), out
    rig = calibration.rig if hasattr(calibration, "rig") else calibration
    if not hasattr(rig, "T_projector_camera"):
        raise ValueError(
            f"calibration: expected a camera+projector Calibration, a ProcamRig or a DirectCalibration, "
            f"got {type(calibration).__name__}"
        )
    camera = rig.camera
    camera_size = tuple(int(s) for s in (camera_size or camera.size))
    if camera_size != camera.size:
        camera = _rescaled(camera, camera_size, Camera)
    out = tuple(int(s) for s in (projector_size or rig.projector.size))
    projector = _rescaled(rig.projector, out, Projector)  # also casts to float32
    rays_xy = camera.normalized_from_pixel(camera.pixel_grid())
    T = RigidTransform(jnp.asarray(rig.T_projector_camera.R, jnp.float32), jnp.asarray(rig.T_projector_camera.t, jnp.float32))
    return RigMapping(jnp.asarray(rays_xy, jnp.float32), projector, T), out


def _quad_mesh(mapping, depth, max_depth_jump):
    """Per quad: the inverse affine maps of its two triangles, their validity, and a seed key."""
    h, w = depth.shape
    ok_depth = jnp.isfinite(depth) & (depth > 0)
    depth = jnp.where(ok_depth, depth, 1.0)
    uvp, zp = mapping(depth)
    ok = ok_depth & (zp > 0) & jnp.all(jnp.isfinite(uvp), axis=-1)
    pa, pb, pc, pd = uvp[:-1, :-1], uvp[:-1, 1:], uvp[1:, :-1], uvp[1:, 1:]
    za, zb, zc, zd = depth[:-1, :-1], depth[:-1, 1:], depth[1:, :-1], depth[1:, 1:]
    z_lo = jnp.minimum(jnp.minimum(za, zb), jnp.minimum(zc, zd))
    z_hi = jnp.maximum(jnp.maximum(za, zb), jnp.maximum(zc, zd))
    ok_quad = ok[:-1, :-1] & ok[:-1, 1:] & ok[1:, :-1] & ok[1:, 1:] & (z_hi <= z_lo * (1 + max_depth_jump))

    def inverse(origin, e1, e2):
        # p = origin + f1·e1 + f2·e2  ⇒  f = A⁻¹ (p − origin), A = [e1 e2].
        det = e1[..., 0] * e2[..., 1] - e2[..., 0] * e1[..., 1]
        r = 1.0 / jnp.where(det == 0, jnp.inf, det)
        inv = jnp.stack([e2[..., 1] * r, -e2[..., 0] * r, -e1[..., 1] * r, e1[..., 0] * r], axis=-1)
        return inv, det

    inv1, det1 = inverse(pa, pb - pa, pc - pa)  # lower triangle (a, b, c): f = (Δu, Δv) from a
    inv2, det2 = inverse(pd, pc - pd, pb - pd)  # upper triangle (d, c, b): g = (−Δu, −Δv) from d
    ok1 = ok_quad & (det1 > 0)  # positive orientation: the projector sees the side the camera sees
    ok2 = ok_quad & (det2 > 0)
    record = jnp.concatenate(
        [inv1, pa, inv2, pd, ok1[..., None].astype(jnp.float32), ok2[..., None].astype(jnp.float32)], axis=-1
    ).reshape((h - 1) * (w - 1), 14)
    centre = 0.25 * (pa + pb + pc + pd)
    seed_ok = ok1 | ok2
    return record, centre.reshape(-1, 2), z_lo.reshape(-1), seed_ok.reshape(-1)


def _seed_grid(centre, z, seed_ok, grid_shape, cell):
    """Front-most quad per coarse cell: one scatter-min of ``(z bits << 32) | quad`` (x64 keys)."""
    gh, gw = grid_shape
    cx = jnp.floor((centre[:, 0] + 0.5) / cell).astype(jnp.int32)
    cy = jnp.floor((centre[:, 1] + 0.5) / cell).astype(jnp.int32)
    inside = seed_ok & (cx >= 0) & (cx < gw) & (cy >= 0) & (cy < gh)
    flat = jnp.where(inside, cy * gw + cx, gh * gw)  # out of range: dropped by the scatter
    # Positive float32 compare like their bit patterns read as integers.
    z_bits = jax.lax.bitcast_convert_type(z.astype(jnp.float32), jnp.int32).astype(jnp.int64)
    key = (z_bits << 32) | jnp.arange(z.shape[0], dtype=jnp.int64)
    empty = jnp.iinfo(jnp.int64).max
    best = jnp.full(gh * gw, empty, jnp.int64).at[flat].min(key, mode="drop")
    seed = jnp.where(best == empty, -1, best & 0xFFFFFFFF).astype(jnp.int32).reshape(gh, gw)
    # An empty cell (a surface edge cut by the cell) borrows a neighbour's quad; the walk corrects it.
    for axis, shift in ((1, 1), (1, -1), (0, 1), (0, -1)):
        seed = jnp.where(seed < 0, jnp.roll(seed, shift, axis=axis), seed)
    return seed


def _walk(record, seed, projector_size, camera_size, cell, steps):
    """Camera coordinate of the triangle covering each projector pixel, found by walking the mesh."""
    W, H = projector_size
    w, h = camera_size
    x = jnp.arange(W, dtype=jnp.float32)[None, :]
    y = jnp.arange(H, dtype=jnp.float32)[:, None]
    x, y = jnp.broadcast_to(x, (H, W)), jnp.broadcast_to(y, (H, W))
    gy = jnp.arange(H) // cell
    gx = jnp.arange(W) // cell
    q = seed[gy[:, None], gx[None, :]]
    alive = q >= 0
    q = jnp.maximum(q, 0)
    found = jnp.zeros((H, W), bool)
    cam = jnp.zeros((H, W, 2), jnp.float32)
    for _ in range(steps):
        r = record[q]
        qu = (q % (w - 1)).astype(jnp.float32)
        qv = (q // (w - 1)).astype(jnp.float32)
        dx1, dy1 = x - r[..., 4], y - r[..., 5]
        f1u = r[..., 0] * dx1 + r[..., 1] * dy1
        f1v = r[..., 2] * dx1 + r[..., 3] * dy1
        dx2, dy2 = x - r[..., 10], y - r[..., 11]
        g2u = r[..., 6] * dx2 + r[..., 7] * dy2
        g2v = r[..., 8] * dx2 + r[..., 9] * dy2
        in1 = (f1u >= -_INSIDE_EPS) & (f1v >= -_INSIDE_EPS) & (f1u + f1v <= 1 + _INSIDE_EPS)
        in2 = (g2u >= -_INSIDE_EPS) & (g2v >= -_INSIDE_EPS) & (g2u + g2v <= 1 + _INSIDE_EPS)
        hit1 = in1 & (r[..., 12] > 0)
        hit2 = in2 & (r[..., 13] > 0) & ~hit1
        use1 = jnp.where(in1 | in2, in1, f1u + f1v < 1)
        du = jnp.where(use1, f1u, 1 - g2u)
        dv = jnp.where(use1, f1v, 1 - g2v)
        du = jnp.where(jnp.isfinite(du), du, 0.5)
        dv = jnp.where(jnp.isfinite(dv), dv, 0.5)
        new = ~found & alive & (hit1 | hit2)
        cam = jnp.where(new[..., None], jnp.stack([qu + du, qv + dv], axis=-1), cam)
        found = found | new
        # Not inside: step to the quad the current triangle's inverse points to.
        nu = jnp.clip(jnp.floor(qu + du), 0, w - 2).astype(jnp.int32)
        nv = jnp.clip(jnp.floor(qv + dv), 0, h - 2).astype(jnp.int32)
        q = jnp.where(found, q, nv * (w - 1) + nu)
    return cam, found


def _sample_bilinear(image, uv):
    """Bilinear sample of ``image (H, W, C)`` at pixel coordinates ``uv (..., 2)``, edges clamped."""
    Hi, Wi = image.shape[:2]
    u = jnp.clip(uv[..., 0], 0, Wi - 1)
    v = jnp.clip(uv[..., 1], 0, Hi - 1)
    u0 = jnp.minimum(jnp.floor(u), Wi - 2).astype(jnp.int32)
    v0 = jnp.minimum(jnp.floor(v), Hi - 2).astype(jnp.int32)
    fu = (u - u0)[..., None]
    fv = (v - v0)[..., None]
    img = image.astype(jnp.float32)
    top = img[v0, u0] * (1 - fu) + img[v0, u0 + 1] * fu
    bottom = img[v0 + 1, u0] * (1 - fu) + img[v0 + 1, u0 + 1] * fu
    return top * (1 - fv) + bottom * fv


@functools.partial(jax.jit, static_argnames=("projector_size", "cell", "steps"))
def forward_warp_lookup(
    mapping, depth: Float[Array, "h w"], projector_size: tuple[int, int], max_depth_jump: float = 0.05,
    cell: int = 4, steps: int = 4,
) -> tuple[Float[Array, "H W 2"], Bool[Array, "H W"]]:  # fmt: skip
    """For every projector pixel, the camera pixel coordinate it lights and whether it lights any.

    **Arguments:** ``mapping``: from :func:`camera_to_projector_mapping`; ``depth``: z-depth in metres
    (0, NaN, inf: no measurement); ``projector_size``: ``(W, H)``; ``max_depth_jump``: relative depth
    range above which a quad spans an occlusion and is dropped; ``cell``: coarse z-buffer cell in
    projector pixels (about the projected size of a depth pixel); ``steps``: mesh-walk steps.

    **Returns:** ``camera_uv (H, W, 2)`` (sub-pixel, in depth-image pixels) and ``lit (H, W)``.
    Needs 64-bit integers for the z-buffer keys; :class:`Warper` turns them on for its calls.
    """
    h, w = depth.shape
    W, H = projector_size
    record, centre, z, seed_ok = _quad_mesh(mapping, depth.astype(jnp.float32), max_depth_jump)
    seed = _seed_grid(centre, z, seed_ok, (-(-H // cell), -(-W // cell)), cell)
    return _walk(record, seed, projector_size, (w, h), cell, steps)


@jax.jit
def _shade(content, camera_uv, lit, scale):
    uv = (camera_uv + 0.5) * scale - 0.5
    colour = _sample_bilinear(content, uv)
    colour = jnp.clip(jnp.round(colour), 0, 255).astype(jnp.uint8)
    return jnp.where(lit[..., None], colour, jnp.uint8(0))


class Warper:
    """Depth-driven forward warp of camera-space content into projector pixels.

    **Arguments:** ``calibration``: what ``diffprocam.load`` returns for a ``diffprocam.calibration/1``
    rig (a ``Calibration`` with a projector) or a ``diffprocam.direct/1`` file (a ``DirectCalibration``);
    a :class:`~diffprocam.models.ProcamRig` works too. ``camera_size``: ``(w, h)`` of the depth images;
    ``projector_size``: ``(W, H)`` of the output (default: the calibrated projector's).
    ``max_depth_jump``: relative depth range above which a quad of the depth mesh is taken to span an
    occlusion and dropped (default 5 %). ``cell``: coarse z-buffer cell, in projector pixels (default:
    about the projected size of a depth pixel, at least 2).

    Calling ``warper(depth_m, image)`` with ``depth_m`` float32 ``(h, w)`` (metres; 0, NaN and inf
    project nothing) and ``image`` uint8 ``(h, w, 3)`` or ``(H, W, 3)`` of the same field of view returns
    the projector image, numpy uint8 ``(H_p, W_p, 3)``, black where nothing is lit.
    """

    def __init__(self, calibration, camera_size=None, projector_size=None, max_depth_jump: float = 0.05, cell=None, steps: int = 4):
        self.mapping, self.projector_size = camera_to_projector_mapping(calibration, camera_size, projector_size)
        h, w = self._camera_shape()
        self.camera_size = (w, h)
        self.max_depth_jump = float(max_depth_jump)
        self.steps = int(steps)
        self.cell = int(cell) if cell is not None else self._default_cell()

    def _camera_shape(self):
        grid = self.mapping.rays_xy if isinstance(self.mapping, RigMapping) else self.mapping.pixels
        return grid.shape[:2]

    def _default_cell(self) -> int:
        """The projected size of one depth pixel at the image centre for a 2 m plane, rounded, ≥ 2."""
        w, h = self.camera_size
        uvp, _ = self.mapping(jnp.full((h, w), 2.0, jnp.float32))
        uvp = np.asarray(uvp)
        step = np.linalg.norm(uvp[h // 2, w // 2 + 1] - uvp[h // 2, w // 2])
        return int(np.clip(np.round(step), 2, 8)) if np.isfinite(step) else 4

    def _check_depth(self, depth) -> np.ndarray:
        w, h = self.camera_size
        depth = np.asarray(depth)
        if depth.shape != (h, w):
            raise ValueError(f"depth: expected shape (h, w) = ({h}, {w}) in metres, got {depth.shape}")
        if depth.dtype not in (np.float32, np.float64):
            raise ValueError(f"depth: expected float32 metres (0/NaN/inf = no measurement), got dtype {depth.dtype}")
        return depth.astype(np.float32, copy=False)

    def lookup(self, depth_m) -> tuple[np.ndarray, np.ndarray]:
        """``(camera_uv (H, W, 2) float32, lit (H, W) bool)``: where each projector pixel looks in the camera."""
        depth = self._check_depth(depth_m)
        with jax.enable_x64(True):
            uv, lit = forward_warp_lookup(
                self.mapping, jnp.asarray(depth), self.projector_size, self.max_depth_jump, self.cell, self.steps
            )
        return uv, lit

    def __call__(self, depth_m, image) -> np.ndarray:
        depth = self._check_depth(depth_m)
        image = np.asarray(image)
        w, h = self.camera_size
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3 or min(image.shape[:2]) < 2:
            raise ValueError(
                f"image: expected uint8 (h, w, 3) = ({h}, {w}, 3) or (H, W, 3) of the same field of view, "
                f"got {image.dtype} {image.shape}"
            )
        uv, lit = self.lookup(depth)
        scale = jnp.asarray([image.shape[1] / w, image.shape[0] / h], jnp.float32)
        return np.asarray(_shade(jnp.asarray(image), uv, lit, scale))
