"""Geometric models: cameras, projectors, rigid transforms, the direct depth→projector matrix, the trifocal
tensor. Pure JAX; imports nothing else of ours."""

from ._camera import Camera as Camera
from ._camera import InvalidModelError as InvalidModelError
from ._camera import Projector as Projector
from ._direct import DirectMatrix as DirectMatrix
from ._distortion import distort_normalized as distort_normalized
from ._distortion import undistort_normalized as undistort_normalized
from ._lie import hat as hat
from ._lie import se3_exp as se3_exp
from ._lie import se3_log as se3_log
from ._lie import so3_exp as so3_exp
from ._lie import so3_log as so3_log
from ._rig import ProcamRig as ProcamRig
from ._torch_interop import as_jax_array as as_jax_array
from ._torch_interop import as_numpy_array as as_numpy_array
from ._torch_interop import from_torch as from_torch
from ._torch_interop import is_torch_tensor as is_torch_tensor
from ._torch_interop import to_torch as to_torch
from ._transform import RigidTransform as RigidTransform
from ._trifocal import cameras_from_trifocal as cameras_from_trifocal
from ._trifocal import epipoles_from_trifocal as epipoles_from_trifocal
from ._trifocal import fundamental_from_trifocal as fundamental_from_trifocal
from ._trifocal import line_line_line_residual as line_line_line_residual
from ._trifocal import point_line_point_residual as point_line_point_residual
from ._trifocal import point_point_point_residual as point_point_point_residual
from ._trifocal import transfer_point as transfer_point
from ._trifocal import trifocal_from_cameras as trifocal_from_cameras
from ._trifocal import trifocal_from_canonical_cameras as trifocal_from_canonical_cameras
