"""Scenes of simple solids and first-hit ray casting.

A scene is a tuple of primitives in one *world* frame (for a rig: the camera's frame, x right, y down,
z forward, metres). Each primitive answers two questions: where does a ray first meet me
(:meth:`intersect`, a distance along the ray and the unit normal on the ray's side, ``inf`` on a miss) and what is my
reflectance there (:meth:`albedo_at`, linear RGB in [0, 1]). :func:`cast_rays` asks every primitive and
keeps the nearest answer per ray, so casting is one vectorised pass per primitive: jittable,
vmappable and differentiable in the primitive's parameters and the rays.

The calibration board is a :class:`Chessboard`: a printed sheet whose frame has its origin at the first
inner corner, x along a row of corners, y along a column, z into the board, so that OpenCV's object
points ``(k % nx, k // nx, 0) · square`` are the board's inner corners in the order
``cv2.findChessboardCorners`` reports them.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ..boards import chessboard_object_points
from ..models import RigidTransform

_EPS_T = 1e-6  # metres: hits closer than this along the ray are the ray's own surface


# Per coordinate, not as sums over a last axis of 3 or einsums: on images of ray samples XLA on CPU fuses
# these into the loops around them, where a reduction or an einsum would be a loop over the image of its own.
def dot3(a: Float[Array, "*batch 3"], b: Float[Array, "*batch 3"]) -> Float[Array, "*batch"]:
    """``a · b`` over the last axis."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _minus(points, origin):
    """``points − origin`` with the origin broadcast explicitly (strict rank promotion)."""
    return points - jnp.broadcast_to(origin, points.shape)


def _rotate(R: Float[Array, "3 3"], v: Float[Array, "*batch 3"]) -> Float[Array, "*batch 3"]:
    """``R v`` for every vector of ``v``."""
    return jnp.stack([R[i, 0] * v[..., 0] + R[i, 1] * v[..., 1] + R[i, 2] * v[..., 2] for i in range(3)], -1)


def _to_local(T_world_local: RigidTransform, origins, directions):
    R_T = T_world_local.R.T
    return _rotate(R_T, _minus(origins, T_world_local.t)), _rotate(R_T, directions)


def _to_world_direction(T_world_local: RigidTransform, v):
    return _rotate(T_world_local.R, v)


def _safe_reciprocal(x):
    tiny = jnp.asarray(1e-12, dtype=x.dtype)
    return 1.0 / jnp.where(jnp.abs(x) < tiny, jnp.where(x < 0, -tiny, tiny), x)


def _constant_albedo(albedo, points):
    return jnp.broadcast_to(albedo, points.shape).astype(points.dtype)


def _first_positive(t_near, t_far):
    """The smaller root in front of the ray, or the larger one if only it is (ray starts inside)."""
    return jnp.where(t_near > _EPS_T, t_near, jnp.where(t_far > _EPS_T, t_far, jnp.inf))


def _rgb(albedo) -> Array:
    albedo = jnp.asarray(albedo, dtype=float)
    return jnp.broadcast_to(albedo, (3,)) if albedo.ndim == 0 else albedo


class Plane(eqx.Module):
    """A flat rectangle ``z = 0`` of its own frame, ``x0 ≤ x ≤ x1``, ``y0 ≤ y ≤ y1`` (``±inf``: unbounded).

    **Fields:** ``T_world_plane``; ``bounds = (x0, x1, y0, y1)`` in metres; ``albedo``: RGB.
    Two-sided: the normal returned faces the incoming ray.
    """

    T_world_plane: RigidTransform
    bounds: Float[Array, "4"]
    albedo: Float[Array, "3"]

    def __init__(self, T_world_plane, bounds=(-jnp.inf, jnp.inf, -jnp.inf, jnp.inf), albedo=0.5):
        self.T_world_plane = T_world_plane
        self.bounds = jnp.asarray(bounds, dtype=float)
        self.albedo = _rgb(albedo)

    def intersect(self, origins, directions):
        o, d = _to_local(self.T_world_plane, origins, directions)
        t = -o[..., 2] * _safe_reciprocal(d[..., 2])
        p = o + t[..., None] * d
        x0, x1, y0, y1 = self.bounds
        inside = (p[..., 0] >= x0) & (p[..., 0] <= x1) & (p[..., 1] >= y0) & (p[..., 1] <= y1)
        t = jnp.where(inside & (t > _EPS_T), t, jnp.inf)
        z = jnp.zeros_like(d[..., 2])
        n_local = jnp.stack([z, z, -jnp.sign(d[..., 2])], axis=-1)
        return t, _to_world_direction(self.T_world_plane, n_local)

    def albedo_at(self, points):
        return _constant_albedo(self.albedo, points)


