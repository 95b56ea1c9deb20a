"""Photometric refinement of a projector–camera calibration from RGB-D frames of ordinary content, and the
frames folder it reads and the simulator writes.

A frames folder holds one sub-folder per frame, ``DIR/000``, ``DIR/001``, …::

    DIR/NNN/projector.png   the content the projector showed: 8-bit grey or colour, the projector's size
    DIR/NNN/camera.png      the camera image taken while it was shown: 8-bit, registered to the depth
    DIR/NNN/depth.png       the camera-frame z-depth: 16-bit millimetres, 0 = no reading

:func:`refine` composes the rendering package's forward image model
(:func:`~diffprocam.render.projector_light`, :func:`~diffprocam.render.projector_visibility`) with the
fitting package's coarse-to-fine Levenberg–Marquardt (:func:`~diffprocam.fit.refine_photometric`); see
those for the model and the solver.
"""

import dataclasses
import pathlib
from collections.abc import Callable, Sequence

import cv2
import numpy as np

from ..fit import PhotometricOptions, refine_photometric
from ..io import Calibration
from ..render import blurred_content, projector_light, projector_visibility
from ._images import write_image

_DEPTH_SCALE = 0.001  # metres per unit of depth.png
_MIN_CONTENT_RANGE = 8  # grey levels: a projector image flatter than this carries no information
_MAX_DEPTH_SPREAD = 0.02  # relative: a pixel whose depth differs more between frames has moved
FRAME_FILES = ("projector.png", "camera.png", "depth.png")


class FrameError(ValueError):
    """A frame that cannot be used, named with what is wrong with it: a missing or unreadable file,
    images of the wrong size, no valid depth, content without information."""


@dataclasses.dataclass(frozen=True)
class RefineFrame:
    """One frame. **Fields:** ``projector``: the content shown, uint8 ``(Hp, Wp)`` or ``(Hp, Wp, 3)``;
    ``camera``: the camera image, uint8 ``(h, w)`` or ``(h, w, 3)``; ``depth``: z-depth in metres,
    ``(h, w)``, 0/NaN/inf = none; ``name``: how errors call it (the folder, or ``frame K``)."""

    projector: np.ndarray
    camera: np.ndarray
    depth: np.ndarray
    name: str = ""


def _read(path: pathlib.Path, name: str, depth: bool) -> np.ndarray:
    if not path.is_file():
        raise FrameError(f"{name}: {path.name} is missing")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise FrameError(f"{name}: {path.name} is not a readable image")
    if depth and (image.dtype != np.uint16 or image.ndim != 2):
        raise FrameError(f"{name}: {path.name} must be 16-bit single-channel millimetres, got {image.dtype} "
                         f"with {1 if image.ndim == 2 else image.shape[2]} channels")  # fmt: skip
    if not depth and image.dtype != np.uint8:
        raise FrameError(f"{name}: {path.name} must be an 8-bit image, got {image.dtype}")
    if image.ndim == 3:
        image = cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2RGB)
    return image


def read_frames(folder) -> list[RefineFrame]:
    """The frames of a frames folder (module docstring), in the order of their names.

    **Raises:** :class:`FrameError` naming the folder or frame when there are no frame folders or a file
    is missing or of the wrong kind (sizes and content are checked by :func:`refine`).
    """
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise FrameError(f"{folder}: not a folder of frames (expected {folder}/000/projector.png, ...)")
    names = sorted(p for p in folder.iterdir() if p.is_dir() and p.name.isdigit())
    if not names:
        raise FrameError(f"{folder}: no frame folders 000, 001, ... with {', '.join(FRAME_FILES)}")
    frames = []
    for sub in names:
        name = str(sub)
        projector, camera, depth = (_read(sub / f, name, f == "depth.png") for f in FRAME_FILES)
        frames.append(RefineFrame(projector, camera, depth.astype(np.float32) * _DEPTH_SCALE, name))
    return frames


def write_frames(folder, frames: Sequence[RefineFrame]) -> None:
    """Write ``frames`` as a frames folder (depth rounded to millimetres)."""
    folder = pathlib.Path(folder)
    for k, frame in enumerate(frames):
        sub = folder / f"{k:03d}"
        sub.mkdir(parents=True, exist_ok=True)
        for file, image in (("projector.png", frame.projector), ("camera.png", frame.camera)):
            image = np.asarray(image)
            write_image(sub / file, cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image)
        depth = np.asarray(frame.depth, np.float64)
        mm = np.where(np.isfinite(depth) & (depth > 0), np.round(depth / _DEPTH_SCALE), 0)
        write_image(sub / "depth.png", np.clip(mm, 0, 65535).astype(np.uint16))


