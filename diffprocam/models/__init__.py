"""Geometric models: cameras, projectors, rigid transforms, the direct depth→projector matrix, the trifocal
tensor. Pure JAX; imports nothing else of ours."""

from . import trifocal as trifocal
from .camera import Camera as Camera
from .camera import InvalidModelError as InvalidModelError
from .camera import Projector as Projector
from .direct import DirectMatrix as DirectMatrix
from .distortion import distort_normalized as distort_normalized
from .distortion import undistort_normalized as undistort_normalized
from .lie import hat as hat
from .lie import se3_exp as se3_exp
from .lie import se3_log as se3_log
from .lie import so3_exp as so3_exp
from .lie import so3_log as so3_log
from .rig import ProcamRig as ProcamRig
from .transform import RigidTransform as RigidTransform
