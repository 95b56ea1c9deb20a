# --- helper "direct": linear solvers, RANSAC, homography and direct-matrix fits
from .direct import DirectFit as DirectFit
from .direct import fit_direct_matrix as fit_direct_matrix
from .homography import HomographyFit as HomographyFit
from .homography import fit_homography as fit_homography
from .linear import CollinearPointsError as CollinearPointsError
from .linear import CoplanarPointsError as CoplanarPointsError
from .linear import FitInputError as FitInputError
from .linear import IllConditionedWarning as IllConditionedWarning
from .linear import InsufficientDepthRangeError as InsufficientDepthRangeError
from .linear import NonFiniteInputError as NonFiniteInputError
from .linear import ShapeMismatchError as ShapeMismatchError
from .linear import TooFewPointsError as TooFewPointsError
from .linear import affine_direct_matrix as affine_direct_matrix
from .linear import direct_matrix_dlt as direct_matrix_dlt
from .linear import direct_matrix_two_subset as direct_matrix_two_subset
from .linear import hartley_normalization as hartley_normalization
from .linear import homography_dlt as homography_dlt
from .linear import projection_dlt as projection_dlt
from .linear import projection_two_subset as projection_two_subset
from .ransac import RansacFailedError as RansacFailedError
from .ransac import RansacResult as RansacResult
from .ransac import ransac as ransac
# --- end helper "direct"
# --- helper "trifocal": trifocal tensor estimation (H&Z ch. 16)
from .trifocal import TRIFOCAL_METHODS as TRIFOCAL_METHODS
from .trifocal import TrifocalFit as TrifocalFit
from .trifocal import fit_trifocal as fit_trifocal
from .trifocal import fit_trifocal_algebraic as fit_trifocal_algebraic
from .trifocal import fit_trifocal_gold_standard as fit_trifocal_gold_standard
from .trifocal import fit_trifocal_linear as fit_trifocal_linear
from .trifocal import ransac_trifocal as ransac_trifocal
from .trifocal import trifocal_reprojection_residuals as trifocal_reprojection_residuals
from .trifocal_rig import Ellipse as Ellipse
from .trifocal_rig import TrifocalRig as TrifocalRig
from .trifocal_rig import calibrate_trifocal_rig as calibrate_trifocal_rig
from .trifocal_rig import fit_ellipse as fit_ellipse
from .trifocal_rig import spotlight_ellipse as spotlight_ellipse
# --- end helper "trifocal"
# --- helper "lm": block Levenberg–Marquardt, robust losses, camera calibration
from .camera_calibration import INTRINSIC_NAMES as INTRINSIC_NAMES
from .camera_calibration import CameraCalibration as CameraCalibration
from .camera_calibration import CameraModelOptions as CameraModelOptions
from .camera_calibration import calibrate_camera as calibrate_camera
from .lm import BlockDampedNewtonDescent as BlockDampedNewtonDescent
from .lm import BlockLevenbergMarquardt as BlockLevenbergMarquardt
from .lm import BlockProblem as BlockProblem
from .lm import LeastSquaresResult as LeastSquaresResult
from .lm import NormalEquations as NormalEquations
from .lm import make_block_problem as make_block_problem
from .lm import normal_equations as normal_equations
from .lm import solve_block_least_squares as solve_block_least_squares
from .robust import AbstractLoss as AbstractLoss
from .robust import CauchyLoss as CauchyLoss
from .robust import HuberLoss as HuberLoss
from .robust import TrivialLoss as TrivialLoss
from .zhang import DegenerateViewsError as DegenerateViewsError
from .zhang import intrinsics_from_homographies as intrinsics_from_homographies
from .zhang import pose_from_homography as pose_from_homography
# --- end helper "lm"
# --- helper "procam": projector-camera calibration
from .procam import ProcamCalibration as ProcamCalibration
from .procam import ProcamOptions as ProcamOptions
from .procam import WeakGeometryWarning as WeakGeometryWarning
from .procam import calibrate_procam as calibrate_procam
from .procam import cross_validate as cross_validate
from .procam import projector_uncertainty_map as projector_uncertainty_map
from .procam_corners import ProjectorCorners as ProjectorCorners
from .procam_corners import projector_corners as projector_corners
# --- end helper "procam"
