"""``diffprocam simulate``: synthetic capture sets and RGB-D sequences with their ground truth."""

import argparse
import dataclasses
import json
import pathlib
import sys

import cv2
import numpy as np

from . import CommandError

EXAMPLE = """\
examples:
  diffprocam simulate procam --out capture/ --views 9 --seed 0
  diffprocam calibrate procam capture/ --out rig.json        # compare with capture/truth.json
  diffprocam simulate rgbd --out seq/ --frames 60 --seed 1

procam renders a calibration board held in --views poses (0.5-1 m, tilted up to 35 deg, whole sheet
inside the camera and the projector) lit by each image of a pattern set (the project's Gray code, or
the images described by --patterns DIR/patterns.json) on the default 1280x960 camera + 1280x800
projector rig, and writes a diffprocam.capture/1 set (capture.json, view_XX/<pattern file>.png) and
truth.json (diffprocam.calibration/1 of the true rig; the board pose of every view in "views").
rgbd renders a ball, a box and a person-sized cylinder moving in front of a wall on a Kinect-v2-like
depth camera: depth/NNNNNN.png (uint16 millimetres, 0 = no measurement), colour/NNNNNN.png
(1920x1080), registered/NNNNNN.png (colour on the depth pixels) and truth.json.
"""

_BOARD = {"kind": "chessboard", "inner_corners": [9, 6], "square_m": 0.03, "margin_m": 0.02}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="render synthetic capture sets and RGB-D sequences",
        description="Render synthetic data from the built-in simulated rigs, with ground truth.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    kinds = parser.add_subparsers(dest="simulate_command", metavar="RIG", required=True)
    procam = kinds.add_parser(
        "procam",
        help="a projector-camera calibration capture set + truth.json",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    procam.add_argument("--out", type=pathlib.Path, required=True, help="output capture folder")
    procam.add_argument("--views", type=int, default=9, help="board poses (default 9)")
    procam.add_argument("--seed", type=int, default=0, help="poses and noise (default 0)")
    procam.add_argument(
        "--patterns", type=pathlib.Path, help="folder with patterns.json to render instead of Gray code"
    )
    _common(procam, supersample=3)
    procam.set_defaults(handler=run_procam)
    rgbd = kinds.add_parser(
        "rgbd",
        help="a depth + colour sequence of moving objects + truth.json",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rgbd.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    rgbd.add_argument("--frames", type=int, default=30, help="number of frames (default 30)")
    rgbd.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30)")
    rgbd.add_argument("--seed", type=int, default=0, help="object paths and noise (default 0)")
    _common(rgbd, supersample=1)
    rgbd.set_defaults(handler=run_rgbd)


def _common(parser, supersample: int) -> None:
    parser.add_argument(
        "--scale",
        type=float,
        default=1.0,
        help="image size factor of every device, same optics (default 1; 0.5 for quick runs)",
    )
    parser.add_argument(
        "--supersample",
        type=int,
        default=supersample,
        help=f"rays per pixel side for anti-aliasing (default {supersample})",
    )
    parser.add_argument(
        "--noise", type=float, default=1.0, help="camera noise sigma in grey levels (default 1)"
    )
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")


def _check(args) -> None:
    if not 0.05 <= args.scale <= 4:
        raise CommandError(f"--scale: expected a factor between 0.05 and 4, got {args.scale}")
    if not 1 <= args.supersample <= 8:
        raise CommandError(f"--supersample: expected 1 to 8, got {args.supersample}")
    if args.noise < 0:
        raise CommandError(f"--noise: expected a sigma >= 0, got {args.noise}")


def _write(path: pathlib.Path, image) -> None:
    if not cv2.imwrite(str(path), np.asarray(image)):
        raise OSError(f"could not write {path}")


def _read_patterns(folder: pathlib.Path, width: int, height: int):
    from ..io import load
    from ..structured_light import PatternManifest

    manifest = load(folder / "patterns.json")
    if not isinstance(manifest, PatternManifest):
        raise CommandError(f"{folder / 'patterns.json'}: expected a diffprocam.patterns/1 file")
    if (manifest.projector_width, manifest.projector_height) != (width, height):
        raise CommandError(
            f"{folder / 'patterns.json'}: patterns are {manifest.projector_width}x{manifest.projector_height} but the "
            f"simulated projector is {width}x{height} (write a set with diffprocam patterns graycode --projector "
            f"{width}x{height}, or change --scale)"
        )
    images = []
    for entry in manifest.images:
        image = cv2.imread(str(folder / entry.file), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise CommandError(f"{folder / entry.file}: missing or not an image")
        if image.shape != (height, width):
            raise CommandError(
                f"{folder / entry.file}: expected {width}x{height}, got {image.shape[1]}x{image.shape[0]}"
            )
        images.append(image)
    return np.stack(images), manifest


def _enable_x64():
    """Truth is written in float64 (rendering still runs in float32: the rays set its precision)."""
    import jax

    jax.config.update("jax_enable_x64", True)


def run_procam(args) -> int:
    _enable_x64()
    import jax
    import jax.numpy as jnp

    from ..io import Calibration, save
    from ..models import RigidTransform
    from ..sim import (
        Chessboard,
        ImagingModel,
        board_scene,
        camera_rays,
        capture,
        default_procam_rig,
        sample_board_poses,
        trace_procam_geometry,
    )
    from ..structured_light import CaptureManifest, gray_code_patterns

    _check(args)
    if args.views < 1:
        raise CommandError(f"--views: expected at least 1, got {args.views}")
    rig = default_procam_rig(args.scale)
    width, height = rig.projector.width, rig.projector.height
    if args.patterns is not None:
        patterns, manifest = _read_patterns(args.patterns, width, height)
    else:
        patterns, manifest = gray_code_patterns(width, height)
    board = Chessboard(
        RigidTransform.identity(), _BOARD["inner_corners"], _BOARD["square_m"], _BOARD["margin_m"]
    )
    poses = sample_board_poses(rig, board, args.views, args.seed)
    model = ImagingModel(noise_sigma=args.noise, supersample=args.supersample)
    rays = camera_rays(rig.camera, args.supersample)
    patterns = jnp.asarray(patterns, jnp.uint8)
    key = jax.random.key(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    names, views = [], []
    for i, pose in enumerate(poses):
        name = f"view_{i:02d}"
        (args.out / name).mkdir(exist_ok=True)
        geometry = trace_procam_geometry(
            board_scene(Chessboard(pose, _BOARD["inner_corners"], _BOARD["square_m"], _BOARD["margin_m"])),
            rig,
            rays,
            model,
        ).grey()
        for j, entry in enumerate(manifest.images):
            image = capture(geometry, patterns[j], jax.random.fold_in(jax.random.fold_in(key, i), j), model)
            _write(args.out / name / entry.file, image)
        T = np.asarray(pose.matrix(), np.float64)
        centre = np.asarray(pose.apply(jnp.mean(board.sheet_corners(), axis=0)))
        tilt = np.degrees(np.arccos(np.clip(T[:3, 2] @ centre / np.linalg.norm(centre), -1, 1)))
        print(
            f"{name}: {len(manifest.images)} images, board {np.linalg.norm(centre):.2f} m away, "
            f"tilted {tilt:.0f} deg",
            file=sys.stderr,
            flush=True,
        )
        names.append(name)
        views.append({"name": name, "T_camera_board": T.tolist()})
    save(CaptureManifest(width, height, dict(_BOARD), manifest, names), args.out / "capture.json")
    simulator = {
        "seed": args.seed,
        "scale": args.scale,
        "supersample": args.supersample,
        "noise_sigma": args.noise,
    }
    save(
        Calibration.from_rig(rig, views=views, extra={"board": dict(_BOARD), "simulator": simulator}),
        args.out / "truth.json",
    )
    if args.json:
        print(
            json.dumps({"out": str(args.out), "views": len(names), "images_per_view": len(manifest.images)})
        )
    return 0


def run_rgbd(args) -> int:
    _enable_x64()
    import jax
    import jax.numpy as jnp

    from ..io import Calibration, save
    from ..io.calibration import device_to_json, transform_to_json
    from ..sim import (
        ROOM_LIGHT_MODEL,
        MovingScene,
        camera_rays,
        default_rgbd_rig,
        depth_to_millimetres,
        render_rgbd_frame,
    )

    _check(args)
    if args.frames < 1:
        raise CommandError(f"--frames: expected at least 1, got {args.frames}")
    rig = default_rgbd_rig(args.scale)
    motion = MovingScene.from_seed(args.seed)
    model = dataclasses.replace(ROOM_LIGHT_MODEL, noise_sigma=args.noise, supersample=args.supersample)
    colour_rays = camera_rays(rig.colour_camera, args.supersample)
    depth_rays = camera_rays(rig.depth_camera)[..., 0, :]
    key = jax.random.key(args.seed)
    folders = {name: args.out / name for name in ("depth", "colour", "registered")}
    for folder in folders.values():
        folder.mkdir(parents=True, exist_ok=True)
    for i in range(args.frames):
        t = i / args.fps
        frame = render_rgbd_frame(
            motion.at(jnp.asarray(t)),
            rig,
            jax.random.fold_in(key, i),
            model=model,
            colour_rays=colour_rays,
            depth_rays=depth_rays,
        )
        _write(folders["depth"] / f"{i:06d}.png", depth_to_millimetres(frame.depth))
        _write(folders["colour"] / f"{i:06d}.png", np.asarray(frame.colour)[..., ::-1])
        _write(folders["registered"] / f"{i:06d}.png", np.asarray(frame.registered_colour)[..., ::-1])
        valid = float(np.mean(np.asarray(frame.depth) > 0))
        print(f"frame {i:06d}: t = {t:.3f} s, {100 * valid:.0f}% valid depth", file=sys.stderr, flush=True)
    extra = {
        "colour_camera": device_to_json(rig.colour_camera),
        "T_colour_depth": transform_to_json(rig.T_colour_depth),
        "sequence": {
            "frames": args.frames,
            "fps": args.fps,
            "depth_scale": 0.001,
            "seed": args.seed,
            "folders": sorted(folders),
        },
    }
    save(Calibration.from_rig(rig.procam, extra=extra), args.out / "truth.json")
    if args.json:
        print(json.dumps({"out": str(args.out), "frames": args.frames}))
    return 0
