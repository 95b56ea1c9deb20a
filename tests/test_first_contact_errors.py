"""Wrong inputs fail loudly: a non-zero exit, one line on stderr (no traceback), no output written, an
existing output left untouched, and nothing silently "fixed" (depth of another size, a sink that cannot
open, no ROS master, an output folder that cannot be written, millimetres typed for metres)."""

import os
import socket
import subprocess
import sys
import threading
import time

import cv2
import numpy as np
import pytest
import warp_scenes as ws
from runtime_fakes import CountingSource, colour_content, passthrough_warper

from diffprocam import __version__
from diffprocam.boards import Board, BoardSpecError
from diffprocam.cli import main
from diffprocam.cli.arguments import output_path
from diffprocam.io import Calibration, DirectCalibration, save
from diffprocam.models import Camera, ProcamRig
from diffprocam.render import DepthSizeError, Warper, camera_to_projector_mapping
from diffprocam.sim import scale_camera
from diffprocam.structured_light import CaptureManifest, PatternImage, PatternManifest
from runtime import LiveLoop, SinkUnavailable

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CAMERA, PROJECTOR = (128, 106), (320, 200)
KEEP = b"an output of an earlier run"


def error_line(err: str) -> str:
    """The one line of ``err``: ``diffprocam COMMAND: error: ...``, no traceback."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("diffprocam ") and ": error: " in lines[0], err
    return lines[0]


def live_error_line(err: str) -> str:
    """``diffprocam live`` may print progress lines (``live: ...``) first; then exactly one error line."""
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert all(line.startswith("live: ") for line in lines[:-1]), err
    return error_line(lines[-1] if lines else "")


@pytest.fixture(scope="module")
def rig_files(tmp_path_factory):
    """A calibrated 128x106 camera + projector, a depth image of its own size, of half its size (the same
    aspect ratio) and of another aspect ratio, and content."""
    folder = tmp_path_factory.mktemp("rig")
    rig = ws.make_rig(CAMERA, PROJECTOR)
    save(Calibration.from_rig(rig), folder / "rig.json")
    depth = np.round(ws.render_depth(rig, ws.make_scene()) * 1000).astype(np.uint16)
    cv2.imwrite(str(folder / "depth.png"), depth)
    cv2.imwrite(str(folder / "half.png"), cv2.resize(depth, (64, 53), interpolation=cv2.INTER_NEAREST))
    cv2.imwrite(str(folder / "square.png"), cv2.resize(depth, (64, 64), interpolation=cv2.INTER_NEAREST))
    cv2.imwrite(str(folder / "content.png"), ws.content_image(*CAMERA))
    return rig, folder


# --- depth of the wrong size --------------------------------------------------------------------------


def test_depth_of_another_size_is_an_error_naming_both_sizes(rig_files):
    rig, _ = rig_files
    for size in ((64, 53), (512, 384), (127, 106)):
        with pytest.raises(
            DepthSizeError, match=rf"{size[0]}x{size[1]} but the calibrated camera is 128x106"
        ):
            Warper(rig, camera_size=size)
    assert issubclass(DepthSizeError, ValueError)
    Warper(rig, camera_size=CAMERA)  # its own size needs nothing


def test_resize_depth_rescales_the_same_lens_and_never_another_aspect_ratio(rig_files):
    rig, _ = rig_files
    half = ProcamRig(scale_camera(rig.camera, 0.5), rig.projector, rig.T_projector_camera)
    resized, _ = camera_to_projector_mapping(rig, (64, 53), resize_depth=True)
    native, _ = camera_to_projector_mapping(half)
    np.testing.assert_allclose(resized.rays_x, native.rays_x, atol=1e-6)
    np.testing.assert_allclose(resized.rays_y, native.rays_y, atol=1e-6)
    for size in ((64, 64), (512, 384), (64, 55)):  # within half a pixel of rounding is the only slack
        with pytest.raises(DepthSizeError, match="another aspect ratio") as caught:
            camera_to_projector_mapping(rig, size, resize_depth=True)
        assert not caught.value.same_aspect
    camera_to_projector_mapping(rig, (43, 35), resize_depth=True)  # 106/3 = 35.3: rounding, same aspect


def test_warp_refuses_depth_of_another_size_unless_asked_and_of_the_same_aspect(rig_files, tmp_path, capsys):
    _, folder = rig_files
    out = tmp_path / "projector.png"
    out.write_bytes(KEEP)

    def warp(depth, *extra):
        return main(["warp", "--calib", str(folder / "rig.json"), "--depth", str(folder / depth),
                     "--image", str(folder / "content.png"), "--out", str(out), *extra])  # fmt: skip

    assert warp("half.png") == 2
    line = error_line(capsys.readouterr().err)
    assert "64x53" in line and "128x106" in line and "--resize-depth" in line
    assert warp("square.png", "--resize-depth") == 2
    line = error_line(capsys.readouterr().err)
    assert "64x64" in line and "another aspect ratio" in line
    assert out.read_bytes() == KEEP
    assert warp("half.png", "--resize-depth") == 0
    assert cv2.imread(str(out)).shape == (PROJECTOR[1], PROJECTOR[0], 3)


def test_live_refuses_depth_of_another_size_before_opening_the_sink(rig_files, tmp_path, capsys):
    _, folder = rig_files
    recording = tmp_path / "recording"
    (recording / "depth").mkdir(parents=True)
    half = cv2.imread(str(folder / "half.png"), cv2.IMREAD_UNCHANGED)
    for k in range(3):
        cv2.imwrite(str(recording / "depth" / f"{k:04d}.png"), half)
    sink = tmp_path / "frames"
    argv = ["live", "--source", f"dir:{recording}", "--calib", str(folder / "rig.json"), "--content", "grid",
            "--sink", f"dir:{sink}", "--frames", "2", "--fps", "0"]  # fmt: skip
    assert main(argv) == 2
    line = live_error_line(capsys.readouterr().err)
    assert "64x53" in line and "128x106" in line and "--resize-depth" in line
    assert not sink.exists()
    assert main([*argv, "--resize-depth"]) == 0
    capsys.readouterr()
    assert sorted(sink.glob("*.png"))


# --- failures that exited 0 or hung ----------------------------------------------------------------


class _NoDisplay:
    """A thread-bound sink whose display is not there."""

    def __init__(self):
        self.writes = 0

    def open(self):
        raise ValueError("window sink: display 1 does not exist (1 found: 0..0)")

    def write(self, image):
        self.writes += 1

    def close(self):
        pass


def test_a_sink_that_cannot_open_ends_the_run_with_an_error():
    sink = _NoDisplay()
    loop = LiveLoop(CountingSource(fps=100.0), colour_content, passthrough_warper(), sink)
    raised = []

    def run():
        try:
            loop.run()  # no frame limit: the failure itself must end the run
        except Exception as error:
            raised.append(error)

    runner = threading.Thread(target=run)
    runner.start()
    runner.join(10.0)
    if runner.is_alive():
        loop.stop()
        runner.join(5.0)
        pytest.fail("a sink that cannot open did not end the run")
    assert len(raised) == 1 and isinstance(raised[0], SinkUnavailable), raised
    assert "the sink cannot open: window sink: display 1 does not exist" in str(raised[0])
    assert isinstance(raised[0].__cause__, ValueError) and sink.writes == 0
    assert not any(t.name.startswith("live-") and t.is_alive() for t in threading.enumerate())


def test_live_with_a_window_on_a_missing_display_exits_non_zero(rig_files, tmp_path, capsys, monkeypatch):
    pytest.importorskip("pygame", reason="pygame (the [display] extra) is not installed")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # one display, whatever this machine has
    save(DirectCalibration(np.hstack([np.eye(3), np.zeros((3, 1))]), 32, 24), tmp_path / "direct.json")
    recording = tmp_path / "recording"
    (recording / "depth").mkdir(parents=True)
    cv2.imwrite(str(recording / "depth" / "0000.png"), np.full((12, 16), 2000, np.uint16))
    argv = ["live", "--source", f"dir:{recording}", "--calib", str(tmp_path / "direct.json"), "--content", "grid",
            "--sink", "window:1", "--identify", "0", "--fps", "0", "--frames", "50"]  # fmt: skip
    assert main(argv) == 2
    line = live_error_line(capsys.readouterr().err)
    assert "--sink window:1" in line and "display 1 does not exist" in line


def _port_where_nothing_listens() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rospy_or_skip():
    from runtime.ros import import_rospy

    try:
        return import_rospy()
    except ImportError as error:
        pytest.skip(str(error))


def test_waiting_for_the_ros_master_is_bounded_and_said(monkeypatch):
    _rospy_or_skip()
    from runtime import RosMasterUnavailable
    from runtime.ros import wait_for_master

    uri = f"http://127.0.0.1:{_port_where_nothing_listens()}"
    monkeypatch.setenv("ROS_MASTER_URI", uri)
    said = []
    start = time.perf_counter()
    with pytest.raises(RosMasterUnavailable, match=f"no ROS master answered at {uri} within 0.5 s"):
        wait_for_master(0.5, log=said.append)
    assert 0.5 <= time.perf_counter() - start < 3.0
    assert said == [f"live: waiting for the ROS master at {uri} (up to 0.5 s)"]


def test_live_from_ros_without_a_master_gives_up_after_ros_timeout(tmp_path):
    """In a process of its own: rospy's node is process-wide, and another test may have started one."""
    _rospy_or_skip()
    save(DirectCalibration(np.hstack([np.eye(3), np.zeros((3, 1))]), 32, 24), tmp_path / "direct.json")
    uri = f"http://127.0.0.1:{_port_where_nothing_listens()}"
    env = {**os.environ, "ROS_MASTER_URI": uri, "ROS_HOSTNAME": "127.0.0.1", "JAX_PLATFORMS": "cpu"}
    command = [sys.executable, "-c", "import sys; from diffprocam.cli import main; sys.exit(main())", "live",
               "--source", "ros", "--calib", str(tmp_path / "direct.json"), "--frames", "3", "--ros-timeout", "1"]  # fmt: skip
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert time.perf_counter() - start < 60
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert lines == [
        f"live: waiting for the ROS master at {uri} (up to 1 s)",
        f"diffprocam live: error: no ROS master answered at {uri} within 1 s: start one (roscore), "
        "or point ROS_MASTER_URI at it",
    ], done.stderr


