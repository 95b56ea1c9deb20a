"""``make install`` compiles the warp's rasteriser ahead of the first real warp."""

from diffprocam.render import compile_warp
from diffprocam.render._mesh_raster import _rasterize


def test_compile_warp_leaves_the_rasteriser_compiled():
    compile_warp()
    assert len(_rasterize.signatures) >= 1
