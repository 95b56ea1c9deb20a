"""The main job end to end on a small simulated rig: every stage runs and the report carries real numbers."""

import json

import pytest

from diffprocam.cli import main


@pytest.mark.slow
def test_demo_writes_a_report_with_measured_numbers(tmp_path, capsys):
    out = tmp_path / "demo"
    assert (
        main(["demo", "--out", str(out), "--scale", "0.4", "--views", "5", "--frames", "12", "--json"]) == 0
    )
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary == json.loads((out / "summary.json").read_text())
    # A 5-view calibration of a 512x384 camera still maps scene points to the projector within a pixel.
    assert summary["calibration"]["mapping_error_px"]["mean"] < 1.0
    assert summary["live"]["frames"] == 12 and summary["live"]["errors"] == 0
    assert summary["live_scene_mapping_error_px"]["p95"] < 2.0
    report = (out / "report.md").read_text()
    for picture in (
        "capture_white.png",
        "decode_view_00.png",
        "rig.residuals.png",
        "camera_view_00.png",
        "projector_00.png",
    ):
        assert picture in report and (out / picture).is_file()
    assert f"{summary['calibration']['mapping_error_px']['mean']:.3f} px" in report