def test_version(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["--version"])
    assert caught.value.code == 0
    assert capsys.readouterr().out.strip() == f"diffprocam {__version__}"


# --- outputs that cannot be written: checked before any work ---------------------------------------


def _commands(tmp_path, out_file, out_folder):
    csv = tmp_path / "corr.csv"
    return {
        "warp": ["warp", "--calib", "rig.json", "--depth", "d.png", "--image", "i.png", "--out", out_file("p.png")],
        "calibrate camera": ["calibrate", "camera", "--images", str(tmp_path / "*.png"), "--board", "9x6",
                             "--square", "0.025", "--out", out_file("camera.json")],
        "calibrate camera --plot": ["calibrate", "camera", "--images", str(tmp_path / "*.png"), "--board", "9x6",
                                    "--square", "0.025", "--out", str(tmp_path / "camera.json"),
                                    "--plot", out_file("plot.png")],
        "calibrate procam": ["calibrate", "procam", str(tmp_path), "--out", out_file("rig.json")],
        "fit direct": ["fit", "direct", str(csv), "--projector", "64x40", "--out", out_file("direct.json")],
        "fit trifocal": ["fit", "trifocal", str(csv), "--out", out_file("trifocal.json")],
        "decode": ["decode", str(tmp_path), "--out", out_folder("decoded")],
        "simulate procam": ["simulate", "procam", "--out", out_folder("capture")],
        "simulate rgbd": ["simulate", "rgbd", "--out", out_folder("sequence")],
        "demo": ["demo", "--out", out_folder("demo")],
        "patterns graycode": ["patterns", "graycode", "--projector", "64x40", "--out", out_folder("patterns")],
        "patterns phase": ["patterns", "phase", "--projector", "64x40", "--out", out_folder("patterns")],
        "patterns checker": ["patterns", "checker", "--projector", "64x40", "--out", out_folder("patterns")],
        "patterns circles": ["patterns", "circles", "--projector", "64x40", "--out", out_folder("patterns")],
        "capture import": ["capture", "import", str(tmp_path), "--layout", "opencv-graycode", "--projector", "64x40",
                           "--board", "9x7", "--square", "0.075", "--out", out_folder("capture")],
        "convert": ["convert", str(tmp_path / "rig.json"), out_file("rig.yaml")],
    }  # fmt: skip


