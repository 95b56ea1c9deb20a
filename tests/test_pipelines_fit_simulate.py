"""The fit and simulate pipelines called as library functions give what their commands write."""

import json

import numpy as np
import pytest
from direct_rig import sample

from diffprocam import pipelines
from diffprocam.cli import main
from diffprocam.fit import NonFiniteInputError, ShapeMismatchError
from diffprocam.io import DirectCalibration, FileFormatError, TrifocalCalibration, load
from diffprocam.sim import lens_procam_rig
from diffprocam.structured_light import CaptureManifest
from experiments.trifocal_scene import cube_scene


def _write_csv(path, header, rows):
    # repr keeps every digit: the file and the arrays hold the same float64 values
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in rows) + "\n")


def _assert_same_record(got, written, fields):
    for field in fields:
        a, b = getattr(got, field), getattr(written, field)
        if isinstance(a, np.ndarray | float):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=field)
        else:
            assert a == b, field


@pytest.mark.parametrize("model", ["direct", "direct+distortion"])
def test_fit_direct_equals_the_file_the_command_writes(model, tmp_path):
    c = sample(120, seed=2)
    depth = np.r_[c.depth, 0.0, np.nan]  # two rows without a measurement, left out by both
    uv_c, uv_p = np.r_[c.uv_c, [[10, 10], [20, 20]]], np.r_[c.uv_p, [[5, 5], [6, 6]]]
    csv_path, out = tmp_path / "corr.csv", tmp_path / "direct.json"
    _write_csv(csv_path, "x_c,y_c,d_c,x_p,y_p", np.c_[uv_c, depth, uv_p])
    argv = ["fit", "direct", str(csv_path), "--projector", "1280x800", "--out", str(out), "--model", model]
    assert main(argv) == 0
    written = load(out)
    fields = ("M", "projector_width", "projector_height", "rms_px", "inliers", "n", "model", "distortion")
    for source in (csv_path, (uv_c, depth, uv_p)):
        got = pipelines.fit_direct(source, (1280, 800), model=model)
        assert isinstance(got, DirectCalibration)
        _assert_same_record(got, written, fields)
        for key, value in written.extra.items():
            assert got.extra[key] == pytest.approx(value, rel=0, abs=1e-12), key
        assert got.extra["rows_without_depth"] == 2 and got.n == 120


def test_fit_direct_errors_name_the_setting_the_line_or_the_row(tmp_path, capsys):
    c = sample(20, seed=1)
    with pytest.raises(pipelines.SettingError) as error:
        pipelines.fit_direct((c.uv_c, c.depth, c.uv_p), (1280, 800), threshold_px=0)
    assert error.value.parameter == "threshold_px" and str(error.value).startswith("threshold_px: ")
    uv_p = c.uv_p.copy()
    uv_p[7, 1] = np.inf
    with pytest.raises(NonFiniteInputError, match="row 7: non-finite pixel"):
        pipelines.fit_direct((c.uv_c, c.depth, uv_p), (1280, 800))
    with pytest.raises(ShapeMismatchError, match=r"uv_camera \(n, 2\)"):
        pipelines.fit_direct((c.uv_c, c.depth[:-1], c.uv_p), (1280, 800))
    bad = tmp_path / "bad.csv"
    bad.write_text("x_c,y_c,d_c,x_p,y_p\n1,2,1.5,3,4\n1,2,1.5,nan,4\n")
    with pytest.raises(FileFormatError, match=r"bad.csv: line 3: non-finite pixel coordinate"):
        pipelines.fit_direct(bad, (1280, 800))
    # the command words a setting error for its flag
    assert main(["fit", "direct", str(bad), "--projector", "1280x800", "--out", str(tmp_path / "o.json"),
                 "--threshold", "-1"]) == 2  # fmt: skip
    assert capsys.readouterr().err.strip() == (
        "diffprocam fit direct: error: --threshold: expected a positive number of pixels, got -1.0"
    )


