"""Depth frames of a recording, a device or a bag, through the live runtime's sources, for the commands
that work frame by frame (``touch``, ``track person``).

A recording plays once, as fast as it is read; a device or a bag until it ends or the command stops. The
depth images must have the camera's size: a recording of another camera is an error, not a rescale.
"""

from . import CommandError

SOURCES = "dir:DIR, sim, realsense or bag:PATH"


def parse_source(spec: str, depth_scale: float) -> tuple[str, str]:
    """``(kind, argument)`` of a ``--source`` spec of :data:`SOURCES`, its ``--depth-scale`` checked.

    **Raises:** :class:`CommandError` naming the option.
    """
    kind, _, arg = spec.partition(":")
    if not ((kind in ("dir", "bag") and arg) or (kind in ("sim", "realsense") and not arg)):
        raise CommandError(f"--source: expected {SOURCES}, got {spec!r}")
    if not depth_scale > 0:
        raise CommandError(f"--depth-scale: expected a positive number of metres per unit, got {depth_scale}")
    return kind, arg


def depth_frames(spec: str, depth_scale: float, size):
    """``(index, t, depth)`` of ``spec`` (``dir:PATH``, ``bag:PATH``, ``realsense``, …), depth in metres
    ``(h, w)``, ``t`` the capture time in seconds (``perf_counter``, as the source stamps it).

    **Raises:** :class:`CommandError` when the source cannot open (a missing extra) or its depth is not
    ``size`` ``(w, h)``; the message names ``--source``.
    """
    import runtime
    from runtime.sources import BagSource, DirectorySource

    kind, _, arg = spec.partition(":")
    try:
        if kind == "dir":
            source = DirectorySource(arg, depth_scale=depth_scale, fps=None, loop=False)
        elif kind == "bag":
            source = BagSource(arg, depth_scale=depth_scale, fps=None, loop=False)
        else:
            source = runtime.open_source(spec, fps=None, depth_scale=depth_scale)
    except runtime.MissingDependency as error:
        raise CommandError(str(error)) from error
    if tuple(source.camera_size) != tuple(size):
        source.close()
        raise CommandError(f"--source {spec}: depth is {source.camera_size[0]}x{source.camera_size[1]}, "
                           f"the camera is {size[0]}x{size[1]}")  # fmt: skip
    return _frames(source)


def _frames(source):
    import runtime

    try:
        while True:
            try:
                frame = source.read()
            except runtime.SourceExhausted:
                return
            if frame is not None:
                yield frame.index, frame.t_capture, frame.depth
    finally:
        source.close()
