"""File formats: diffprocam's JSON files (DESIGN §2), OpenCV FileStorage and ROS ``camera_info``.

``load(path)`` reads any of them and ``save(obj, path)`` writes atomically; every problem with a file's
contents is a :class:`FileFormatError` that names the file, the field and what was expected.
"""

from .calibration import Calibration as Calibration
from .direct import DirectCalibration as DirectCalibration
from .errors import FileFormatError as FileFormatError
from .ofx_kinect_projector import read_ofx_kinect_projector as read_ofx_kinect_projector
from .opencv_storage import read_opencv as read_opencv
from .registry import FORMATS as FORMATS
from .registry import TARGETS as TARGETS
from .registry import load as load
from .registry import save as save
from .registry import target_for as target_for
from .roomalive import read_roomalive_ensemble as read_roomalive_ensemble
from .ros_camera_info import read_ros_camera_info as read_ros_camera_info
from .trifocal import TrifocalCalibration as TrifocalCalibration
