"""Perception: what the robot sees of its user and its world, from depth and colour images.

The projection surface and the touches on it, the person a mobile robot follows, and the salient objects
a stereo rig spotlights and matches between its cameras. Functions over arrays and the model pytrees;
nothing here opens a device or starts a thread (``runtime`` does). Each capability is a private module
behind this face.
"""

from ._disparity import StripeDisparity as StripeDisparity
from ._disparity import remove_background as remove_background
from ._disparity import stripe_disparity as stripe_disparity
from ._fingertips import Fingertip as Fingertip
from ._fingertips import find_fingertips as find_fingertips
from ._person import BodyShape as BodyShape
from ._person import PersonTrack as PersonTrack
from ._person import PersonTracker as PersonTracker
from ._person import PersonTrackerConfig as PersonTrackerConfig
from ._person import body_shape as body_shape
from ._person import grow_region as grow_region
from ._person import histogram_threshold as histogram_threshold
from ._person import level_rotation as level_rotation
from ._person import mounting_rotation as mounting_rotation
from ._person import seed_point as seed_point
from ._person import shape_failure as shape_failure
from ._person import tolerance_depth as tolerance_depth
from ._person_clusters import ClusterPersonDetector as ClusterPersonDetector
from ._person_kalman import ConstantVelocityKalman as ConstantVelocityKalman
from ._saliency import SaliencyMaps as SaliencyMaps
from ._saliency import information_weight as information_weight
from ._saliency import itti_koch_saliency as itti_koch_saliency
from ._saliency import itti_normalise as itti_normalise
from ._saliency import salient_candidates as salient_candidates
from ._segmentation import DepthColourSegmenter as DepthColourSegmenter
from ._segmentation import ModelSegmenter as ModelSegmenter
from ._segmentation import chromaticity_image as chromaticity_image
from ._segmentation import masks_to_projector as masks_to_projector
from ._spotlight import SpotCheck as SpotCheck
from ._spotlight import SpotlightCycle as SpotlightCycle
from ._spotlight import SpotlitObject as SpotlitObject
from ._spotlight import check_spot as check_spot
from ._spotlight import ellipse_pattern as ellipse_pattern
from ._spotlight import region_coverage as region_coverage
from ._spotlight import spot_pattern as spot_pattern
from ._spotlight import spotlight_candidates as spotlight_candidates
from ._spotlight import spotlight_salient_objects as spotlight_salient_objects
from ._stations import StationPose as StationPose
from ._stations import aruco_dictionary as aruco_dictionary
from ._stations import refine_marker_corners as refine_marker_corners
from ._stations import station_in_robot as station_in_robot
from ._stations import station_pose as station_pose
from ._stereo_matching import Candidate as Candidate
from ._stereo_matching import MatchingThresholds as MatchingThresholds
from ._stereo_matching import epipolar_distance as epipolar_distance
from ._stereo_matching import hu_similarity as hu_similarity
from ._stereo_matching import match_candidates as match_candidates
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
from ._ui_sections import parse_grid as parse_grid
