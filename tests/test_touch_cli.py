"""``diffprocam touch`` end to end on a recorded folder, and the live touch app on the hand simulator."""

import json
import types

import cv2
import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.io import Calibration, save
from diffprocam.pipelines import simulate_touch


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """60 frames of a simulated session as ``DIR/depth/NNNNNN.png`` (uint16 mm) and the camera's file."""
    root = tmp_path_factory.mktemp("touch")
    session = simulate_touch(seed=5, hands=1, n_points=2)
    (root / "rec" / "depth").mkdir(parents=True)
    for k, depth in enumerate(session.frames()):
        cv2.imwrite(str(root / "rec" / "depth" / f"{k:06d}.png"), np.round(depth * 1000).astype(np.uint16))
    save(Calibration(session.camera), root / "camera.json")
    return root, session


def _lines(capsys):
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


def test_json_lines_per_frame_with_contact_points(recording, capsys):
    root, session = recording
    assert (
        main(["touch", "--source", f"dir:{root / 'rec'}", "--camera", str(root / "camera.json"), "--json"])
        == 0
    )
    lines = _lines(capsys)
    assert [line["frame"] for line in lines] == list(range(len(session.sequence)))
    errors = []
    for line, truth in zip(lines, session.sequence.truth, strict=True):
        assert isinstance(line["touches"], list)
        for t in line["touches"]:
            assert {"x", "y", "z"} <= set(t) and all(isinstance(t[k], float) for k in "xyz")
            near = [np.linalg.norm(np.array([t["x"], t["y"], t["z"]]) - h.contact) for h in truth]
            errors.append(min(near))
    touching = sum(any(h.state == "touch" for h in truth) for truth in session.sequence.truth)
    assert len(errors) >= touching - 2 * 2 and max(errors) < 0.01  # both taps found, where they are
    assert all(line["status"] == "learning" for line in lines[:29]) and lines[30]["status"] == "tracking"


def test_human_output_and_the_sim_source(capsys):
    assert main(["touch", "--source", "sim", "--frames", "75"]) == 0
    out = capsys.readouterr().out
    assert "frame 29: tracking" in out and "press section" in out and out.strip().endswith("with touches")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--source", "dir:{root}/nope", "--camera", "{root}/camera.json"], "no depth/ folder"),
        (["--source", "dir:{root}/rec"], "--camera FILE is required"),
        (["--source", "webcam"], "expected dir:DIR, sim, realsense or bag:PATH"),
        (["--source", "dir:{root}/badname", "--camera", "{root}/camera.json"], "six-digit frame number"),
        (["--source", "dir:{root}/zeros", "--camera", "{root}/camera.json", "--json"], "no depth measurements"),
        (["--source", "dir:{root}/small", "--camera", "{root}/camera.json"], "the camera is 512x424"),
        (["--source", "dir:{root}/rec", "--camera", "{root}/camera.json", "--calib", "{root}/camera.json"],
         "camera only"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_and_exit_2(recording, capsys, argv, message):
    root, _ = recording
    for name, shape in (("badname", (424, 512)), ("zeros", (424, 512)), ("small", (212, 256))):
        folder = root / name / "depth"
        if not folder.exists():
            folder.mkdir(parents=True)
            for k in range(40):
                cv2.imwrite(str(folder / (f"{k:06d}.png" if name != "badname" else f"f{k}.png")),
                            np.zeros(shape, np.uint16))  # fmt: skip
    argv = [a.format(root=root) for a in argv]
    assert main(["touch", *argv]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and message in err[0], captured.err
    if "zeros" in argv[1]:  # every frame still got its line, with its status and no touch
        lines = [json.loads(line) for line in captured.out.splitlines()]
        assert len(lines) == 40 and all(
            line["touches"] == [] and line["status"] == "no depth" for line in lines
        )


def test_live_touch_app_projects_the_interface_and_prints_events(capsys, tmp_path):
    from runtime.apps import touch

    args = types.SimpleNamespace(
        source="sim", sink=f"dir:{tmp_path}", frames=80, calib=None, fps=0, seed=0, depth_scale=0.001,
        projector=None, identify=0.0, log_every=60.0, json=True, touch_ui="buttons", touch_sections="3x2",
    )  # fmt: skip
    assert touch.run(args, log=lambda line: None) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    summary = lines[-1]
    assert summary["frames"] == 80 and summary["touch"]["status"] == "tracking"
    events = lines[:-1]
    assert events and {e["event"] for e in events} <= {"press", "release"}
    assert events[0]["event"] == "press" and events[0]["section"] in "123456"
    written = sorted(tmp_path.glob("*.png"))
    lit = cv2.imread(str(written[-1]))
    assert lit.shape == (800, 1280, 3) and lit.max() > 0  # the keystoned interface reached the projector
