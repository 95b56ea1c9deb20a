"""Every shipped source and sink has the members, with the signatures, of its Protocol."""

import inspect

import cv2
import numpy as np
import pytest
from runtime_fakes import CountingSource

import runtime.sinks
import runtime.sources
from runtime import FaultInjector, Sink, Source, ThreadBoundSink
from runtime.ros import RosDepthSource, RosImageSink
from runtime.sinks import DirectorySink, NullSink, VideoSink, WindowSink
from runtime.sources import DirectorySource, SimSource, VideoSource


def _shipped(module, suffix):
    return [obj for name, obj in vars(module).items() if isinstance(obj, type) and name.endswith(suffix)]


SOURCES = [*_shipped(runtime.sources, "Source"), RosDepthSource, FaultInjector]
SINKS = [*_shipped(runtime.sinks, "Sink"), RosImageSink]


def _methods(protocol):
    return [name for name, _ in inspect.getmembers(protocol, inspect.isfunction) if not name.startswith("_")]


def _parameters(function):
    return [(p.name, p.kind, p.default) for p in inspect.signature(function).parameters.values()]


def test_the_shipped_lists_are_complete():
    assert {c.__name__ for c in SOURCES} >= {"BagSource", "DirectorySource", "RealSenseSource", "SimSource",
                                            "VideoSource", "RosDepthSource", "FaultInjector"}  # fmt: skip
    assert {c.__name__ for c in SINKS} >= {
        "NullSink",
        "DirectorySink",
        "VideoSink",
        "WindowSink",
        "RosImageSink",
    }


@pytest.mark.parametrize(
    "cls, protocol",
    [(c, Source) for c in SOURCES] + [(c, ThreadBoundSink if c is WindowSink else Sink) for c in SINKS],
    ids=lambda x: x.__name__,
)
def test_methods_have_the_protocol_signatures(cls, protocol):
    for name in _methods(protocol):
        assert _parameters(getattr(cls, name)) == _parameters(getattr(protocol, name)), (
            f"{cls.__name__}.{name}"
        )


def _video(path):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (16, 12))
    writer.write(np.zeros((12, 16, 3), np.uint8))
    writer.release()
    return path


def _depth_folder(path):
    (path / "depth").mkdir(parents=True)
    cv2.imwrite(str(path / "depth" / "0000.png"), np.full((6, 8), 1500, np.uint16))
    return path


def test_constructed_sources_and_sinks_are_instances_of_their_protocol(tmp_path):
    from diffprocam.sim import default_rgbd_rig

    sources = [
        DirectorySource(_depth_folder(tmp_path / "recording"), fps=None),
        VideoSource(str(_video(tmp_path / "clip.avi"))),
        SimSource(rig=default_rgbd_rig(0.05), fps=None, cycle=2),
        FaultInjector(CountingSource()),
    ]
    for source in sources:
        assert isinstance(source, Source), type(source).__name__
        w, h = source.camera_size
        assert source.read().depth.shape == (h, w)
        source.close()
    sinks = [NullSink(), DirectorySink(tmp_path / "frames"), VideoSink(tmp_path / "out.avi")]
    for sink in sinks:
        assert isinstance(sink, Sink) and not isinstance(sink, ThreadBoundSink), type(sink).__name__
    pytest.importorskip("pygame")
    assert isinstance(WindowSink((8, 8)), ThreadBoundSink)


def test_a_users_object_needs_no_base_class():
    class Printer:
        def write(self, image):
            pass

        def close(self):
            pass

    assert isinstance(Printer(), Sink) and not isinstance(Printer(), Source)
