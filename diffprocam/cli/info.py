"""``diffprocam info FILE``: what a calibration, manifest or camera file holds, in a few lines.

The parser imports nothing heavy (``diffprocam --help`` stays fast), and :func:`run` imports only the
file readers: they read devices as NumPy parameters, so a summary never starts JAX.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
from collections import Counter
from typing import TYPE_CHECKING

import numpy as np

from . import CommandError
from .arguments import image_size

if TYPE_CHECKING:
    from ..io import Calibration, DirectCalibration, TrifocalCalibration
    from ..structured_light import CaptureManifest, PatternManifest

# the keys of diffprocam.io._opencv_storage.TRANSLATION_UNITS (tests/test_cli_help.py checks they agree),
# written out so that building the parser does not import the readers
TRANSLATION_UNITS = ("m", "cm", "mm")

EXAMPLES = """examples:
  diffprocam info rig.json
  diffprocam info camera.yml --json
  diffprocam info calibration_result.xml --projector 1024x768 --unit mm   # a procam-calibration result
  diffprocam info ensemble.xml --kinect center --projector-name left      # a RoomAlive ensemble
  diffprocam info calibration.xml --projector 1280x800 --depth-camera 580,580,320,240   # ofxKinectProjectorToolkit
"""


def add_load_options(parser: argparse.ArgumentParser) -> None:
    """Options for files from other tools: what procam-calibration XML leaves out, which RoomAlive pair."""
    group = parser.add_argument_group("for procam-calibration XML results (which do not store these)")
    group.add_argument(
        "--projector", type=image_size, metavar="WxH", help="projector resolution, e.g. 1024x768"
    )
    group.add_argument("--unit", choices=TRANSLATION_UNITS, help="unit of the stored translation")
    group = parser.add_argument_group("for RoomAlive ensemble XML (default: the first Kinect and projector)")
    group.add_argument("--kinect", metavar="NAME", help="name of the Kinect to use as the camera")
    group.add_argument("--projector-name", metavar="NAME", help="name of the projector")
    group = parser.add_argument_group(
        "for ofxKinectProjectorToolkit calibration.xml (world points -> projector coordinates in [0, 1]; "
        "needs --projector and --depth-camera)"
    )
    group.add_argument(
        "--depth-camera",
        type=depth_camera_spec,
        metavar="FILE|fx,fy,cx,cy",
        help="intrinsics of the depth camera whose world points the toolkit fitted (pixels): a calibration "
        "file or four numbers (libfreenect/ofxKinect computes with cx 320, cy 240)",
    )
    group.add_argument(
        "--depth-world",
        choices=("ofxkinect", "openni"),
        help="the app that made the file: ofxKinect (world y down, default) or OpenNI (world y up)",
    )


# command-line option -> keyword of diffprocam.io.load
_LOAD_OPTIONS = {
    "projector": "projector_size",
    "unit": "translation_unit",
    "kinect": "kinect",
    "projector_name": "projector",
    "depth_camera": "depth_camera",
    "depth_world": "depth_world",
}


def depth_camera_spec(text: str):
    """``--depth-camera``: ``"fx,fy,cx,cy"`` → four floats, anything else a file name."""
    parts = text.split(",")
    if len(parts) == 1:
        return text
    try:
        values = tuple(float(part) for part in parts)
    except ValueError:
        values = ()
    if len(values) != 4:
        raise argparse.ArgumentTypeError(
            f"expected a camera file or fx,fy,cx,cy (four numbers), got {text!r}"
        )
    return values


def load_with_options(args: argparse.Namespace, path):
    from ..io import load

    given = [name for name in _LOAD_OPTIONS if getattr(args, name) is not None]
    try:
        return load(path, **{_LOAD_OPTIONS[name]: getattr(args, name) for name in given})
    except TypeError:
        if not given:
            raise
        flags = ", ".join("--" + name.replace("_", "-") for name in given)
        raise CommandError(f"{path}: {flags} do not apply to this kind of file") from None


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "info",
        help="summarise a calibration, manifest, OpenCV or ROS camera file",
        description="Print what FILE holds: devices, intrinsics, lens shift, pose, errors, views.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "file", metavar="FILE", help="a diffprocam JSON file, capture folder, OpenCV or ROS YAML"
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    add_load_options(parser)
    parser.set_defaults(handler=run)


def _device(device) -> dict:
    out = {
        "width": device.width,
        "height": device.height,
        "fx": float(device.fx),
        "fy": float(device.fy),
        "cx": float(device.cx),
        "cy": float(device.cy),
        "dist": np.asarray(device.dist, dtype=np.float64).tolist(),
    }
    if float(device.skew) != 0.0:
        out["skew"] = float(device.skew)
    return out


def rotation_angle_deg(R: np.ndarray) -> float:
    """Angle of a rotation matrix, accurate near 0 and π (atan2 of the sine and cosine parts)."""
    R = np.asarray(R, dtype=np.float64)
    sine = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    cosine = 0.5 * (np.trace(R) - 1.0)
    return math.degrees(math.atan2(sine, cosine))


def summarize_calibration(calibration: Calibration) -> dict:
    out = {"kind": "calibration", "camera": _device(calibration.camera_parameters)}
    if calibration.projector_parameters is not None:
        projector = calibration.projector_parameters
        out["projector"] = _device(projector)
        out["projector"]["lens_shift"] = projector.lens_shift.tolist()
        out["projector"]["throw_ratio"] = projector.throw_ratio
        pose = calibration.T_projector_camera_matrix
        out["T_projector_camera"] = {
            "baseline_mm": 1000.0 * float(np.linalg.norm(pose[:3, 3])),
            "rotation_deg": rotation_angle_deg(pose[:3, :3]),
            "t_m": pose[:3, 3].tolist(),
        }
    if calibration.rms_px:
        out["rms_px"] = {key: float(value) for key, value in calibration.rms_px.items()}
    if calibration.std:
        out["std"] = calibration.std
    if calibration.views is not None:
        out["views"] = len(calibration.views)
    if "roomalive" in (calibration.extra or {}):
        out["roomalive"] = calibration.extra["roomalive"]
    return out


def summarize_direct(direct: DirectCalibration) -> dict:
    out = {
        "kind": "direct",
        "model": direct.model,
        "projector": {"width": direct.projector_width, "height": direct.projector_height},
        "M": direct.M.tolist(),
        "M_frobenius_norm": float(np.linalg.norm(direct.M)),
    }
    for key in ("rms_px", "inliers", "n"):
        if getattr(direct, key) is not None:
            out[key] = getattr(direct, key)
    if direct.distortion is not None:
        out["distortion"] = direct.distortion
    return out


def summarize_trifocal(trifocal: TrifocalCalibration) -> dict:
    out = {"kind": "trifocal", "T_frobenius_norm": float(np.linalg.norm(trifocal.T))}
    for key in ("rms_px", "inliers", "n"):
        if getattr(trifocal, key) is not None:
            out[key] = getattr(trifocal, key)
    return out


def summarize_patterns(manifest: PatternManifest) -> dict:
    bits = {}
    for image in manifest.images:
        if image.axis is not None and image.bit is not None:
            bits.setdefault(image.axis, set()).add(image.bit)
    return {
        "kind": "patterns",
        "pattern_kind": manifest.kind,
        "projector": {"width": manifest.projector_width, "height": manifest.projector_height},
        "images": len(manifest.images),
        "roles": dict(Counter(image.role for image in manifest.images)),
        "bits": {axis: sorted(values) for axis, values in sorted(bits.items())},
        "inverted": sum(image.inverted for image in manifest.images),
    }


def summarize_capture(capture: CaptureManifest, capture_dir: pathlib.Path) -> dict:
    missing = [
        str(capture.image_path(capture_dir, view, image))
        for view in capture.views
        for image in capture.patterns.images
        if not capture.image_path(capture_dir, view, image).is_file()
    ]
    return {
        "kind": "capture",
        "projector": {"width": capture.projector_width, "height": capture.projector_height},
        "board": capture.board,
        "views": len(capture.views),
        "patterns": summarize_patterns(capture.patterns),
        "images_expected": len(capture.views) * len(capture.patterns.images),
        "images_missing": len(missing),
        "first_missing": missing[:3],
    }


def summarize(record, path) -> dict:
    """A JSON-ready summary of any record :func:`diffprocam.io.load` returns."""
    from ..io import Calibration, DirectCalibration, TrifocalCalibration
    from ..structured_light import CaptureManifest, PatternManifest

    path = pathlib.Path(path)
    if isinstance(record, Calibration):
        return summarize_calibration(record)
    if isinstance(record, DirectCalibration):
        return summarize_direct(record)
    if isinstance(record, TrifocalCalibration):
        return summarize_trifocal(record)
    if isinstance(record, PatternManifest):
        return summarize_patterns(record)
    if isinstance(record, CaptureManifest):
        return summarize_capture(record, path if path.is_dir() else path.parent)
    raise CommandError(f"{path}: nothing to summarise in a {type(record).__name__}")


def _device_line(name: str, device: dict) -> str:
    dist = ", ".join(f"{k:+.4g}" for k in device["dist"])
    skew = f"  skew {device['skew']:.4g}" if "skew" in device else ""
    return (
        f"{name:<10} {device['width']}x{device['height']}  fx {device['fx']:.2f}  fy {device['fy']:.2f}"
        f"  cx {device['cx']:.2f}  cy {device['cy']:.2f}{skew}\n"
        f"{'':<10} distortion ({len(device['dist'])}): [{dist}]"
    )


def format_summary(summary: dict, path) -> str:
    """The human-readable text of :func:`summarize`'s output."""
    kind = summary["kind"]
    lines = []
    if kind == "calibration":
        what = "camera + projector rig" if "projector" in summary else "camera"
        lines.append(f"{path}: calibration ({what})")
        lines.append(_device_line("camera", summary["camera"]))
        if "projector" in summary:
            projector = summary["projector"]
            lines.append(_device_line("projector", projector))
            sx, sy = projector["lens_shift"]
            lines.append(
                f"{'':<10} lens shift ({sx:+.3f}, {sy:+.3f}) of the image size, throw ratio {projector['throw_ratio']:.3f}"
            )
            pose = summary["T_projector_camera"]
            lines.append(
                f"T_projector_camera: baseline {pose['baseline_mm']:.1f} mm, rotation {pose['rotation_deg']:.2f} deg"
            )
    elif kind == "direct":
        p = summary["projector"]
        lines.append(
            f"{path}: direct depth->projector matrix, model {summary['model']}, projector {p['width']}x{p['height']}"
        )
        lines.extend("  M: " + "  ".join(f"{m:+.6g}" for m in row) for row in summary["M"])
        if "distortion" in summary:
            lines.append(f"  projector distortion: {summary['distortion']}")
    elif kind == "trifocal":
        lines.append(
            f"{path}: trifocal tensor (|T|_F = {summary['T_frobenius_norm']:.4g}) with 3 camera matrices"
        )
    elif kind in ("patterns", "capture"):
        patterns = summary if kind == "patterns" else summary["patterns"]
        p = summary["projector"]
        if kind == "capture":
            lines.append(
                f"{path}: capture set, projector {p['width']}x{p['height']}, {summary['views']} views"
            )
            lines.append(f"  board: {json.dumps(summary['board'])}")
            lines.append(
                f"  images: {summary['images_expected']} expected, {summary['images_missing']} missing"
            )
            lines.extend(f"    missing: {name}" for name in summary["first_missing"])
        else:
            lines.append(f"{path}: pattern set, projector {p['width']}x{p['height']}")
        roles = ", ".join(f"{role} {count}" for role, count in patterns["roles"].items())
        lines.append(
            f"  {patterns['pattern_kind']}: {patterns['images']} images ({roles}), {patterns['inverted']} inverted"
        )
        for axis, bits in patterns["bits"].items():
            lines.append(f"  axis {axis}: bits {', '.join(map(str, bits))}")
    if "rms_px" in summary:
        rms = summary["rms_px"]
        text = (
            ", ".join(f"{key} {value:.4g} px" for key, value in rms.items())
            if isinstance(rms, dict)
            else f"{rms:.4g} px"
        )
        lines.append(f"RMS reprojection error: {text}")
    if "inliers" in summary or "n" in summary:
        lines.append(f"inliers: {summary.get('inliers', '?')} of {summary.get('n', '?')}")
    if summary.get("std"):
        lines.append(f"uncertainty (std) for: {', '.join(summary['std'])}")
    if kind == "calibration" and "views" in summary:
        lines.append(f"views: {summary['views']}")
    if "roomalive" in summary:
        pair = summary["roomalive"]
        lines.append(f"RoomAlive pair: Kinect {pair['kinect']!r} + projector {pair['projector']!r}; the camera is "
                     f"the Kinect depth camera mirrored left-right (use depth[:, ::-1])")  # fmt: skip
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    record = load_with_options(args, args.file)
    summary = summarize(record, args.file)
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary, args.file))
    return 0
