"""The chessboard corner detectors against the simulator's truth, and the calibration's noise estimate.

Eight views of the simulated capture's board on the half-size default rig, rendered as the calibration's
white images are (3×3 rays per pixel, sensor noise of 1 grey level), at the simulator's default camera
blur (0.6 px) and a sharper one (0.5 px). The truth is the camera's projection of the board's corners.
Set-up and measures are those of ``experiments/corner_detector_error.py``, which reports them over more
views, blur and noise levels (the numbers quoted below are its measurements).

**Bias.** Pixel locking makes cornerSubPix's error a periodic function of the corner's sub-pixel phase;
over the random phases of many corners it cancels from the mean error, so the bias a corner carries is
measured as the first-harmonic amplitude of the error against its phase, and the mean error is checked
as well. Measured (sharp and default blur): cornerSubPix's phase amplitude 0.023–0.04 px, the X-junction
fit's 0.0007–0.0017 px; the fit's mean error 0.0005–0.0015 px. The sampling spread of a mean over
n = 432 corners with σ ≈ 0.017 px per axis is σ/√n ≈ 0.0008 px per axis (an unbiased detector's mean
error has a length of about 0.001 px), that of a phase amplitude about 0.0012 px. The bounds, 0.003 px
on the mean error and 0.006 px on the phase amplitude, lie 3–4 spreads above what an unbiased detector
shows, and far below what matters: 1/20 of cornerSubPix's RMS error, 1/100 of the principal point's σ
(≈ 0.3 px from these eight views).

**σ.** The calibration states the camera's noise as the 2-D RMS of its residuals over ``√(1 − P/N)``;
for white detector errors that is the detector's 2-D RMS error against the truth: ratio 1. The ratio is
not a comparison of two independent samples (both come from the same corners), so its sampling spread
is only that of the share the fit absorbs (~4 % of the error energy, fluctuating by ~25 % of itself:
~1 % on the ratio). Systematic departures are small and of known sign: a little of the projector
corners' noise reaches the camera's residuals through the shared poses (ratio −2 % at 0.035 px per axis,
the size of the Gray-code pipeline's projector corners; the calibration's repeated weighted passes keep
it from growing with the projector's noise), and error structured across the board is partly absorbed
by the model (+6 % for cornerSubPix on defocused images). Measured: 0.97–1.06. The
interval [0.8, 1.25], a factor 1.25 either way, holds those with room to spare and fails for an estimate
a quarter off, which would state the parameters' variances 0.64× or 1.56× what they are.
"""

import numpy as np
import pytest

from experiments.corner_detector_error import (
    BLURS,
    DETECTORS,
    PROJECTOR_SIGMA_PX,
    board_views,
    calibration_sigma,
    capture_and_detect,
    error_statistics,
)

N_VIEWS = 8
MEAN_BIAS_BOUND_PX = 0.003
PHASE_BIAS_BOUND_PX = 0.006
SIGMA_RATIO = (0.8, 1.25)


@pytest.fixture(scope="module")
def views():
    return board_views(N_VIEWS)


@pytest.fixture(scope="module")
def detected(views):
    """``{blur name: {detector: (m, n, 2) corners}}`` at 1 grey level of noise."""
    return {name: capture_and_detect(views, BLURS[name], 1.0) for name in ("sharp", "default")}


@pytest.mark.parametrize("blur", ["sharp", "default"])
def test_xjunction_corners_are_unbiased_where_cornersubpix_locks_to_the_pixel_grid(views, detected, blur):
    xjunction = error_statistics(detected[blur]["xjunction"], views.camera_truth)
    subpix = error_statistics(detected[blur]["subpix"], views.camera_truth)
    assert xjunction["bias_norm"] < MEAN_BIAS_BOUND_PX, xjunction["bias"]
    assert np.all(xjunction["phase_amplitude"] < PHASE_BIAS_BOUND_PX), xjunction["phase_amplitude"]
    assert np.all(subpix["phase_amplitude"] > 0.015), subpix["phase_amplitude"]  # the locking the fit removes
    assert np.all(xjunction["phase_amplitude"] < 0.25 * subpix["phase_amplitude"])
    assert xjunction["rms"] < 0.6 * subpix["rms"], (xjunction["rms"], subpix["rms"])


@pytest.mark.parametrize("detector", DETECTORS)
def test_calibration_noise_estimate_is_the_detector_error(views, detected, detector):
    corners = detected["default"][detector]
    rms = error_statistics(corners, views.camera_truth)["rms"]
    ratio = rms / calibration_sigma(views, corners, PROJECTOR_SIGMA_PX)
    assert SIGMA_RATIO[0] <= ratio <= SIGMA_RATIO[1], (detector, rms, ratio)
