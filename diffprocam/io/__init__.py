"""File formats: diffprocam's JSON files (DESIGN §2), OpenCV FileStorage and ROS ``camera_info``.

``load(path)`` reads any of them and ``save(obj, path)`` writes atomically; every problem with a file's
contents is a :class:`FileFormatError` that names the file, the field and what was expected.
"""

from ._calibration import Calibration as Calibration
from ._direct import DirectCalibration as DirectCalibration
from ._errors import FileFormatError as FileFormatError
from ._ofx_kinect_projector import read_ofx_kinect_projector as read_ofx_kinect_projector
from ._opencv_storage import read_opencv as read_opencv
from ._registry import FORMATS as FORMATS
from ._registry import TARGETS as TARGETS
from ._registry import load as load
from ._registry import save as save
from ._registry import target_for as target_for
from ._roomalive import read_roomalive_ensemble as read_roomalive_ensemble
from ._ros_camera_info import read_ros_camera_info as read_ros_camera_info
from ._trifocal import TrifocalCalibration as TrifocalCalibration
