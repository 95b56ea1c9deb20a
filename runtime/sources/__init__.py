"""Where depth frames come from: the simulator, recorded folders, ROS bags, OpenCV cameras, RealSense (:func:`open_source`).

A source has ``read() -> Frame | None`` (``None``: no frame in time), raises
:class:`~runtime.errors.SourceDisconnected` while its device is gone (and reopens it on a later read) and
:class:`~runtime.errors.SourceExhausted` at the end of a finite recording, has ``close()`` and a
``camera_size`` ``(w, h)`` attribute.
"""

from .bag import BagSource as BagSource
from .bag import image_to_array as image_to_array
from .pacing import Pacer as Pacer
from .realsense import RealSenseSource as RealSenseSource
from .recorded import DirectorySource as DirectorySource
from .recorded import find_sequence as find_sequence
from .sim import PhotometricSimSource as PhotometricSimSource
from .sim import SimSource as SimSource
from .sim import render_rgbd as render_rgbd
from .video import VideoSource as VideoSource


def open_source(spec: str, fps: float | None = 30.0, depth_scale: float = 0.001, camera_size=None,
                cycle: int = 30, sim_scale: float = 1.0, seed: int = 0):  # fmt: skip
    """A source from its command-line spec: ``sim``, ``dir:PATH``, ``bag:PATH``, ``ros[:TOPIC]``, ``video:DEV``,
    ``realsense``.

    **Arguments:** ``fps``: playback rate of simulated and recorded sources (``None``: as fast as read);
    ``depth_scale``: metres per depth-PNG unit; ``camera_size``: ``(w, h)`` video frames are resized to;
    ``cycle``: frames the simulator pre-renders; ``sim_scale``: image scale of the simulated rig;
    ``seed``: the simulated scene's paths and noise.
    """
    kind, _, arg = spec.partition(":")
    if kind == "sim" and not arg:
        from diffprocam.sim import default_rgbd_rig

        return SimSource(rig=default_rgbd_rig(sim_scale), fps=fps, cycle=cycle, seed=seed)
    if kind == "dir" and arg:
        return DirectorySource(arg, depth_scale=depth_scale, fps=fps)
    if kind == "bag" and arg:
        return BagSource(arg, depth_scale=depth_scale, fps=fps)
    if kind == "ros":
        from ..ros import RosDepthSource

        return RosDepthSource(arg or "depth", depth_scale=depth_scale)
    if kind == "video" and arg:
        return VideoSource(arg, camera_size=camera_size)
    if kind == "realsense" and not arg:
        return RealSenseSource()
    raise ValueError(
        f"source {spec!r}: expected sim, dir:PATH, bag:PATH, ros[:TOPIC], video:DEV or realsense"
    )