class Chessboard(eqx.Module):
    """A printed chessboard with a white margin: the calibration target.

    **Fields:** ``T_world_board``: board frame → world (origin at the first inner corner, x along a row of
    ``inner_corners[0]`` corners, y along a column, z into the board); ``square``: square side, metres;
    ``margin``: white paper beyond the outer squares, metres; ``white``, ``black``: reflectances;
    ``edge_width``: 0 for sharp print edges (anti-alias by supersampling), or a length in metres over
    which the print blends ``tanh``-smoothly so that images are differentiable in the board pose and the
    camera (a sharp edge has zero gradient almost everywhere).

    The square whose inner corner is the board origin (``x, y ∈ [-square, 0]``) is black, which with
    an odd × even corner count fixes the orientation OpenCV reports.
    """

    T_world_board: RigidTransform
    square: Float[Array, ""]
    margin: Float[Array, ""]
    white: Float[Array, ""]
    black: Float[Array, ""]
    edge_width: Float[Array, ""]
    inner_corners: tuple[int, int] = eqx.field(static=True)

    def __init__(
        self,
        T_world_board,
        inner_corners=(9, 6),
        square=0.03,
        margin=0.02,
        white=0.85,
        black=0.08,
        edge_width=0.0,
    ):
        self.T_world_board = T_world_board
        self.inner_corners = (int(inner_corners[0]), int(inner_corners[1]))
        self.square = jnp.asarray(square, dtype=float)
        self.margin = jnp.asarray(margin, dtype=float)
        self.white = jnp.asarray(white, dtype=float)
        self.black = jnp.asarray(black, dtype=float)
        self.edge_width = jnp.asarray(edge_width, dtype=float)

    @property
    def sheet_bounds(self) -> Float[Array, "4"]:
        """``(x0, x1, y0, y1)`` of the paper sheet in the board frame."""
        nx, ny = self.inner_corners
        lo = -self.square - self.margin
        return jnp.stack([lo, nx * self.square + self.margin, lo, ny * self.square + self.margin])

    def sheet_corners(self) -> Float[Array, "4 3"]:
        """The four corners of the sheet in the board frame."""
        x0, x1, y0, y1 = self.sheet_bounds
        zero = jnp.zeros_like(x0)
        return jnp.stack(
            [
                jnp.stack([x0, y0, zero]),
                jnp.stack([x1, y0, zero]),
                jnp.stack([x1, y1, zero]),
                jnp.stack([x0, y1, zero]),
            ]
        )

    def corners(self) -> Float[Array, "N 3"]:
        """Inner corners in the board frame, OpenCV order: ``(k % nx, k // nx, 0) · square``."""
        return chessboard_object_points(self.inner_corners, self.square)

    def intersect(self, origins, directions):
        return Plane(self.T_world_board, self.sheet_bounds).intersect(origins, directions)

    def albedo_at(self, points):
        o = _rotate(self.T_world_board.R.T, _minus(points, self.T_world_board.t))
        x, y = o[..., 0], o[..., 1]
        s, w = self.square, self.edge_width
        nx, ny = self.inner_corners

        def smooth_sign(d):
            return jnp.where(w > 0, jnp.tanh(d / jnp.where(w > 0, w, 1.0)), jnp.sign(d))

        def axis_sign(c):  # +1 / −1 alternating per square, blended across the lines between squares
            q = c / s
            cell = jnp.floor(q)
            f = q - cell
            parity = 1.0 - 2.0 * jnp.mod(cell, 2.0)
            return parity * smooth_sign(s * jnp.minimum(f, 1.0 - f))

        def inside(c, n):  # 1 on the printed squares, 0 on the margin
            return 0.25 * (1 + smooth_sign(c + s)) * (1 + smooth_sign(n * s - c))

        # Cell (-1, -1) has parities (-1, -1): product +1 → black.
        black_fraction = inside(x, nx) * inside(y, ny) * 0.5 * (1.0 + axis_sign(x) * axis_sign(y))
        value = self.white + (self.black - self.white) * black_fraction
        return jnp.broadcast_to(value[..., None], points.shape).astype(points.dtype)


