"""How the calibrations parameterise the models they fit, and what they call each parameter.

A fit's shared parameters are a pytree of models (a :class:`~diffprocam.models.Camera`, a
:class:`~diffprocam.models.Projector`, a pose), its per-view parameters a batched pose. A rotation
matrix has nine entries for three degrees of freedom, so a pose is optimised as OpenCV's ``(rvec, t)``
(:class:`PoseParameters`) and turned into a :class:`~diffprocam.models.RigidTransform` inside the
residuals. A camera's skew is zero in OpenCV's model, which these fits estimate, so it is split off as a
constant (:func:`split_skew`) rather than carried as a masked parameter.

Parameter names come from the pytree paths (:func:`parameter_names`): a field's name, dotted below its
parent's (``camera.fx``), and OpenCV's names for the elements of ``dist`` (``k1, k2, p1, p2, k3, …``),
``rvec`` (``rx, ry, rz``) and ``t`` (``tx, ty, tz``). They are the names calibration files use.
"""

import equinox as eqx
import jax
import numpy as np
from jaxtyping import Array, Float, PyTree

from ..models import Camera, RigidTransform, so3_exp

_ELEMENT_NAMES = {
    "dist": ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
    "rvec": ("rx", "ry", "rz"),
    "t": ("tx", "ty", "tz"),
}


class PoseParameters(eqx.Module):
    """A rigid transform ``p ↦ R(rvec) p + t`` by its minimal parameters, batched along leading axes.

    **Fields:** ``rvec``: axis-angle rotation (OpenCV's ``rvec``), ``(*batch, 3)``; ``t``: translation in
    metres, ``(*batch, 3)``. NumPy fields stay NumPy, so that a fit's starting point goes to the jitted
    solver without an eager device copy.
    """

    rvec: Float[Array, "*batch 3"]
    t: Float[Array, "*batch 3"]

    @classmethod
    def from_vector(cls, pose: Float[np.ndarray, "*batch 6"]) -> "PoseParameters":
        """From ``(rvec, t)`` stacked in one array, as OpenCV's calibration results are."""
        return cls(pose[..., :3], pose[..., 3:])

    def vector(self) -> Float[np.ndarray, "*batch 6"]:
        """``(rvec, t)`` stacked, the inverse of :meth:`from_vector`."""
        return np.concatenate([np.asarray(self.rvec), np.asarray(self.t)], axis=-1)

    def transform(self) -> RigidTransform:
        """The :class:`~diffprocam.models.RigidTransform` these parameters describe."""
        return RigidTransform(so3_exp(self.rvec), self.t)


def split_skew(models: PyTree) -> tuple[PyTree, PyTree]:
    """``eqx.partition`` of ``models`` into the parameters a calibration estimates and its constants,
    the skew of every :class:`~diffprocam.models.Camera` in it; ``eqx.combine`` undoes it."""

    def spec(node):
        if isinstance(node, Camera):
            return eqx.tree_at(lambda c: c.skew, jax.tree_util.tree_map(lambda _: True, node), False)
        return True

    is_camera = lambda node: isinstance(node, Camera)  # noqa: E731
    return eqx.partition(models, jax.tree_util.tree_map(spec, models, is_leaf=is_camera))


def parameter_names(parameters: PyTree) -> tuple[str, ...]:
    """One name per element of ``ravel_pytree(parameters)``, in its order, from the pytree paths.

    >>> import numpy as np
    >>> parameter_names({"T": PoseParameters(np.zeros(3), np.zeros(3))})
    ('T.rx', 'T.ry', 'T.rz', 'T.tx', 'T.ty', 'T.tz')
    """
    names = []
    for path, leaf in jax.tree_util.tree_flatten_with_path(parameters)[0]:
        name = jax.tree_util.keystr(path, simple=True, separator=".")
        if np.ndim(leaf) == 0:
            names.append(name)
            continue
        parent, _, field = name.rpartition(".")
        prefix = f"{parent}." if parent else ""
        elements = _ELEMENT_NAMES.get(field, ())
        for i in range(int(np.size(leaf))):
            names.append(prefix + elements[i] if i < len(elements) else f"{name}[{i}]")
    return tuple(names)
