"""Fitting: normalised linear solvers, block-structured Levenberg–Marquardt on optimistix, robust
losses, RANSAC, uncertainty, and the calibrations built on them (camera, direct depth→projector matrix,
projector–camera rig, trifocal tensor). float64 throughout: enable x64 before calling.

The calibrations fit the models themselves: a fit's parameters are a pytree of
:class:`~diffprocam.models.Camera`, :class:`~diffprocam.models.Projector` and poses, the free ones
given by a pytree mask, and the residuals call the models' ``project``/``unproject``. The modules
behind this face are private; what users call is re-exported here."""

from ._camera_calibration import INTRINSIC_NAMES as INTRINSIC_NAMES
from ._camera_calibration import CameraCalibration as CameraCalibration
from ._camera_calibration import CameraModelOptions as CameraModelOptions
from ._camera_calibration import calibrate_camera as calibrate_camera
from ._direct import DirectFit as DirectFit
from ._direct import fit_direct_matrix as fit_direct_matrix
from ._homography import HomographyFit as HomographyFit
from ._homography import fit_homography as fit_homography
from ._linear import CollinearPointsError as CollinearPointsError
from ._linear import CoplanarPointsError as CoplanarPointsError
from ._linear import FitInputError as FitInputError
from ._linear import IllConditionedWarning as IllConditionedWarning
from ._linear import InsufficientDepthRangeError as InsufficientDepthRangeError
from ._linear import NonFiniteInputError as NonFiniteInputError
from ._linear import ShapeMismatchError as ShapeMismatchError
from ._linear import TooFewPointsError as TooFewPointsError
from ._linear import affine_direct_matrix as affine_direct_matrix
from ._linear import direct_matrix_dlt as direct_matrix_dlt
from ._linear import direct_matrix_two_subset as direct_matrix_two_subset
from ._linear import homography_dlt as homography_dlt
from ._linear import projection_dlt as projection_dlt
from ._linear import projection_two_subset as projection_two_subset
from ._lm import BlockLevenbergMarquardt as BlockLevenbergMarquardt
from ._lm import BlockProblem as BlockProblem
from ._lm import LeastSquaresResult as LeastSquaresResult
from ._lm import make_block_problem as make_block_problem
from ._lm import solve_block_least_squares as solve_block_least_squares
from ._model_selection import DISTORTION_MODELS as DISTORTION_MODELS
from ._model_selection import ModelSelection as ModelSelection
from ._model_selection import select_distortion as select_distortion
from ._next_best_pose import NextBestPose as NextBestPose
from ._next_best_pose import next_best_pose as next_best_pose
from ._parameters import PoseParameters as PoseParameters
from ._parameters import parameter_names as parameter_names
from ._photometric_refine import LevelReport as LevelReport
from ._photometric_refine import PhotometricOptions as PhotometricOptions
from ._photometric_refine import PhotometricRefinement as PhotometricRefinement
from ._photometric_refine import eliminate_affine as eliminate_affine
from ._photometric_refine import photometric_parameter_names as photometric_parameter_names
from ._photometric_refine import refine_photometric as refine_photometric
from ._procam import PARAMETER_NAMES as PARAMETER_NAMES
from ._procam import ProcamCalibration as ProcamCalibration
from ._procam import ProcamOptions as ProcamOptions
from ._procam import WeakGeometryWarning as WeakGeometryWarning
from ._procam import calibrate_procam as calibrate_procam
from ._procam import check_procam_camera as check_procam_camera
from ._procam import cross_validate as cross_validate
from ._procam import projector_uncertainty_map as projector_uncertainty_map
from ._procam_corners import ProjectorCorners as ProjectorCorners
from ._procam_corners import projector_corners as projector_corners
from ._procam_dense import DensePoints as DensePoints
from ._procam_dense import dense_board_points as dense_board_points
from ._procam_xjunction import default_half_window as default_half_window
from ._procam_xjunction import refine_chessboard_corners as refine_chessboard_corners
from ._ransac import RansacFailedError as RansacFailedError
from ._ransac import RansacResult as RansacResult
from ._ransac import ransac as ransac
from ._robust import AbstractLoss as AbstractLoss
from ._robust import CauchyLoss as CauchyLoss
from ._robust import HuberLoss as HuberLoss
from ._robust import TrivialLoss as TrivialLoss
from ._trifocal import TRIFOCAL_METHODS as TRIFOCAL_METHODS
from ._trifocal import TrifocalFit as TrifocalFit
from ._trifocal import fit_trifocal as fit_trifocal
from ._trifocal import fit_trifocal_algebraic as fit_trifocal_algebraic
from ._trifocal import fit_trifocal_gold_standard as fit_trifocal_gold_standard
from ._trifocal import fit_trifocal_linear as fit_trifocal_linear
from ._trifocal import ransac_trifocal as ransac_trifocal
from ._trifocal import trifocal_reprojection_residuals as trifocal_reprojection_residuals
from ._trifocal_rig import Ellipse as Ellipse
from ._trifocal_rig import TrifocalRig as TrifocalRig
from ._trifocal_rig import calibrate_trifocal_rig as calibrate_trifocal_rig
from ._trifocal_rig import fit_ellipse as fit_ellipse
from ._trifocal_rig import spotlight_ellipse as spotlight_ellipse
from ._uncertainty import CrossValidationDifference as CrossValidationDifference
from ._uncertainty import UncertaintyMaps as UncertaintyMaps
from ._uncertainty import cross_validation_difference as cross_validation_difference
from ._uncertainty import mapping_uncertainty_maps as mapping_uncertainty_maps
from ._uncertainty import monte_carlo_procam as monte_carlo_procam
from ._zhang import DegenerateViewsError as DegenerateViewsError