class Sphere(eqx.Module):
    """A ball: ``centre`` (world, metres), ``radius``, RGB ``albedo``."""

    centre: Float[Array, "3"]
    radius: Float[Array, ""]
    albedo: Float[Array, "3"]

    def __init__(self, centre, radius, albedo=0.6):
        self.centre = jnp.asarray(centre, dtype=float)
        self.radius = jnp.asarray(radius, dtype=float)
        self.albedo = _rgb(albedo)

    def intersect(self, origins, directions):
        oc = _minus(origins, self.centre)
        b = dot3(oc, directions)
        c = dot3(oc, oc) - self.radius**2
        a = dot3(directions, directions)
        disc = b * b - a * c
        hit = disc > 0
        root = jnp.sqrt(jnp.where(hit, disc, 1.0))
        t = _first_positive((-b - root) / a, (-b + root) / a)
        t = jnp.where(hit, t, jnp.inf)
        p = origins + jnp.where(jnp.isfinite(t), t, 0.0)[..., None] * directions
        return t, _minus(p, self.centre) / self.radius

    def albedo_at(self, points):
        return _constant_albedo(self.albedo, points)


class Box(eqx.Module):
    """A cuboid ``|x| ≤ hx, |y| ≤ hy, |z| ≤ hz`` in its own frame ``T_world_box``; RGB ``albedo``."""

    T_world_box: RigidTransform
    half_extents: Float[Array, "3"]
    albedo: Float[Array, "3"]

    def __init__(self, T_world_box, half_extents, albedo=0.6):
        self.T_world_box = T_world_box
        self.half_extents = jnp.asarray(half_extents, dtype=float)
        self.albedo = _rgb(albedo)

    def intersect(self, origins, directions):
        o, d = _to_local(self.T_world_box, origins, directions)
        inv = _safe_reciprocal(d)
        h = jnp.broadcast_to(self.half_extents, o.shape)
        t1, t2 = (-h - o) * inv, (h - o) * inv
        t_lo, t_hi = jnp.minimum(t1, t2), jnp.maximum(t1, t2)
        t_near, t_far = jnp.max(t_lo, axis=-1), jnp.min(t_hi, axis=-1)
        t = jnp.where(t_far >= t_near, _first_positive(t_near, t_far), jnp.inf)
        entering = t_near > _EPS_T
        axis = jnp.where(
            entering[..., None], jnp.argmax(t_lo, axis=-1)[..., None], jnp.argmin(t_hi, axis=-1)[..., None]
        )
        sign = jnp.where(entering[..., None], -jnp.sign(d), jnp.sign(d))
        n_local = jnp.where(jnp.arange(3)[None] == axis.reshape(-1, 1), sign.reshape(-1, 3), 0.0).reshape(
            d.shape
        )
        return t, _to_world_direction(self.T_world_box, n_local)

    def albedo_at(self, points):
        return _constant_albedo(self.albedo, points)


class Cylinder(eqx.Module):
    """A capped cylinder about the y axis of ``T_world_cylinder`` (y down: "standing" with R = I).

    **Fields:** ``radius``; ``half_height`` (along y); RGB ``albedo``.
    """

    T_world_cylinder: RigidTransform
    radius: Float[Array, ""]
    half_height: Float[Array, ""]
    albedo: Float[Array, "3"]

    def __init__(self, T_world_cylinder, radius, half_height, albedo=0.6):
        self.T_world_cylinder = T_world_cylinder
        self.radius = jnp.asarray(radius, dtype=float)
        self.half_height = jnp.asarray(half_height, dtype=float)
        self.albedo = _rgb(albedo)

    def intersect(self, origins, directions):
        o, d = _to_local(self.T_world_cylinder, origins, directions)
        r, h = self.radius, self.half_height
        a = d[..., 0] ** 2 + d[..., 2] ** 2
        b = o[..., 0] * d[..., 0] + o[..., 2] * d[..., 2]
        c = o[..., 0] ** 2 + o[..., 2] ** 2 - r**2
        a_safe = jnp.where(a > 1e-12, a, 1.0)
        disc = b * b - a * c
        ok = (disc > 0) & (a > 1e-12)
        root = jnp.sqrt(jnp.where(ok, disc, 1.0))

        def side(t):
            y = o[..., 1] + t * d[..., 1]
            return jnp.where(ok & (t > _EPS_T) & (jnp.abs(y) <= h), t, jnp.inf)

        def cap(y_cap):
            t = (y_cap - o[..., 1]) * _safe_reciprocal(d[..., 1])
            p = o + t[..., None] * d
            return jnp.where((t > _EPS_T) & (p[..., 0] ** 2 + p[..., 2] ** 2 <= r**2), t, jnp.inf)

        candidates = jnp.stack([side((-b - root) / a_safe), side((-b + root) / a_safe), cap(-h), cap(h)])
        which = jnp.argmin(candidates, axis=0)
        t = jnp.min(candidates, axis=0)
        p = o + jnp.where(jnp.isfinite(t), t, 0.0)[..., None] * d
        zero = jnp.zeros_like(t)
        n_side = jnp.stack([p[..., 0] / r, zero, p[..., 2] / r], axis=-1)
        n_cap = jnp.stack([zero, jnp.where(which == 2, -1.0, 1.0), zero], axis=-1)
        n_local = jnp.where((which < 2)[..., None], n_side, n_cap)
        n_local = jnp.where((which == 1)[..., None], -n_side, n_local)  # seen from inside
        return t, _to_world_direction(self.T_world_cylinder, n_local)

    def albedo_at(self, points):
        return _constant_albedo(self.albedo, points)


