"""``diffprocam fit direct``: CSV in, diffprocam.direct/1 out, loadable and usable."""

import json

import jax.numpy as jnp
import numpy as np
import pytest
from direct_rig import sample, truth

from diffprocam.cli import main
from diffprocam.io import DirectCalibration, load
from diffprocam.models import DirectMatrix


def _write_csv(path, c, extra_rows=()):
    lines = ["id,x_c,y_c,d_c,x_p,y_p"]  # column order differs from the canonical one on purpose
    lines += [f"{i},{u:.6f},{v:.6f},{d:.6f},{x:.6f},{y:.6f}" for i, (u, v, d, x, y) in
              enumerate(np.c_[c.uv_c, c.depth, c.uv_p])]  # fmt: skip
    lines += list(extra_rows)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("model", ["direct", "direct+distortion", "affine"])
def test_fit_direct_cli_writes_a_loadable_calibration(model, tmp_path, capsys):
    c = sample(300, seed=4)
    csv_path, out = tmp_path / "corr.csv", tmp_path / "direct.json"
    _write_csv(csv_path, c, extra_rows=["999,10,10,0,5,5", "1000,20,20,nan,6,6"])
    threshold = "60" if model == "affine" else "4"
    argv = ["fit", "direct", str(csv_path), "--projector", "1280x800", "--out", str(out), "--model", model]
    assert main([*argv, "--threshold", threshold, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n"] == 300 and summary["rows_without_depth"] == 2 and summary["model"] == model
    calibration = load(out)
    assert isinstance(calibration, DirectCalibration)
    assert (calibration.projector_width, calibration.projector_height) == (1280, 800)
    assert calibration.model == model and calibration.n == 300
    assert np.isclose(np.linalg.norm(calibration.M), 1.0)
    model_ = DirectMatrix.from_distortion_dict(calibration.M, 1280, 800, calibration.distortion)
    uv, d, p = truth(500, seed=9)
    error = np.mean(np.linalg.norm(np.asarray(model_(jnp.asarray(uv), jnp.asarray(d))) - p, axis=1))
    assert error < {"direct": 2.0, "direct+distortion": 1.0, "affine": 100.0}[model]
    assert np.all(np.asarray(model_.projector_depth(jnp.asarray(uv), jnp.asarray(d))) > 0)
    assert calibration.rms_px == pytest.approx(summary["rms_px"])


def test_fit_direct_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("x_c,y_c,x_p,y_p\n1,2,3,4\n")
    out = tmp_path / "o.json"
    assert main(["fit", "direct", str(bad), "--projector", "1280x800", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "lacks column(s) d_c" in err and "\n" not in err
    planar = tmp_path / "planar.csv"
    rng = np.random.default_rng(0)
    uv = rng.uniform(0, 500, (40, 2))
    planar.write_text(
        "x_c,y_c,d_c,x_p,y_p\n" + "\n".join(f"{u},{v},1.5,{2 * u},{2 * v}" for u, v in uv) + "\n"
    )
    assert main(["fit", "direct", str(planar), "--projector", "1280x800", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "depth dependence is undetermined" in err and "\n" not in err
    assert not out.exists()