COMMANDS = ["warp", "calibrate camera", "calibrate camera --plot", "calibrate procam", "fit direct", "fit trifocal",
            "decode", "simulate procam", "simulate rgbd", "demo", "patterns graycode", "patterns phase",
            "patterns checker", "patterns circles", "capture import", "convert"]  # fmt: skip
OPTIONS = {"calibrate camera --plot": "--plot", "convert": "OUT"}


@pytest.mark.parametrize("command", COMMANDS)
def test_an_output_under_a_file_is_refused_before_any_work(command, tmp_path, capsys):
    blocker = tmp_path / "not_a_folder"
    blocker.write_bytes(KEEP)
    commands = _commands(tmp_path, lambda name: str(blocker / "sub" / name), lambda name: str(blocker / name))
    argv = commands[command]
    before = sorted(tmp_path.rglob("*"))
    start = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - start < 5.0  # no calibration, simulation or decoding ran first
    line = error_line(capsys.readouterr().err)
    option = OPTIONS.get(command, "--out")
    assert f"error: {option}: " in line and f"{blocker} is a file, not a folder" in line
    assert sorted(tmp_path.rglob("*")) == before and blocker.read_bytes() == KEEP


@pytest.mark.parametrize("command", ["calibrate procam", "fit direct", "simulate rgbd"])
def test_an_output_in_a_folder_that_cannot_be_written_is_refused(command, tmp_path, capsys):
    if os.geteuid() == 0:  # root writes anywhere permissions say; /proc takes no files from anyone
        parent = "/proc/diffprocam-test-output"
    else:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        parent = str(locked / "sub")
    argv = _commands(tmp_path, lambda name: f"{parent}/{name}", lambda name: f"{parent}/{name}")[command]
    assert main(argv) == 2
    assert "--out: cannot write" in error_line(capsys.readouterr().err)
    assert not os.path.exists(parent)


