"""Perception: what the robot sees of its user and its world, from depth and colour images.

The projection surface and the touches on it, the person a mobile robot follows, and the salient objects
a stereo rig spotlights and matches between its cameras. Functions over arrays and the model pytrees;
nothing here opens a device or starts a thread (``runtime`` does). Each capability is a private module
behind this face.
"""

from ._fingertips import Fingertip as Fingertip
from ._fingertips import find_fingertips as find_fingertips
from ._stations import StationPose as StationPose
from ._stations import aruco_dictionary as aruco_dictionary
from ._stations import station_in_robot as station_in_robot
from ._stations import station_pose as station_pose
from ._surface import NoSurfaceError as NoSurfaceError
from ._surface import Surface as Surface
from ._surface import fit_surface as fit_surface
from ._surface import pixel_rays as pixel_rays
from ._touch import STATUSES as STATUSES
from ._touch import Touch as Touch
from ._touch import TouchDetector as TouchDetector
from ._touch import TouchFrame as TouchFrame
from ._touch import TouchSettings as TouchSettings
from ._touch_colour import ColourTouchDetector as ColourTouchDetector
from ._ui_drawing import FingerDrawing as FingerDrawing
from ._ui_sections import SectionEvents as SectionEvents
from ._ui_sections import UiLayout as UiLayout
from ._ui_sections import UiSection as UiSection
