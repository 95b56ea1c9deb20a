"""Calibrating a camera + projector rig from a structured-light capture set.

Per view: chessboard corners in the white image (:func:`diffprocam.boards.detect_chessboard`, then the
blurred X-junction fit of :func:`diffprocam.fit.refine_chessboard_corners`, which removes cornerSubPix's
bias), Gray-code decoding refined by phase shift where the capture has it (:func:`decode_view`), the
projector pixels of the corners by local homographies with RANSAC
(:func:`diffprocam.fit.projector_corners`), optionally dense board points
(:func:`diffprocam.fit.dense_board_points`); then one joint bundle adjustment of both devices and every
board pose (:func:`diffprocam.fit.calibrate_procam`) with each device's distortion model chosen from
the data (:mod:`diffprocam.fit._model_selection`), its covariance, and the projector-space uncertainty
of the camera pixel + depth → projector pixel mapping at three depths
(:func:`diffprocam.fit.mapping_uncertainty_maps`). On request, the leave-one-view-out error and the
mapping difference of two calibrations from disjoint halves of the views against their uncertainties
(:func:`diffprocam.fit.cross_validation_difference`), and where to hold the board next
(:func:`diffprocam.fit.next_best_pose`).
"""

import pathlib
import warnings
from collections.abc import Callable

import cv2
import numpy as np

from ..boards import Board, BoardSpecError, chessboard_object_points, detect_chessboard
from ..fit import (
    PARAMETER_NAMES,
    ProcamOptions,
    check_procam_camera,
    cross_validate,
    cross_validation_difference,
    default_half_window,
    dense_board_points,
    mapping_uncertainty_maps,
    next_best_pose,
    projector_corners,
    refine_chessboard_corners,
)
from ..fit import calibrate_procam as bundle_adjust_procam
from ..io import Calibration, load
from ..models import Camera
from ..structured_light import CaptureManifest
from ._decode import CaptureError, decode_view
from ._procam_figures import write_procam_figures

CORNER_METHODS = ("xjunction", "subpix")


def auto_window(corner_sets, inner_corners: tuple[int, int]) -> int:
    """Half-window of the local homographies: 1.1 × the median corner spacing (camera px), 6–48.

    The board is a plane, so the camera→projector map is a homography over it up to the lenses'
    distortion: a window of about two squares across averages many decoded pixels while distortion stays
    negligible inside it. One size for all views keeps one compiled program."""
    nx = inner_corners[0]
    spacing = [np.median(np.linalg.norm(np.diff(c.reshape(-1, nx, 2), axis=1), axis=-1)) for c in corner_sets]
    return int(np.clip(round(1.1 * float(np.median(spacing))), 6, 48))


def _board(manifest: CaptureManifest) -> tuple[tuple[int, int], float]:
    board = manifest.board
    if board.get("kind") != "chessboard" or "inner_corners" not in board or "square_m" not in board:
        raise CaptureError("capture.json: board: expected a chessboard with inner_corners and square_m")
    try:  # a board a calibration can use, in metres (Board's checks: a 25 "m" square is 25 mm)
        checked = Board("chessboard", int(board["inner_corners"][0]), int(board["inner_corners"][1]),
                        float(board["square_m"]))  # fmt: skip
    except BoardSpecError as error:
        raise CaptureError(f"capture.json: board: {error}") from None
    return checked.inner_corners, checked.square_m


def _given_camera(camera) -> Camera | None:
    """The ``camera`` argument as the camera to hold fixed (:func:`~diffprocam.fit.check_procam_camera`)."""
    if camera is None:
        return None
    source = "" if isinstance(camera, Camera) else f" {camera}"
    if isinstance(camera, str | pathlib.Path):
        camera = load(camera)
    camera = getattr(camera, "camera", camera)
    if not isinstance(camera, Camera):
        raise CaptureError(f"--camera{source}: expected a camera calibration, got {type(camera).__name__}")
    try:
        check_procam_camera(camera, fixed=True)
    except ValueError as error:
        raise CaptureError(f"--camera{source}: {str(error).removeprefix('camera: ')}") from None
    return camera


