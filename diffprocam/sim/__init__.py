"""The simulator: scenes, ray casting, a projector–camera imaging model, depth-camera noise, rigs.

The embedded default when no hardware is present: it renders what a camera sees of projected patterns
(with lens blur, sensor noise, shadows and inter-reflection-free shading) and what a depth camera measures,
for the rigs that :mod:`diffprocam.models` describes. Pure JAX, float32 by default; nothing here touches
files.
"""

from ._depth import ROOM_LIGHT_MODEL as ROOM_LIGHT_MODEL
from ._depth import DepthRender as DepthRender
from ._depth import KinectNoise as KinectNoise
from ._depth import RgbdFrame as RgbdFrame
from ._depth import depth_edges as depth_edges
from ._depth import depth_to_millimetres as depth_to_millimetres
from ._depth import kinect_depth_sigma as kinect_depth_sigma
from ._depth import render_depth as render_depth
from ._depth import render_rgbd_frame as render_rgbd_frame
from ._depth import simulate_depth_measurement as simulate_depth_measurement
from ._hands import HAND_STATES as HAND_STATES
from ._hands import Capsule as Capsule
from ._hands import HandPose as HandPose
from ._hands import HandRenderer as HandRenderer
from ._hands import HandTruth as HandTruth
from ._hands import SurfacePlane as SurfacePlane
from ._hands import TouchSequence as TouchSequence
from ._hands import simulate_touch_sequence as simulate_touch_sequence
from ._imaging import DEFAULT_MODEL as DEFAULT_MODEL
from ._imaging import ImagingModel as ImagingModel
from ._imaging import LitSurface as LitSurface
from ._imaging import ProcamGeometry as ProcamGeometry
from ._imaging import add_sensor_noise as add_sensor_noise
from ._imaging import bilinear_sample as bilinear_sample
from ._imaging import camera_rays as camera_rays
from ._imaging import capture as capture
from ._imaging import gaussian_blur as gaussian_blur
from ._imaging import quantize as quantize
from ._imaging import render_procam as render_procam
from ._imaging import shade as shade
from ._imaging import trace_geometry as trace_geometry
from ._imaging import trace_procam_geometry as trace_procam_geometry
from ._lens_rigs import LENS_RIGS as LENS_RIGS
from ._lens_rigs import lens_procam_rig as lens_procam_rig
from ._motion import MovingScene as MovingScene
from ._rigs import RgbdRig as RgbdRig
from ._rigs import board_scene as board_scene
from ._rigs import default_procam_rig as default_procam_rig
from ._rigs import default_rgbd_rig as default_rgbd_rig
from ._rigs import sample_board_poses as sample_board_poses
from ._rigs import scale_camera as scale_camera
from ._scene import Box as Box
from ._scene import Chessboard as Chessboard
from ._scene import Cylinder as Cylinder
from ._scene import Plane as Plane
from ._scene import Scene as Scene
from ._scene import Sphere as Sphere
from ._scene import SurfaceHit as SurfaceHit
from ._scene import cast_rays as cast_rays
from ._scene import occluded as occluded
from ._stereo_rigs import STEREO_ROOM_MODEL as STEREO_ROOM_MODEL
from ._stereo_rigs import StereoProcamRig as StereoProcamRig
from ._stereo_rigs import capture_stereo as capture_stereo
from ._stereo_rigs import default_stereo_procam_rig as default_stereo_procam_rig
from ._stereo_rigs import projector_points_on_plane as projector_points_on_plane
from ._stereo_rigs import sample_plane_poses as sample_plane_poses
from ._stereo_rigs import stereo_camera_rays as stereo_camera_rays
from ._stereo_rigs import trace_stereo_geometry as trace_stereo_geometry