def test_fit_trifocal_equals_the_file_the_command_writes(tmp_path, capsys):
    _, _, x, _ = cube_scene(n=12, sigma=0.2, seed=5)
    csv_path, out = tmp_path / "tri.csv", tmp_path / "tri.json"
    _write_csv(csv_path, "x1,y1,x2,y2,x3,y3", np.c_[x[0], x[1], x[2]])
    assert main(["fit", "trifocal", str(csv_path), "--method", "algebraic", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    written = load(out)
    got = pipelines.fit_trifocal(tuple(x), method="algebraic")
    assert isinstance(got, TrifocalCalibration)
    _assert_same_record(got, written, ("T", "P", "rms_px", "inliers", "n"))
    assert got.extra == written.extra == {"method": "algebraic", "robust": summary["robust"]}
    bad = [x[0].copy(), x[1], x[2]]
    bad[0][4, 0] = np.nan
    with pytest.raises(NonFiniteInputError, match="x1: row 4"):
        pipelines.fit_trifocal(tuple(bad))
    _write_csv(csv_path, "x1,y1,x2,y2,x3,y3", np.c_[x[0], x[1], x[2]][:5])
    with pytest.raises(FileFormatError, match="tri.csv: the trifocal tensor needs at least 7"):
        pipelines.fit_trifocal(csv_path)


def _files(folder):
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def _assert_same_truth(a, b):
    truth_a, truth_b = load(a), load(b)
    for device in ("camera", "projector"):
        np.testing.assert_allclose(getattr(truth_a, device).K, getattr(truth_b, device).K, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        truth_a.T_projector_camera.matrix(), truth_b.T_projector_camera.matrix(), rtol=0, atol=1e-12
    )


def test_simulate_procam_capture_equals_what_the_command_writes(tmp_path, capsys):
    argv = ["simulate", "procam", "--out", str(tmp_path / "cli"), "--views", "1", "--scale", "0.1"]
    assert main([*argv, "--supersample", "1", "--seed", "3"]) == 0
    printed = capsys.readouterr().err.splitlines()
    lines = []
    manifest = pipelines.simulate_procam_capture(
        tmp_path / "lib", views=1, scale=0.1, supersample=1, seed=3, progress=lines.append
    )
    assert (
        lines == printed
        and len(lines) == 1
        and lines[0].startswith(f"view_00: {len(manifest.patterns.images)} images")
    )
    assert isinstance(manifest, CaptureManifest) and manifest.views == ["view_00"]
    assert load(tmp_path / "lib" / "capture.json").views == manifest.views
    _assert_same_truth(tmp_path / "cli" / "truth.json", tmp_path / "lib" / "truth.json")
    for T_cli, T_lib in zip(
        load(tmp_path / "cli" / "truth.json").views, load(tmp_path / "lib" / "truth.json").views, strict=True
    ):
        np.testing.assert_allclose(T_cli["T_camera_board"], T_lib["T_camera_board"], rtol=0, atol=1e-12)
    assert _files(tmp_path / "cli") == _files(tmp_path / "lib")


def test_simulate_rgbd_sequence_equals_what_the_command_writes(tmp_path, capsys):
    argv = ["simulate", "rgbd", "--out", str(tmp_path / "cli"), "--frames", "1", "--scale", "0.1"]
    assert main([*argv, "--seed", "2"]) == 0
    printed = capsys.readouterr().err.splitlines()
    lines = []
    truth = pipelines.simulate_rgbd_sequence(
        tmp_path / "lib", frames=1, scale=0.1, seed=2, progress=lines.append
    )
    assert lines == printed and lines[0].startswith("frame 000000: t = 0.000 s")
    assert truth.extra["sequence"]["frames"] == 1
    _assert_same_truth(tmp_path / "cli" / "truth.json", tmp_path / "lib" / "truth.json")
    assert _files(tmp_path / "cli") == _files(tmp_path / "lib")


def test_simulation_settings_are_checked_and_worded_for_the_flags(tmp_path, capsys):
    with pytest.raises(pipelines.SettingError) as error:
        pipelines.simulate_procam_capture(tmp_path / "c", scale=9)
    assert (error.value.parameter, error.value.reason) == (
        "scale",
        "expected a factor between 0.05 and 4, got 9",
    )
    with pytest.raises(pipelines.SettingError, match="^scale: a given rig is rendered at its own size"):
        pipelines.simulate_procam_capture(tmp_path / "c", rig=lens_procam_rig("k3"), scale=0.5)
    with pytest.raises(pipelines.SettingError, match="^frames: expected at least 1"):
        pipelines.simulate_rgbd_sequence(tmp_path / "s", frames=0)
    assert main(["simulate", "rgbd", "--out", str(tmp_path / "s"), "--noise", "-1"]) == 2
    assert (
        capsys.readouterr().err.strip()
        == "diffprocam simulate rgbd: error: --noise: expected a sigma >= 0, got -1.0"
    )
    assert not (tmp_path / "c").exists() and not (tmp_path / "s").exists()
