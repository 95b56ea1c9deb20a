"""Pipelines: the workflows a user runs, as library functions over files and arrays.

Each pipeline is the one implementation that the command line, the live runtime, the demo, the benchmarks
and the experiments call: it reads the inputs, composes the layers below (structured light, boards,
fitting, the simulator, file formats) and returns the object that :func:`diffprocam.save` writes. Long
pipelines report progress through an optional ``progress(text)`` callback; they never print.
"""

from ._calibrate_camera import BoardImagesError as BoardImagesError
from ._calibrate_camera import calibrate_camera as calibrate_camera
from ._calibrate_procam import auto_window as auto_window
from ._calibrate_procam import calibrate_procam as calibrate_procam
from ._capture_import import CAPTURE_LAYOUTS as CAPTURE_LAYOUTS
from ._capture_import import CaptureImportError as CaptureImportError
from ._capture_import import import_capture as import_capture
from ._capture_import import import_opencv_graycode as import_opencv_graycode
from ._decode import CaptureError as CaptureError
from ._decode import ViewDecoding as ViewDecoding
from ._decode import decode_capture as decode_capture
from ._decode import decode_view as decode_view
from ._decode import decode_view_images as decode_view_images
from ._errors import SettingError as SettingError
from ._fit_direct import fit_direct as fit_direct
from ._fit_trifocal import fit_trifocal as fit_trifocal
from ._images import CaptureImageError as CaptureImageError
from ._images import read_grey as read_grey
from ._images import read_view_images as read_view_images
from ._procam_figures import next_pose_figure_path as next_pose_figure_path
from ._procam_figures import procam_figure_paths as procam_figure_paths
from ._procam_figures import write_procam_figures as write_procam_figures
from ._refine import FrameError as FrameError
from ._refine import RefineFrame as RefineFrame
from ._refine import read_frames as read_frames
from ._refine import refine as refine
from ._refine import simulate_refine_frames as simulate_refine_frames
from ._refine import static_depth as static_depth
from ._refine import write_frames as write_frames
from ._simulate import simulate_procam_capture as simulate_procam_capture
from ._simulate import simulate_rgbd_sequence as simulate_rgbd_sequence
from ._simulate_follow import FollowRun as FollowRun
from ._simulate_follow import run_follow as run_follow
from ._simulate_follow import simulate_follow as simulate_follow
from ._spotlight import InvalidTrifocalError as InvalidTrifocalError
from ._spotlight import ServoRun as ServoRun
from ._spotlight import SpotlightResult as SpotlightResult
from ._spotlight import SpotlightScore as SpotlightScore
from ._spotlight import check_trifocal as check_trifocal
from ._spotlight import random_servo_starts as random_servo_starts
from ._spotlight import score_overlay as score_overlay
from ._spotlight import score_spotlights as score_spotlights
from ._spotlight import simulate_grasp_servoing as simulate_grasp_servoing
from ._spotlight import spotlight as spotlight
from ._spotlight import spotlight_simulated_scene as spotlight_simulated_scene
from ._spotlight import stereo_scene_cameras as stereo_scene_cameras
from ._spotlight import stereo_scene_trifocal as stereo_scene_trifocal
from ._touch import RecordingError as RecordingError
from ._touch import SimulatedTouch as SimulatedTouch
from ._touch import TouchInterface as TouchInterface
from ._touch import TouchScore as TouchScore
from ._touch import detect_touches as detect_touches
from ._touch import evaluate_touches as evaluate_touches
from ._touch import read_depth_recording as read_depth_recording
from ._touch import simulate_touch as simulate_touch
from ._touch import touch_interface as touch_interface
from ._touch import touch_record as touch_record
from ._track_person import person_json as person_json
from ._track_person import score_person_tracks as score_person_tracks
from ._track_person import simulated_person_frames as simulated_person_frames
from ._track_person import track_person as track_person