Primitive = Plane | Chessboard | Sphere | Box | Cylinder
# A scene: primitives in one world frame; an object's id is its index.
Scene = tuple[Primitive, ...]


class SurfaceHit(eqx.Module):
    """The first surface each ray meets.

    **Fields** (``*batch`` = the rays' batch shape): ``distance`` along the (unit) ray, ``inf`` on a miss;
    ``point``, ``normal`` (unit, facing the ray) in the world frame; ``albedo`` (RGB); ``object_id``
    (index into the scene, −1 on a miss).
    """

    distance: Float[Array, "*batch"]
    point: Float[Array, "*batch 3"]
    normal: Float[Array, "*batch 3"]
    albedo: Float[Array, "*batch 3"]
    object_id: Int[Array, "*batch"]

    @property
    def hit(self) -> Bool[Array, "*batch"]:
        return self.object_id >= 0


def cast_rays(
    scene: Scene, origins: Float[Array, "*#batch 3"], directions: Float[Array, "*batch 3"]
) -> SurfaceHit:
    """First hit of each ray ``origin + t · direction`` (``t > 0``) in a scene (a tuple of primitives).

    **Arguments:** ``scene``: primitives in the world frame; ``origins``: ray origins, broadcastable to
    ``directions``; ``directions``: unit directions, ``(*batch, 3)``.

    **Returns:** a :class:`SurfaceHit`. Misses have ``distance = inf``, zero albedo, ``object_id = -1``.
    """
    origins = jnp.broadcast_to(origins, directions.shape).astype(directions.dtype)
    ts, normals = zip(*(p.intersect(origins, directions) for p in scene), strict=True)
    ts = jnp.stack(ts)
    best = jnp.argmin(ts, axis=0)
    distance = jnp.min(ts, axis=0)
    hit = jnp.isfinite(distance)
    point = origins + jnp.where(hit, distance, 0.0)[..., None] * directions
    ids = jnp.arange(len(scene)).reshape((-1,) + (1,) * best.ndim)
    pick = (ids == best[None])[..., None]
    normal = jnp.sum(jnp.where(pick, jnp.stack(normals), 0.0), axis=0)
    albedo = jnp.sum(jnp.where(pick, jnp.stack([p.albedo_at(point) for p in scene]), 0.0), axis=0)
    albedo = jnp.where(hit[..., None], albedo, 0.0)
    return SurfaceHit(
        distance,
        point,
        normal.astype(directions.dtype),
        albedo.astype(directions.dtype),
        jnp.where(hit, best, -1).astype(jnp.int32),
    )


def occluded(
    scene: Scene, points: Float[Array, "*batch 3"], targets: Float[Array, "*#batch 3"]
) -> Bool[Array, "*batch"]:
    """Whether anything in the scene blocks the segment from each point to its target (a shadow ray).

    Rays start a little off the surface (``1e-5`` m) so a surface never shadows itself.
    """
    targets = jnp.broadcast_to(targets, points.shape)
    delta = targets - points
    length = jnp.sqrt(dot3(delta, delta))
    direction = delta / length[..., None]
    start = points + 1e-5 * direction
    ts = jnp.stack([p.intersect(start, direction)[0] for p in scene])
    return jnp.any(ts < (length - 2e-5)[None], axis=0)
