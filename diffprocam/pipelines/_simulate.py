"""Synthetic data with ground truth: projector–camera capture sets and RGB-D sequences, written to folders.

Both run the simulator of :mod:`diffprocam.sim` on its built-in rigs
(:func:`~diffprocam.sim.default_procam_rig`, :func:`~diffprocam.sim.default_rgbd_rig`) and write what a
real capture would hold, plus ``truth.json`` with the rig that made it. Every random draw comes from
``seed`` (image ``j`` of view ``i`` draws its noise from ``fold_in(fold_in(key(seed), i), j)``, frame
``i`` from ``fold_in(key(seed), i)``), so the same arguments render the same data. Truth is written in
float64; the rendering runs in float32, the precision of its rays.
"""

import dataclasses
import pathlib
from collections.abc import Callable

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from ..io import Calibration, FileFormatError, load, save
from ..io._calibration import device_to_json, transform_to_json
from ..models import ProcamRig, RigidTransform
from ..sim import (
    ROOM_LIGHT_MODEL,
    Chessboard,
    ImagingModel,
    MovingScene,
    board_scene,
    camera_rays,
    capture,
    default_procam_rig,
    default_rgbd_rig,
    depth_to_millimetres,
    render_rgbd_frame,
    sample_board_poses,
    trace_procam_geometry,
)
from ..structured_light import CaptureManifest, PatternManifest, gray_code_patterns
from ._errors import SettingError
from ._images import write_image

# The board every simulated capture holds, as capture.json and truth.json describe it.
_BOARD = {"kind": "chessboard", "inner_corners": [9, 6], "square_m": 0.03, "margin_m": 0.02}


def _check_settings(scale: float, supersample: int, noise: float) -> None:
    if not 0.05 <= scale <= 4:
        raise SettingError("scale", f"expected a factor between 0.05 and 4, got {scale}")
    if not 1 <= supersample <= 8:
        raise SettingError("supersample", f"expected 1 to 8, got {supersample}")
    if noise < 0:
        raise SettingError("noise", f"expected a sigma >= 0, got {noise}")


