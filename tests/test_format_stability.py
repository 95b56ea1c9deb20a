"""Files keep their meaning across versions of the library.

``data/procam_rig_before_redesign.json`` was written by ``diffprocam calibrate procam`` of the release
before the library was split into pipelines and packages (commit 36c7f94), from the capture
``diffprocam simulate procam --views 5 --scale 0.4 --seed 3``. The simulator writes that capture
byte for byte as it did then, so today's pipeline must find the same calibration, and the file must
load, save and load again unchanged.
"""

import json
import pathlib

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


@pytest.mark.slow
def test_todays_pipeline_finds_the_old_calibration(capture, tmp_path):
    old = diffprocam.load(OLD_RIG)
    # That release held k3 at 0 on both devices; today the default chooses the terms from the data.
    new = diffprocam.calibrate_procam(capture, distortion="k1k2p1p2")
    for device in ("camera", "projector"):
        a, b = getattr(new, device), getattr(old, device)
        np.testing.assert_allclose(np.asarray(a.K), np.asarray(b.K), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(np.asarray(a.dist), np.asarray(b.dist), rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(
        np.asarray(new.T_projector_camera.matrix()), np.asarray(old.T_projector_camera.matrix()), atol=1e-9
    )
    np.testing.assert_allclose(new.extra["covariance"], old.extra["covariance"], rtol=1e-5, atol=1e-14)
    assert new.extra["parameter_names"] == old.extra["parameter_names"]
    assert set(new.std) == set(old.std) and set(new.std["parameters"]) == set(old.std["parameters"])
    path = tmp_path / "rig.json"
    diffprocam.save(new, path)
    written, before = json.loads(path.read_text()), json.loads(OLD_RIG.read_text())
    assert set(written) >= set(before)  # new keys may be added, none removed
    assert [set(view) for view in written["views"]] == [set(view) for view in before["views"]]
    assert written["rms_px"] == pytest.approx(before["rms_px"], rel=1e-9)