def test_an_output_that_is_a_folder_or_a_folder_that_is_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "rig.json").mkdir()
    assert main(["fit", "direct", "c.csv", "--projector", "64x40", "--out", str(tmp_path / "rig.json")]) == 2
    assert "is a folder" in error_line(capsys.readouterr().err)
    (tmp_path / "capture").write_bytes(KEEP)
    assert main(["simulate", "procam", "--out", str(tmp_path / "capture")]) == 2
    assert "is a file, not a folder" in error_line(capsys.readouterr().err)
    assert (tmp_path / "capture").read_bytes() == KEEP


def test_missing_output_folders_are_created(tmp_path):
    assert output_path(tmp_path / "a" / "b" / "rig.json") == tmp_path / "a" / "b" / "rig.json"
    assert (tmp_path / "a" / "b").is_dir() and not (tmp_path / "a" / "b" / "rig.json").exists()
    output_path(tmp_path / "c" / "capture", folder=True)
    assert (tmp_path / "c").is_dir() and not (tmp_path / "c" / "capture").exists()


# --- millimetres typed for metres ------------------------------------------------------------------


def test_a_square_over_half_a_metre_is_taken_for_millimetres():
    with pytest.raises(BoardSpecError, match=r"square is in metres: 25 m; did you mean 0\.025\?"):
        Board.parse("9x6", square_m=25)
    with pytest.raises(BoardSpecError, match="did you mean"):
        Board("charuco", 5, 7, 40.0, 30.0)
    assert Board.parse("9x6", square_m=0.5).square_m == 0.5


def test_calibrate_camera_refuses_square_in_millimetres(tmp_path, capsys):
    out = tmp_path / "camera.json"
    out.write_bytes(KEEP)
    argv = ["calibrate", "camera", "--images", str(tmp_path / "*.png"), "--board", "9x6", "--square", "25",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 2
    assert "square is in metres: 25 m; did you mean 0.025?" in error_line(capsys.readouterr().err)
    assert out.read_bytes() == KEEP


def test_calibrate_procam_refuses_a_capture_whose_square_is_in_millimetres(tmp_path, capsys):
    images = [PatternImage("white.png", "white"), PatternImage("black.png", "black")]
    images += [PatternImage(f"x{bit}.png", "gray", "x", bit) for bit in range(3)]
    images += [PatternImage(f"y{bit}.png", "gray", "y", bit) for bit in range(3)]
    board = {"kind": "chessboard", "inner_corners": [9, 6], "square_m": 25}
    capture = tmp_path / "capture"
    capture.mkdir()
    save(CaptureManifest(8, 8, board, PatternManifest("graycode", 8, 8, images), ["view_00"]), capture)
    out = tmp_path / "rig.json"
    out.write_bytes(KEEP)
    assert main(["calibrate", "procam", str(capture), "--out", str(out)]) == 2
    line = error_line(capsys.readouterr().err)
    assert "capture.json: board: square is in metres: 25 m; did you mean 0.025?" in line
    assert out.read_bytes() == KEEP
    assert sorted(p.name for p in tmp_path.iterdir()) == ["capture", "rig.json"]  # no figures either


def test_calibrate_procam_refuses_a_skewed_camera(tmp_path, capsys):
    """The procam fit's camera has no skew: a camera with one is refused before any decoding, not held
    fixed without it."""
    camera = Camera(
        500.0, 500.0, 320.0, 240.0, 640, 480, dist=np.array([0.1, -0.02, 0.0, 0.0, 0.0]), skew=0.8
    )
    save(Calibration(camera), tmp_path / "camera.json")
    out = tmp_path / "rig.json"
    out.write_bytes(KEEP)
    argv = ["calibrate", "procam", str(tmp_path / "no-capture-needed"), "--camera", str(tmp_path / "camera.json"),
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 2
    assert "the procam fit's camera has no skew, and this camera's skew 0.8" in error_line(
        capsys.readouterr().err
    )
    assert out.read_bytes() == KEEP
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera.json", "rig.json"]
