"""Rendering for the projector: the depth-driven forward warp (a hard, occlusion-aware mesh rasteriser
and a differentiable soft splat) and keystone correction.

Pure functions over :mod:`diffprocam.models`; nothing here touches files or threads.
"""

from ._keystone import ProjectionArea as ProjectionArea
from ._keystone import find_projection_area as find_projection_area
from ._keystone import keystone_homography as keystone_homography
from ._keystone import keystone_warp as keystone_warp
from ._mesh_raster import rasterize_depth_mesh as rasterize_depth_mesh
from ._photometric import blurred_content as blurred_content
from ._photometric import projector_light as projector_light
from ._photometric import projector_mapping_error as projector_mapping_error
from ._photometric import projector_visibility as projector_visibility
from ._photometric import sample_content as sample_content
from ._soft_warp import soft_forward_warp as soft_forward_warp
from ._warp import DepthSizeError as DepthSizeError
from ._warp import Warper as Warper
from ._warp import camera_to_projector_mapping as camera_to_projector_mapping
from ._warp import compile_warp as compile_warp
from ._warp import forward_warp_lookup as forward_warp_lookup
