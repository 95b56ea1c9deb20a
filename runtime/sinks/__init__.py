"""Where projector frames go: nothing, PNG files, a video file, a fullscreen window, a ROS topic (:func:`open_sink`)."""

from .files import DirectorySink as DirectorySink
from .files import NullSink as NullSink
from .files import VideoSink as VideoSink
from .window import WindowSink as WindowSink
from .window import identification_pattern as identification_pattern


def open_sink(spec: str, size, fps: float = 30.0, on_quit=None, identify_s: float = 2.0):
    """A sink from its command-line spec: ``null``, ``dir:PATH``, ``video:PATH``, ``window[:N]``,
    ``ros[:TOPIC]`` (publishes ``sensor_msgs/Image``).

    **Arguments:** ``size``: ``(W, H)`` of the projector frames; ``fps``: a video file's rate;
    ``on_quit``: a window's close callback; ``identify_s``: how long a window shows its identification
    pattern.
    """
    kind, _, arg = spec.partition(":")
    if kind == "null" and not arg:
        return NullSink()
    if kind == "dir" and arg:
        return DirectorySink(arg)
    if kind == "video" and arg:
        return VideoSink(arg, fps)
    if kind == "window":
        if arg and not arg.isdigit():
            raise ValueError(f"sink {spec!r}: expected window or window:N with N a display number")
        return WindowSink(size, display=int(arg or 0), identify_s=identify_s, on_quit=on_quit)
    if kind == "ros":
        from ..ros import RosImageSink

        return RosImageSink(arg or "projector/image")
    raise ValueError(f"sink {spec!r}: expected null, dir:PATH, video:PATH, window[:N] or ros[:TOPIC]")
