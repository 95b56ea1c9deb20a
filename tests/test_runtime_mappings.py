"""The live loop compiles a fixed set of programs: a robot's process does not creep towards the kernel's
limit on memory mappings (each compiled XLA CPU program holds a few), however long it runs."""

import pathlib

import pytest

import runtime
from diffprocam.render import Warper
from runtime.content import Grid, Layers, Spotlight
from runtime.sinks import NullSink

maps = pathlib.Path("/proc/self/maps")


def mappings() -> int:
    return len(maps.read_text().splitlines())


class MappingCountingSink(NullSink):
    """A null sink that counts the process's memory mappings when it writes its ``at``-th frame."""

    def __init__(self, at: int):
        super().__init__()
        self.at, self.count = at, None

    def write(self, image) -> None:
        super().write(image)
        if self.frames == self.at:
            self.count = mappings()


@pytest.mark.skipif(not maps.exists(), reason="memory mappings are counted from Linux's /proc/self/maps")
def test_mappings_stop_growing_once_the_loop_is_running():
    source = runtime.open_source("sim", fps=None, cycle=6, sim_scale=0.125, seed=0)
    warper = Warper(source.rig.procam, camera_size=source.camera_size)
    content = Layers(Grid(spacing=32, thickness=1, colour=(0, 160, 0)), Spotlight(label="tracked"))
    sink = MappingCountingSink(at=20)
    result = runtime.LiveLoop(source, content, warper, sink).run(frames=600)
    assert result.frames == 600 and sink.count is not None
    # A program compiled per frame would add about three mappings a frame, some 1 700 here.
    assert mappings() - sink.count < 20, (sink.count, mappings())
