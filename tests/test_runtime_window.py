"""The window sink for real: an X server (Xvfb) shows the frame, and a screenshot of it equals the frame.

Needs Debian's ``xvfb`` (the X server) and ``x11-apps`` (``xwd``, the screenshot), installed here through
apt when missing and possible, and pygame (the ``[display]`` extra); skipped with the reason otherwise.
"""

import os
import shutil
import struct
import subprocess
import time

import numpy as np
import pytest
from runtime_fakes import CountingSource, apt_install

from runtime import LiveLoop
from runtime.sinks import WindowSink, identification_pattern

W, H = 320, 200


def _ensure_tools():
    missing = [tool for tool in ("Xvfb", "xwd") if shutil.which(tool) is None]
    if missing:
        apt_install("xvfb", "x11-apps")
        missing = [tool for tool in ("Xvfb", "xwd") if shutil.which(tool) is None]
    if missing:
        pytest.skip(
            f"{' and '.join(missing)} not available (Debian packages xvfb, x11-apps) and apt cannot install them"
        )


@pytest.fixture(scope="module")
def xdisplay():
    pytest.importorskip("pygame", reason="pygame (the [display] extra) is not installed")
    _ensure_tools()
    number = 90 + os.getpid() % 100
    server = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", f"{W}x{H}x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    display = f":{number}"
    for _ in range(100):
        if subprocess.run(["xwd", "-root", "-display", display], capture_output=True).returncode == 0:
            break
        time.sleep(0.05)
    else:
        server.kill()
        pytest.skip("Xvfb did not start")
    old = {k: os.environ.get(k) for k in ("DISPLAY", "SDL_VIDEODRIVER")}
    os.environ["DISPLAY"], os.environ["SDL_VIDEODRIVER"] = display, "x11"
    yield display
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    server.terminate()
    server.wait(5)


def screenshot(display) -> np.ndarray:
    """The X root window as uint8 RGB, from ``xwd`` (XWD: a big-endian header, colour map, then pixels)."""
    data = subprocess.run(
        ["xwd", "-root", "-silent", "-display", display], capture_output=True, check=True
    ).stdout
    fields = struct.unpack(">25I", data[:100])
    header_size, width, height = fields[0], fields[4], fields[5]
    byte_order, bits_per_pixel, bytes_per_line, ncolors = fields[7], fields[11], fields[12], fields[19]
    red_mask = fields[14]
    assert bits_per_pixel == 32, f"expected a 24-bit screen in 32-bit pixels, got {bits_per_pixel}"
    start = header_size + 12 * ncolors
    rows = np.frombuffer(data[start : start + bytes_per_line * height], np.uint8).reshape(
        height, bytes_per_line
    )
    pixels = rows[:, : 4 * width].reshape(height, width, 4)
    if byte_order == 0:  # LSBFirst: B, G, R, pad in memory
        bgr = pixels[..., :3] if red_mask == 0xFF0000 else pixels[..., 2::-1]
    else:
        bgr = pixels[..., 3:0:-1] if red_mask == 0xFF0000 else pixels[..., 1:]
    return np.ascontiguousarray(bgr[..., ::-1])


def settle(display, expected, timeout=3.0):
    """The screenshot, retried until it shows ``expected`` (the X server draws asynchronously)."""
    end = time.perf_counter() + timeout
    while True:
        shot = screenshot(display)
        if np.array_equal(shot, expected) or time.perf_counter() > end:
            return shot
        time.sleep(0.05)


def test_screenshot_equals_the_identification_pattern_then_the_frame(xdisplay):
    sink = WindowSink((W, H), display=0, identify_s=0.05)
    sink.open()
    try:
        pattern = identification_pattern(W, H, 0)
        np.testing.assert_array_equal(settle(xdisplay, pattern), pattern)
        frame = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
        sink.write(frame)
        np.testing.assert_array_equal(settle(xdisplay, frame), frame)
    finally:
        sink.close()


def test_the_loop_drives_the_window_from_its_output_thread(xdisplay):
    """Through the live loop (the window opens in the output thread): the screen shows the last frame written."""
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    sent = []

    def image_for(index):
        return np.stack([(u + index) % 256, (v + 3 * index) % 256, np.full_like(u, 77)], -1).astype(np.uint8)

    class RecordingWindow(WindowSink):
        def write(self, image):
            super().write(image)
            sent.append(image)

    sink = RecordingWindow((W, H), display=0, identify_s=0.0)
    loop = LiveLoop(CountingSource(shape=(H, W), fps=60.0), lambda frame: image_for(frame.index),
                    lambda depth, image: image, sink)  # fmt: skip
    result = loop.run(frames=20)
    try:
        assert result.health["written"] == len(sent) >= 1 and result.health["sink_errors"] == 0
        np.testing.assert_array_equal(settle(xdisplay, sent[-1]), sent[-1])
    finally:
        sink.close()


def test_a_display_that_does_not_exist_is_named(xdisplay):
    sink = WindowSink((W, H), display=3, identify_s=0.0)
    with pytest.raises(ValueError, match=r"display 3 does not exist \(1 found"):
        sink.open()
