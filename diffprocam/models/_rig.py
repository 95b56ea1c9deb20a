"""A projector–camera rig: the two devices and the pose between them."""

import equinox as eqx

from ._camera import Camera, Projector
from ._transform import RigidTransform


class ProcamRig(eqx.Module):
    """A camera, a projector and ``T_projector_camera`` (camera-frame points → projector frame).

    **Fields:** ``camera``; ``projector``; ``T_projector_camera``: a :class:`RigidTransform`.
    """

    camera: Camera
    projector: Projector
    T_projector_camera: RigidTransform

    def projector_pixel_of_camera_point(self, points_camera):
        """Projector pixel lighting each camera-frame 3-D point, ``(*batch, 3) → (*batch, 2)``."""
        return self.projector.project(self.T_projector_camera.apply(points_camera))
