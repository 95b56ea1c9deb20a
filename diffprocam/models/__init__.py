"""Geometric models: cameras, projectors, rigid transforms, the direct depth→projector matrix, the trifocal
tensor. Pure JAX (and the NumPy parameter records files are read into, :class:`DeviceParameters`);
imports nothing else of ours but the lazy-export helper."""

from .._lazy import lazy_exports

# public name -> the module that defines it, imported on first use
_EXPORTS = {
    "Camera": "._camera",
    "InvalidModelError": "._device_parameters",
    "DeviceParameters": "._device_parameters",
    "Projector": "._camera",
    "device_model": "._camera",
    "DirectMatrix": "._direct",
    "distort_normalized": "._distortion",
    "undistort_normalized": "._distortion",
    "hat": "._lie",
    "se3_exp": "._lie",
    "se3_log": "._lie",
    "so3_exp": "._lie",
    "so3_log": "._lie",
    "ProcamRig": "._rig",
    "as_jax_array": "._torch_interop",
    "as_numpy_array": "._torch_interop",
    "from_torch": "._torch_interop",
    "is_torch_tensor": "._torch_interop",
    "to_torch": "._torch_interop",
    "RigidTransform": "._transform",
    "cameras_from_trifocal": "._trifocal",
    "epipoles_from_trifocal": "._trifocal",
    "fundamental_from_trifocal": "._trifocal",
    "line_line_line_residual": "._trifocal",
    "point_line_point_residual": "._trifocal",
    "point_point_point_residual": "._trifocal",
    "transfer_point": "._trifocal",
    "trifocal_from_cameras": "._trifocal",
    "trifocal_from_canonical_cameras": "._trifocal",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