def _read_patterns(folder: pathlib.Path, width: int, height: int) -> tuple[np.ndarray, PatternManifest]:
    """The images of the pattern set in ``folder`` (``patterns.json`` and its PNGs), ``(N, height, width)``."""
    manifest = load(folder / "patterns.json")
    if not isinstance(manifest, PatternManifest):
        raise FileFormatError(folder / "patterns.json", "", "expected a diffprocam.patterns/1 file")
    if (manifest.projector_width, manifest.projector_height) != (width, height):
        raise FileFormatError(
            folder / "patterns.json",
            "",
            f"patterns are {manifest.projector_width}x{manifest.projector_height} but the simulated projector "
            f"is {width}x{height} (write a set with diffprocam patterns graycode --projector {width}x{height}, "
            "or change --scale)",
        )
    images = []
    for entry in manifest.images:
        image = cv2.imread(str(folder / entry.file), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise FileFormatError(folder / entry.file, "", "missing or not an image")
        if image.shape != (height, width):
            raise FileFormatError(
                folder / entry.file, "", f"expected {width}x{height}, got {image.shape[1]}x{image.shape[0]}"
            )
        images.append(image)
    return np.stack(images), manifest


def _board_at(pose: RigidTransform) -> Chessboard:
    return Chessboard(pose, _BOARD["inner_corners"], _BOARD["square_m"], _BOARD["margin_m"])


def simulate_procam_capture(
    out: str | pathlib.Path,
    *,
    views: int = 9,
    seed: int = 0,
    scale: float = 1.0,
    noise: float = 1.0,
    supersample: int = 3,
    patterns: str | pathlib.Path | None = None,
    rig: ProcamRig | None = None,
    progress: Callable[[str], None] | None = None,
) -> CaptureManifest:
    """Render a projector–camera calibration capture set into ``out``.

    A chessboard (9×6 inner corners, 30 mm squares) is held in ``views`` poses (0.5–1 m away, tilted up to 35°, the
    whole sheet inside the camera and the projector) and lit by each image of a pattern set, on the
    default 1280×960 camera + 1280×800 projector rig scaled by ``scale``.

    **Arguments:**
    - ``out``: the folder to write (created if needed).
    - ``views``: board poses, at least 1; ``seed``: poses and camera noise.
    - ``scale``: image size factor of every device, same optics (0.05 to 4).
    - ``noise``: camera noise σ in grey levels (≥ 0); ``supersample``: rays per pixel side (1 to 8).
    - ``patterns``: a folder with ``patterns.json`` and its images (as ``diffprocam patterns`` writes
      them) of the simulated projector's size, to render instead of the project's Gray code.
    - ``rig``: the rig to render instead of the default one (e.g. one of
      :func:`~diffprocam.sim.lens_procam_rig`'s, whose lenses have a real ``k3``); ``scale`` must then be 1.
    - ``progress``: called with one line per view (its distance and tilt).

    **Returns:** the :class:`~diffprocam.structured_light.CaptureManifest` written as
    ``out/capture.json``; the images are ``out/view_XX/<pattern file>``, and ``out/truth.json`` is the
    true rig (a ``diffprocam.calibration/1`` file) with every view's ``T_camera_board`` in ``views``
    and the board and simulator settings in ``extra``.

    **Raises:** :class:`SettingError` for a setting outside its range;
    :class:`~diffprocam.io.FileFormatError` for a pattern set that is not of the simulated projector's
    size or lacks an image; ``OSError`` when a file cannot be written.
    """
    jax.config.update("jax_enable_x64", True)
    say = progress or (lambda text: None)
    _check_settings(scale, supersample, noise)
    if views < 1:
        raise SettingError("views", f"expected at least 1, got {views}")
    if rig is not None and scale != 1.0:
        raise SettingError("scale", f"a given rig is rendered at its own size: expected 1, got {scale}")
    out = pathlib.Path(out)
    rig = rig if rig is not None else default_procam_rig(scale)
    width, height = rig.projector.width, rig.projector.height
    if patterns is not None:
        images, manifest = _read_patterns(pathlib.Path(patterns), width, height)
    else:
        images, manifest = gray_code_patterns(width, height)
    board = _board_at(RigidTransform.identity())
    poses = sample_board_poses(rig, board, views, seed)
    model = ImagingModel(noise_sigma=noise, supersample=supersample)
    rays = camera_rays(rig.camera, supersample)
    images = jnp.asarray(images, jnp.uint8)
    key = jax.random.key(seed)
    out.mkdir(parents=True, exist_ok=True)
    names, truth_views = [], []
    for i, pose in enumerate(poses):
        name = f"view_{i:02d}"
        (out / name).mkdir(exist_ok=True)
        geometry = trace_procam_geometry(board_scene(_board_at(pose)), rig, rays, model).grey()
        for j, entry in enumerate(manifest.images):
            image = capture(geometry, images[j], jax.random.fold_in(jax.random.fold_in(key, i), j), model)
            write_image(out / name / entry.file, image)
        T = np.asarray(pose.matrix(), np.float64)
        centre = np.asarray(pose.apply(jnp.mean(board.sheet_corners(), axis=0)))
        tilt = np.degrees(np.arccos(np.clip(T[:3, 2] @ centre / np.linalg.norm(centre), -1, 1)))
        say(
            f"{name}: {len(manifest.images)} images, board {np.linalg.norm(centre):.2f} m away, tilted {tilt:.0f} deg"
        )
        names.append(name)
        truth_views.append({"name": name, "T_camera_board": T.tolist()})
    capture_manifest = CaptureManifest(width, height, dict(_BOARD), manifest, names)
    save(capture_manifest, out / "capture.json")
    simulator = {"seed": seed, "scale": scale, "supersample": supersample, "noise_sigma": noise}
    extra = {"board": dict(_BOARD), "simulator": simulator}
    save(Calibration.from_rig(rig, views=truth_views, extra=extra), out / "truth.json")
    return capture_manifest


def simulate_rgbd_sequence(
    out: str | pathlib.Path,
    *,
    frames: int = 30,
    fps: float = 30.0,
    seed: int = 0,
    scale: float = 1.0,
    noise: float = 1.0,
    supersample: int = 1,
    progress: Callable[[str], None] | None = None,
) -> Calibration:
    """Render a depth + colour sequence of moving objects into ``out``.

    A ball, a box and a person-sized cylinder move in front of a wall (:meth:`MovingScene.from_seed
    <diffprocam.sim.MovingScene.from_seed>`), seen by a Kinect-v2-like depth camera and a colour camera
    (:func:`~diffprocam.sim.default_rgbd_rig` scaled by ``scale``) under room light; frame ``i`` shows the
    scene at ``t = i / fps``.

    **Arguments:** ``out``: the folder to write; ``frames``: at least 1; ``fps``: the frame rate;
    ``seed``: object paths and noise; ``scale``, ``noise``, ``supersample`` (of the colour camera): as
    for :func:`simulate_procam_capture`; ``progress``: called with one line per frame (its time and
    depth coverage).

    **Returns:** the :class:`~diffprocam.io.Calibration` written as ``out/truth.json``: the depth camera
    and the projector of the rig, and in ``extra`` the colour camera, ``T_colour_depth`` and the
    ``sequence`` (frames, fps, ``depth_scale`` 0.001 m, seed, folders). The frames are
    ``out/depth/NNNNNN.png`` (uint16 millimetres, 0 = no measurement), ``out/colour/NNNNNN.png`` and
    ``out/registered/NNNNNN.png`` (the colour on the depth pixels).

    **Raises:** :class:`SettingError` for a setting outside its range; ``OSError`` when a file cannot be
    written.
    """
    jax.config.update("jax_enable_x64", True)
    say = progress or (lambda text: None)
    _check_settings(scale, supersample, noise)
    if frames < 1:
        raise SettingError("frames", f"expected at least 1, got {frames}")
    out = pathlib.Path(out)
    rig = default_rgbd_rig(scale)
    motion = MovingScene.from_seed(seed)
    model = dataclasses.replace(ROOM_LIGHT_MODEL, noise_sigma=noise, supersample=supersample)
    colour_rays = camera_rays(rig.colour_camera, supersample)
    depth_rays = camera_rays(rig.depth_camera)[..., 0, :]
    key = jax.random.key(seed)
    folders = {name: out / name for name in ("depth", "colour", "registered")}
    for folder in folders.values():
        folder.mkdir(parents=True, exist_ok=True)
    for i in range(frames):
        t = i / fps
        frame = render_rgbd_frame(
            motion.at(jnp.asarray(t)),
            rig,
            jax.random.fold_in(key, i),
            model=model,
            colour_rays=colour_rays,
            depth_rays=depth_rays,
        )
        write_image(folders["depth"] / f"{i:06d}.png", depth_to_millimetres(frame.depth))
        write_image(folders["colour"] / f"{i:06d}.png", np.asarray(frame.colour)[..., ::-1])
        write_image(folders["registered"] / f"{i:06d}.png", np.asarray(frame.registered_colour)[..., ::-1])
        valid = float(np.mean(np.asarray(frame.depth) > 0))
        say(f"frame {i:06d}: t = {t:.3f} s, {100 * valid:.0f}% valid depth")
    extra = {
        "colour_camera": device_to_json(rig.colour_camera),
        "T_colour_depth": transform_to_json(rig.T_colour_depth),
        "sequence": {
            "frames": frames,
            "fps": fps,
            "depth_scale": 0.001,
            "seed": seed,
            "folders": sorted(folders),
        },
    }
    truth = Calibration.from_rig(rig.procam, extra=extra)
    save(truth, out / "truth.json")
    return truth
