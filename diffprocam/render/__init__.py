"""Rendering: the projector–camera simulator, structured-light patterns and their decoding.

Pure JAX, float32 by default; nothing here touches files (``diffprocam.cli`` writes the images).
"""

from .depth import ROOM_LIGHT_MODEL as ROOM_LIGHT_MODEL
from .depth import DepthRender as DepthRender
from .depth import KinectNoise as KinectNoise
from .depth import RgbdFrame as RgbdFrame
from .depth import depth_edges as depth_edges
from .depth import depth_to_millimetres as depth_to_millimetres
from .depth import kinect_depth_sigma as kinect_depth_sigma
from .depth import render_depth as render_depth
from .depth import render_rgbd_frame as render_rgbd_frame
from .depth import simulate_depth_measurement as simulate_depth_measurement
from .imaging import DEFAULT_MODEL as DEFAULT_MODEL
from .imaging import ImagingModel as ImagingModel
from .imaging import LitSurface as LitSurface
from .imaging import ProcamGeometry as ProcamGeometry
from .imaging import add_sensor_noise as add_sensor_noise
from .imaging import bilinear_sample as bilinear_sample
from .imaging import camera_rays as camera_rays
from .imaging import capture as capture
from .imaging import gaussian_blur as gaussian_blur
from .imaging import quantize as quantize
from .imaging import render_procam as render_procam
from .imaging import shade as shade
from .imaging import trace_geometry as trace_geometry
from .imaging import trace_procam_geometry as trace_procam_geometry
from .keystone import ProjectionArea as ProjectionArea
from .keystone import find_projection_area as find_projection_area
from .keystone import keystone_homography as keystone_homography
from .keystone import keystone_warp as keystone_warp
from .motion import MovingScene as MovingScene
from .patterns import GrayDecoding as GrayDecoding
from .patterns import decode_gray as decode_gray
from .patterns import gray_code_bits as gray_code_bits
from .patterns import gray_code_patterns as gray_code_patterns
from .rigs import RgbdRig as RgbdRig
from .rigs import board_scene as board_scene
from .rigs import default_procam_rig as default_procam_rig
from .rigs import default_rgbd_rig as default_rgbd_rig
from .rigs import sample_board_poses as sample_board_poses
from .rigs import scale_camera as scale_camera
from .scene import Box as Box
from .scene import Chessboard as Chessboard
from .scene import Cylinder as Cylinder
from .scene import Plane as Plane
from .scene import Scene as Scene
from .scene import Sphere as Sphere
from .scene import SurfaceHit as SurfaceHit
from .scene import board_object_points as board_object_points
from .scene import cast_rays as cast_rays
from .scene import occluded as occluded
from .soft_warp import soft_forward_warp as soft_forward_warp
from .warp import Warper as Warper
from .warp import camera_to_projector_mapping as camera_to_projector_mapping
from .warp import forward_warp_lookup as forward_warp_lookup
