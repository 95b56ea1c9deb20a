"""Files keep their meaning across versions of the library.

``data/procam_rig_before_redesign.json`` was written by ``diffprocam calibrate procam`` of the release
before the library was split into pipelines and packages (commit 36c7f94), from the capture
``diffprocam simulate procam --views 5 --scale 0.4 --seed 3``. The simulator writes that capture
byte for byte as it did then, so today's pipeline must find the same calibration, and the file must
load, save and load again unchanged.
"""

import json
import pathlib

import cv2
import numpy as np
import pytest

import diffprocam

OLD_RIG = pathlib.Path(__file__).parent / "data" / "procam_rig_before_redesign.json"


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    out = tmp_path_factory.mktemp("capture")
    diffprocam.simulate_procam_capture(out, views=5, scale=0.4, seed=3)
    return out


def test_old_file_loads_and_round_trips(tmp_path):
    old = diffprocam.load(OLD_RIG)
    path = tmp_path / "again.json"
    diffprocam.save(old, path)
    again, written = diffprocam.load(path), json.loads(path.read_text())
    assert set(written) == set(json.loads(OLD_RIG.read_text()))
    for device in ("camera", "projector"):
        np.testing.assert_array_equal(
            np.asarray(getattr(again, device).K), np.asarray(getattr(old, device).K)
        )
        np.testing.assert_array_equal(
            np.asarray(getattr(again, device).dist), np.asarray(getattr(old, device).dist)
        )
    assert again.extra["parameter_names"] == old.extra["parameter_names"]
    np.testing.assert_array_equal(again.extra["covariance"], old.extra["covariance"])


def _parameters(calibration) -> np.ndarray:
    """The shared parameter vector in the order of ``parameter_names``."""
    devices = [np.r_[np.asarray(d.K)[[0, 1, 0, 1], [0, 1, 2, 2]], np.asarray(d.dist)[:5]]
               for d in (calibration.camera, calibration.projector)]  # fmt: skip
    T = calibration.T_projector_camera
    rvec = cv2.Rodrigues(np.asarray(T.R, float))[0].ravel()
    return np.concatenate([*devices, rvec, np.asarray(T.t, float)])


@pytest.mark.slow
def test_todays_pipeline_finds_the_old_calibration(capture, tmp_path):
    """The same calibration, to within a hundredth of its stated σ per parameter: the float rounding of
    another CPU's XLA code moves the solver's last step by about a thousandth of a σ."""
    old = diffprocam.load(OLD_RIG)
    # That release held k3 at 0 on both devices; today the default chooses the terms from the data.
    new = diffprocam.calibrate_procam(capture, distortion="k1k2p1p2")
    assert new.extra["parameter_names"] == old.extra["parameter_names"]
    sigma = np.sqrt(np.diag(np.asarray(old.extra["covariance"])))
    difference = np.abs(_parameters(new) - _parameters(old))
    assert np.all(difference <= 0.01 * sigma + 1e-12), dict(
        zip(old.extra["parameter_names"], difference / np.maximum(sigma, 1e-300), strict=True)
    )
    # the covariance alike, each entry to a hundredth of σᵢσⱼ (a correlation of 0.01)
    cov_difference = np.abs(np.asarray(new.extra["covariance"]) - np.asarray(old.extra["covariance"]))
    assert np.all(cov_difference <= 0.01 * np.outer(sigma, sigma) + 1e-300)
    assert set(new.std) == set(old.std) and set(new.std["parameters"]) == set(old.std["parameters"])
    path = tmp_path / "rig.json"
    diffprocam.save(new, path)
    written, before = json.loads(path.read_text()), json.loads(OLD_RIG.read_text())
    assert set(written) >= set(before)  # new keys may be added, none removed
    assert [set(view) for view in written["views"]] == [set(view) for view in before["views"]]
    assert written["rms_px"] == pytest.approx(before["rms_px"], rel=1e-3)
