"""What sources and sinks raise to tell the live loop something it must handle rather than count as a bug."""


class SourceDisconnected(Exception):
    """The device or stream is gone for now; the loop retries ``read()`` with backoff until it is back."""


class SourceExhausted(Exception):
    """A finite source (a recording that does not loop) has no more frames; the loop ends cleanly."""


class MissingDependency(ImportError):
    """An optional extra (pygame, pyrealsense2, rosbags) is needed for the requested source or sink."""

    def __init__(self, module: str, extra: str | None, what: str, install: str | None = None):
        install = install or f"pip install 'diffprocam[{extra}]' (or pip install {module})"
        super().__init__(f"{what} needs the Python package '{module}', which is not installed: {install}")
        self.name = module


class SinkUnavailable(OSError):
    """A sink that cannot open (no such display, no video device): nothing the loop makes could be shown, so
    :meth:`~runtime.LiveLoop.run` ends and raises this, the opening error as its ``__cause__``."""


class RosMasterUnavailable(OSError):
    """No ROS master answered at ``ROS_MASTER_URI`` within the time given (rospy itself would wait forever)."""