def _grey(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    return image.astype(np.float64).mean(axis=-1) if image.ndim == 3 else image.astype(np.float64)


def check_frames(calibration: Calibration, frames: Sequence[RefineFrame]) -> None:
    """The checks :func:`refine` makes before any work: at least three frames; every projector image of
    the projector's size with a range of grey levels; every camera and depth image of the camera's
    size; depth in every frame.

    **Raises:** :class:`FrameError` naming the first bad frame.
    """
    if len(frames) < 3:
        raise FrameError(f"expected at least 3 frames of different content, got {len(frames)}: the fit "
                         "eliminates each pixel's albedo and room light, two unknowns per pixel")  # fmt: skip
    (pw, ph), (cw, ch) = calibration.projector.size, calibration.camera.size
    for k, frame in enumerate(frames):
        name = frame.name or f"frame {k}"
        projector, camera, depth = (np.asarray(a) for a in (frame.projector, frame.camera, frame.depth))
        if projector.shape[:2] != (ph, pw):
            raise FrameError(f"{name}: projector image is {projector.shape[1]}x{projector.shape[0]}, "
                             f"the calibrated projector is {pw}x{ph}")  # fmt: skip
        for what, image in (("camera image", camera), ("depth image", depth)):
            if image.shape[:2] != (ch, cw):
                raise FrameError(f"{name}: {what} is {image.shape[1]}x{image.shape[0]}, "
                                 f"the calibrated camera is {cw}x{ch}")  # fmt: skip
        grey = _grey(projector)
        if float(grey.max() - grey.min()) < _MIN_CONTENT_RANGE:
            raise FrameError(f"{name}: the projector image is uniform (grey levels {grey.min():.0f}-"
                             f"{grey.max():.0f}): it carries no information about the calibration")  # fmt: skip
        if not np.any(np.isfinite(depth) & (depth > 0)):
            raise FrameError(f"{name}: the depth image has no valid reading (all 0)")


def static_depth(frames: Sequence[RefineFrame]) -> np.ndarray:
    """One depth image of a static scene from its frames: the mean where every frame has a reading and
    the readings agree within 2 %, else 0 (the pixel moved, or sits on an edge)."""
    depths = np.stack([np.asarray(f.depth, np.float64) for f in frames])
    valid = np.all(np.isfinite(depths) & (depths > 0), axis=0)
    safe = np.where(valid, depths, 1.0)
    steady = safe.max(axis=0) <= safe.min(axis=0) * (1 + _MAX_DEPTH_SPREAD)
    return np.where(valid & steady, safe.mean(axis=0), 0.0)


def refine(
    calibration,
    frames,
    progress: Callable[[str], None] | None = None,
    options: PhotometricOptions | None = None,
) -> Calibration:
    """Refine a projector–camera calibration from RGB-D frames taken while projecting ordinary content.

    **Arguments:** ``calibration``: a ``Calibration`` with a projector, or a
    :class:`~diffprocam.models.ProcamRig` (its camera: the RGB-D camera, colour registered to depth);
    ``frames``: a frames folder (module docstring) or a sequence of :class:`RefineFrame` (anything with
    ``projector``, ``camera``, ``depth`` in metres) of a static scene, at least three of different
    content; ``progress``: called with a line per pyramid level; ``options``: see
    :class:`~diffprocam.fit.PhotometricOptions` (the camera's intrinsics stay fixed unless
    ``free_camera``).

    **Returns:** the refined ``Calibration`` (camera unchanged unless asked; projector intrinsics and
    ``T_projector_camera`` refined), with ``std`` the parameters' standard deviations and ``extra``
    their covariance and the refinement's summary (``"photometric_refinement"``).

    **Raises:** :class:`FrameError` (naming the frame) for frames of the wrong size, without depth or
    with uniform content, before any work.
    """
    import jax

    jax.config.update("jax_enable_x64", True)
    if not isinstance(calibration, Calibration):
        calibration = Calibration.from_rig(calibration)
    if calibration.projector is None:
        raise ValueError("calibration: a camera alone; refinement needs a camera + projector rig")
    if isinstance(frames, (str, pathlib.Path)):
        frames = read_frames(frames)
    frames = [
        f if isinstance(f, RefineFrame) else RefineFrame(f.projector, f.camera, f.depth) for f in frames
    ]
    check_frames(calibration, frames)
    depth = static_depth(frames)
    if not depth.any():
        raise FrameError("the frames' depth images have no pixel measured in all of them alike: "
                         "the scene moved, or the frames are of different scenes")  # fmt: skip
    content = np.stack([np.asarray(f.projector) for f in frames])
    camera = np.stack([_grey(f.camera) for f in frames])
    say = progress or (lambda _: None)
    say(f"refine: {len(frames)} frames, camera {calibration.camera.width}x{calibration.camera.height}, "
        f"projector {calibration.projector.width}x{calibration.projector.height}")  # fmt: skip
    result = refine_photometric(calibration.rig, content, camera, depth, projector_light, projector_visibility,
                                blurred_content, options or PhotometricOptions(), progress=say)  # fmt: skip
    rig = result.rig
    std = {"parameters": result.std, "T_projector_camera_units": "rvec radians, t metres"}
    summary = {
        "frames": len(frames), "pixels": result.pixels, "rms_grey": result.rms, "noise_sigma_grey": result.sigma,
        "gamma": result.gamma,
        "levels": [dataclasses.asdict(level) for level in result.levels],
    }  # fmt: skip
    extra = dict(calibration.extra or {})
    extra.update({"photometric_refinement": summary, "parameter_names": list(result.names),
                  "covariance": result.cov.tolist()})  # fmt: skip
    return Calibration(rig.camera, rig.projector, rig.T_projector_camera, std=std,
                       views=calibration.views, extra=extra)  # fmt: skip


def simulate_refine_frames(
    out, frames: int = 4, seed: int = 0, scale: float = 1.0, bump_deg: float = 0.8, bump_mm: float = 8.0,
    focal_error: float = 0.01, progress: Callable[[str], None] | None = None,
) -> dict:  # fmt: skip
    """Simulated frames of ordinary content for :func:`refine`, with the true rig and a stale calibration.

    Renders ``frames`` images of 1/f-noise content (:func:`~diffprocam.sim.ordinary_content`) projected
    onto the table with boxes (:func:`~diffprocam.sim.table_scene`) by the 640×480 RGB-D camera and
    1280×800 projector of :func:`~diffprocam.sim.photometric_rig` (``scale`` shrinks both) and writes
    ``out/NNN/{projector,camera,depth}.png``, ``out/truth.json`` (the rig that rendered them) and
    ``out/stale.json``: the same rig with the projector bumped by ``bump_deg`` degrees and ``bump_mm``
    millimetres (:func:`~diffprocam.sim.bump_projector`) and its focal length off by ``focal_error``.

    **Returns:** ``{"frames", "truth", "stale", "stale_error_px": {"mean", "p95"}}``: the paths and the
    stale calibration's mapping error on the scene.
    """
    import jax

    from ..io import save
    from ..models import ProcamRig, Projector
    from ..render import projector_mapping_error
    from ..sim import bump_projector, ordinary_content, photometric_rig, simulate_photometric_frames

    jax.config.update("jax_enable_x64", True)
    out = pathlib.Path(out)
    rig = photometric_rig(scale)
    say = progress or (lambda _: None)
    say(f"simulate: {frames} frames on a {rig.camera.width}x{rig.camera.height} camera ...")
    content = ordinary_content(rig.projector.size, frames, seed=seed + 1)
    rendered, world = simulate_photometric_frames(rig, content, seed=seed)
    write_frames(out, [RefineFrame(np.asarray(f.projector), np.asarray(f.camera), np.asarray(f.depth))
                       for f in rendered])  # fmt: skip
    p = rig.projector
    stale_projector = Projector(p.fx * (1 + focal_error), p.fy * (1 + focal_error), p.cx, p.cy, p.width, p.height,
                                dist=p.dist)  # fmt: skip
    stale = ProcamRig(
        rig.camera, stale_projector, bump_projector(rig.T_projector_camera, bump_deg, bump_mm / 1000, seed)
    )
    save(Calibration.from_rig(rig), out / "truth.json")
    save(Calibration.from_rig(stale), out / "stale.json")
    lit = projector_visibility(rig, world.true_depth)
    error = projector_mapping_error(stale, rig, world.true_depth, lit)
    return {"frames": str(out), "truth": str(out / "truth.json"), "stale": str(out / "stale.json"),
            "stale_error_px": {"mean": float(np.nanmean(error)), "p95": float(np.nanpercentile(error, 95))}}  # fmt: skip