def calibrate_procam(
    capture: str | pathlib.Path,
    *,
    camera: Camera | Calibration | str | pathlib.Path | None = None,
    distortion: str | dict = "auto",
    criterion: str = "aic",
    window: int | None = None,
    corners: str = "xjunction",
    dense_points: bool | None = None,
    min_contrast: float = 3.0,
    cross_validation: bool = False,
    next_pose: bool = False,
    figures: str | pathlib.Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> Calibration:
    """Calibrate the camera, the projector and ``T_projector_camera`` from a capture folder.

    **Arguments:**
    - ``capture``: a ``diffprocam.capture/1`` folder (``capture.json`` + one folder of images per board
      pose); the board is read from its manifest.
    - ``camera``: a calibrated camera (a :class:`~diffprocam.models.Camera`, a calibration, or a file
      :func:`diffprocam.load` reads), whose intrinsics are then kept fixed.
    - ``distortion``: which distortion terms each device estimates: ``"auto"`` (default: chosen per
      device by ``criterion``, the evidence in ``extra["model_selection"]``), a model of
      :data:`~diffprocam.fit.DISTORTION_MODELS` for both (``"k1k2p1p2"``: ``k3`` held at 0, the
      convention of earlier releases), or ``{"camera": ..., "projector": ...}``.
    - ``criterion``: ``"aic"`` or ``"bic"`` (:func:`~diffprocam.fit.select_distortion`).
    - ``window``: half-window of the local homographies, camera px (default: :func:`auto_window`).
    - ``corners``: ``"xjunction"`` (blurred X-junction fit after cornerSubPix, unbiased) or
      ``"subpix"`` (OpenCV's cornerSubPix alone).
    - ``dense_points``: also fit decoded board pixels as projector observations (default: exactly when
      the capture has phase-shift images, whose codes are sub-pixel; integer Gray codes of neighbouring
      pixels share one quantisation pattern and add no independent information).
    - ``min_contrast``: smallest bit contrast that decodes, 8-bit grey levels.
    - ``cross_validation``: also the leave-one-view-out prediction error of the projector corners and,
      with at least 4 views, the mapping difference of the calibrations from the even and the odd
      views against the sum of their uncertainties (``extra["cross_validation"]``).
    - ``next_pose``: also advise where to hold the board next (``extra["next_pose"]``).
    - ``figures``: a path prefix; when given, ``<prefix>.uncertainty.png`` and ``<prefix>.residuals.png``
      are written, and ``<prefix>.next_pose.png`` with ``next_pose`` (:func:`write_procam_figures`).
    - ``progress``: called with one line of text per step.

    **Returns:** the :class:`~diffprocam.io.Calibration` that :func:`diffprocam.save` writes, with
    standard deviations, the covariance and its parameter names, per-view residuals and decode coverage,
    and the fit's warnings (``extra["warnings"]``).
    """
    import jax

    jax.config.update("jax_enable_x64", True)
    say = progress or (lambda text: None)
    if corners not in CORNER_METHODS:
        raise ValueError(f"corners: expected one of {', '.join(CORNER_METHODS)}, got {corners!r}")
    options = ProcamOptions(distortion=distortion, criterion=criterion, fix_camera=camera is not None)
    camera = _given_camera(camera)  # before any decoding: a camera it cannot use is refused at once
    capture = pathlib.Path(capture)
    manifest = load(capture)
    if not isinstance(manifest, CaptureManifest):
        raise CaptureError(
            f"{capture}: expected a diffprocam.capture/1 folder, got {type(manifest).__name__}"
        )
    inner, square = _board(manifest)
    nx, ny = inner
    board_points = np.asarray(chessboard_object_points(inner, square), np.float64)
    boards, cam_corners, proj_corners, views, names = [], [], [], [], []
    camera_size = None
    decoded = []
    for view in manifest.views:
        white, proj_map, valid = decode_view(capture, manifest, view, min_contrast)
        camera_size = (white.shape[1], white.shape[0])
        found = detect_chessboard(white, inner)
        if found is None:
            say(f"{view}: chessboard {nx}x{ny} not found in the white image; view skipped")
            views.append({"name": view, "used": False, "reason": "chessboard not found"})
            continue
        decoded.append((view, found, proj_map, valid, white))
    if window is None and decoded:
        window = auto_window([c for _, c, _, _, _ in decoded], inner)
    if corners == "xjunction" and decoded:
        xj_window = default_half_window([c for _, c, _, _, _ in decoded], inner)
        say(f"camera corners: blurred X-junction fit over {2 * xj_window + 1}x{2 * xj_window + 1} px windows "
            "(after cornerSubPix)")  # fmt: skip
        decoded = [(view, refine_chessboard_corners(white, c, inner, half_window=xj_window), proj_map, valid, white)
                   for view, c, proj_map, valid, white in decoded]  # fmt: skip
    use_dense = dense_points
    if use_dense is None:
        use_dense = any(entry.role == "phase" for entry in manifest.patterns.images)
    dense = [] if use_dense else None
    for view, found, proj_map, valid, white in decoded:
        located = projector_corners(found, proj_map, valid, half_window=window)
        if dense is not None:
            dense.append(dense_board_points(found, proj_map, valid, white))
        hull = cv2.convexHull(found.astype(np.float32))
        mask = np.zeros(valid.shape, np.uint8)
        cv2.fillConvexPoly(mask, hull.astype(np.int32), 1)
        board_coverage = float(valid[mask > 0].mean()) if mask.any() else 0.0
        dense_note = f", {len(dense[-1].camera_uv)} dense board points" if dense is not None else ""
        say(f"{view}: {len(found)} corners, {int(located.ok.sum())} located in the projector{dense_note}, "
            f"decoded {100 * valid.mean():.1f}% of the image / {100 * board_coverage:.1f}% of the board")  # fmt: skip
        boards.append(board_points)
        cam_corners.append(found)
        proj_corners.append(located.uv)
        names.append(view)
        views.append({"name": view, "used": True, "corners": len(found), "projector_corners": int(located.ok.sum()),
                      "decode_coverage_image": float(valid.mean()), "decode_coverage_board": board_coverage,
                      "local_fit_rms_px": float(np.nanmedian(located.rms_px)) if located.ok.any() else None})  # fmt: skip
    del decoded
    if len(boards) < 2:
        raise CaptureError(f"{capture}: the board was found in {len(boards)} views; at least 2 are needed")
    if camera is not None and camera.size != camera_size:
        raise CaptureError(f"--camera: calibrated for {camera.size[0]}x{camera.size[1]}, images are "
                           f"{camera_size[0]}x{camera_size[1]}")  # fmt: skip
    projector_size = (manifest.projector_width, manifest.projector_height)
    with_dense = " with dense board points" if dense is not None else " (corners only, no dense board points)"
    say(f"bundle adjustment of {len(boards)} views{with_dense} ...")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the fit's warnings are returned in the calibration
        result = bundle_adjust_procam(boards, cam_corners, proj_corners, camera_size, projector_size, options,
                                      camera=camera, dense=dense)  # fmt: skip
    dense_rms = (f", dense points {result.rms_dense_px:.3f} px ({int(result.dense_used.sum())} kept)"
                 if dense is not None else "")  # fmt: skip
    say(f"RMS camera {result.rms_px['camera']:.3f} px, projector {result.rms_px['projector']:.3f} px"
        f"{dense_rms} ({result.iterations} iterations)")  # fmt: skip
    if result.model_selection is not None:
        for line in result.model_selection.lines():
            say(line)
    cv_errors = difference = None
    if cross_validation:
        if len(boards) < 3:
            raise CaptureError("--cross-validate needs at least 3 views with the board found")
        say("leave-one-view-out cross-validation ...")
        cv_errors = cross_validate(boards, cam_corners, proj_corners, result, options, dense=dense)
        say(f"held-out projector corners: RMS {np.sqrt(np.nanmean(cv_errors**2)):.3f} px")
        if len(boards) >= 4:
            difference = cross_validation_difference(
                boards, cam_corners, proj_corners, result, options, dense=dense
            )
            summary = difference.to_json()
            say(f"two calibrations from disjoint views ({len(difference.views[0])} + {len(difference.views[1])}): "
                f"mapping difference {summary['median_difference_px'][1]:.3f} px against their joint 1σ "
                f"{summary['median_sigma_px'][1]:.3f} px at {difference.depths_m[1]:.2f} m (median ratio over "
                f"three depths {difference.ratio:.2f}; about 0.8 when the models are right, well above 1 with "
                "model error)")  # fmt: skip
    used = iter(range(len(names)))
    for entry in views:
        if entry["used"]:
            i = next(used)
            entry["rms_px"] = {
                "camera": float(result.view_rms[i, 0]),
                "projector": float(result.view_rms[i, 1]),
            }
            entry["T_camera_board"] = {"rvec": result.T_camera_board[i, :3].tolist(),
                                       "tvec": result.T_camera_board[i, 3:].tolist()}  # fmt: skip
            if cv_errors is not None:
                entry["held_out_projector_rms_px"] = float(cv_errors[i])
    say("uncertainty maps ...")
    step = max(4, manifest.projector_width // 64)
    maps = mapping_uncertainty_maps(result, step_px=step)
    middle = maps.sigma_px[1]
    std = {"parameters": dict(result.std), "T_projector_camera_units": "rvec radians, t metres",
           "mapping_px": {"median": float(np.nanmedian(middle)), "max": float(np.nanmax(middle)),
                          "depth_m": float(maps.depths_m[1]), "maps": maps.to_json()}}  # fmt: skip
    extra = {"warnings": list(result.warnings), "noise_sigma_px": result.sigma_px,
             "options": {"distortion": dict(result.distortion_models), "fix_camera": options.fix_camera,
                         "window_px": window, "corners": corners, "dense_points": dense is not None},
             "parameter_names": list(PARAMETER_NAMES), "covariance": result.cov.tolist()}  # fmt: skip
    if result.model_selection is not None:
        extra["model_selection"] = result.model_selection.to_json()
    if cv_errors is not None:
        extra["cross_validation"] = {"held_out_projector_rms_px": float(np.sqrt(np.nanmean(cv_errors**2))),
                                     "per_view_px": [float(e) for e in cv_errors]}  # fmt: skip
        if difference is not None:
            extra["cross_validation"]["difference"] = difference.to_json()
    advice = None
    if next_pose:
        advice = next_best_pose(result, board_points, options)
        say(advice.advice)
        extra["next_pose"] = {"advice": advice.advice, "rms_sigma_px": list(advice.rms_sigma_px),
                              "T_camera_board": np.asarray(advice.T_camera_board.matrix()).tolist(),
                              "corners_camera_px": advice.corners_camera.tolist()}  # fmt: skip
    if figures is not None:
        write_procam_figures(figures, result, maps, difference, advice)
    return Calibration(result.camera, result.projector, result.T_projector_camera, rms_px=result.rms_px,
                       std=std, views=views, extra=extra)  # fmt: skip
