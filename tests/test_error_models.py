"""Honest uncertainty on rigs whose lenses the default rig does not have, against the simulator's truth.

Two rigs of :func:`diffprocam.sim.lens_procam_rig` ("k3": a 6th-order radial term on both devices;
"wide": a wide-angle camera and a ceiling-mount projector, both with ``k3 ≠ 0``), 8 board views of a
9×6 board of 50 mm squares, corner noise σ = 0.1 px (camera) and 0.15 px (projector) per axis. The
calibration chooses its lens models from one noise draw; 64 more draws are calibrated at once
(:func:`diffprocam.fit.monte_carlo_procam`, one ``jax.vmap``). Checked two-sided against the truth:

- the normalised squared error of every estimated parameter, ``mean (θ̂ − θ)² / σ̂²``, in [0.33, 2]
  (1 for an honest covariance; an inflated σ gives less, a deflated one more);
- the stated 95 % intervals of the parameters and 95 % ellipses of the mapping camera pixel + depth →
  projector pixel contain the truth 90–99 % of the time;
- the mapping error over the working volume is no worse than that of the OpenCV Moreno–Taubin pipeline
  (each device by ``calibrateCamera``, then ``stereoCalibrate`` with the intrinsics fixed) on the same
  corners, with whichever of its default flags and ``CALIB_FIX_K3`` does better on the rig; and, through
  rendered images of the same rigs, where each pipeline finds its own corners, at most half of it.

The set-up and the measures are those of ``experiments/error_models_procam.py``, which reports them with
more repeats.
"""

import numpy as np
import pytest

from diffprocam.sim import LENS_RIGS
from experiments.error_models_images import image_comparison
from experiments.error_models_procam import (
    CHI2_2_95,
    lens_study,
    mapping_comparison,
    mapping_mahalanobis,
    monte_carlo,
    normalised_squared_error,
    parameter_coverage,
)

REPEATS = 64


@pytest.fixture(scope="module", params=LENS_RIGS)
def study(request):
    return lens_study(request.param)


@pytest.fixture(scope="module")
def repeats(study):
    return monte_carlo(study, REPEATS)


def test_the_lens_models_chosen_include_the_true_k3(study):
    models = study["nominal"].distortion_models
    evidence = study["nominal"].model_selection
    assert evidence is not None and set(evidence.chosen) == {"camera", "projector"}
    # Both projectors have k3 != 0, and so has each camera: no model holding k3 at 0 may be chosen.
    for device in ("camera", "projector"):
        assert models[device].endswith("k3"), (device, models, evidence.lines())
    # The Wald approximation of the cost of dropping every distortion term is large, and exact
    # enough for the chosen (full) model: zero.
    rows = {row["model"]: row for row in evidence.candidates["projector"]}
    assert rows["none"]["delta_chi2"] > 100 and evidence.delta_chi2_refit == 0.0


@pytest.mark.slow
def test_normalised_squared_error_is_one_per_parameter(study, repeats):
    names, nse = normalised_squared_error(study, *repeats)
    assert len(names) == 24  # every term estimated (the chosen models are the full ones)
    print(f"\n{study['name']}: NSE per parameter over {REPEATS} repeats: "
          + ", ".join(f"{n} {v:.2f}" for n, v in zip(names, nse, strict=True)))  # fmt: skip
    assert np.all((nse >= 0.33) & (nse <= 2.0)), dict(zip(names, np.round(nse, 2), strict=True))
    assert 0.8 <= nse.mean() <= 1.25  # the average over 24 parameters has a much smaller spread


@pytest.mark.slow
def test_95_percent_regions_contain_the_truth_90_to_99_percent(study, repeats):
    parameters = parameter_coverage(study, *repeats)
    # The mapping at 20 points (camera pixel + depth) spread over the working volume: 2-D ellipses.
    mapping = float(np.mean(mapping_mahalanobis(study, *repeats) <= CHI2_2_95))
    print(f"\n{study['name']}: 95 % coverage over {REPEATS} repeats: parameters {parameters:.3f}, "
          f"mapping ellipses {mapping:.3f}")  # fmt: skip
    assert 0.90 <= parameters <= 0.99
    assert 0.90 <= mapping <= 0.99


@pytest.mark.slow
def test_mapping_error_against_the_opencv_pipeline(study, repeats):
    """Mean over 16 noise draws of the mapping error: ours (the repeats of the Monte-Carlo study) and the
    OpenCV pipeline's on the same draws, with its better flag set on this rig."""
    ours, peer = mapping_comparison(study, repeats[0])
    best = min(peer.values())
    print(f"\n{study['name']}: mapping error over the working volume (mean of 16 draws, projector px): ours "
          f"{ours:.3f}, OpenCV Moreno-Taubin " + ", ".join(f"{k} {v:.3f}" for k, v in peer.items())
          + f"; ratio to the better {ours / best:.2f}")  # fmt: skip
    # On the same unbiased corners the joint fit's only advantage is that every board pose is the same for
    # both devices: it is never worse, and clearly better where the projector's own views are weak.
    assert ours <= 1.02 * best


@pytest.mark.slow  # renders 9 views of 40 images and calibrates them three ways: about 30 s a rig
@pytest.mark.parametrize("kind", LENS_RIGS)
def test_mapping_error_through_images_is_at_most_half_opencvs(kind, tmp_path):
    """The whole pipelines, from rendered images to the mapping: ours against the OpenCV Moreno–Taubin
    pipeline at its better flag set on the rig (``experiments/error_models_images.py``), both scored
    against the simulator's true rig by OpenCV's own undistortion and projection."""
    result = image_comparison(kind, tmp_path)
    ours = result["ours"].mean()
    peer = {name: errors.mean() for name, errors in result["peer"].items()}
    best = min(peer.values())
    print(f"\n{kind}: mapping error through images (mean, projector px): ours {ours:.3f}, OpenCV Moreno-Taubin "
          + ", ".join(f"{k} {v:.3f}" for k, v in peer.items()) + f"; ratio to the better {ours / best:.2f}")  # fmt: skip
    assert ours <= 0.5 * best
    assert np.percentile(result["ours"], 95) <= 0.5 * min(
        np.percentile(e, 95) for e in result["peer"].values()
    )
    assert ours <= 0.15  # a tenth of a projector pixel, about: the corners' and the decoding's error alone
