"""``diffprocam decode``: dense camera → projector maps from a structured-light capture.

Reads a ``diffprocam.capture/1`` folder (every view, or those given with ``--view``) or a folder with a
``patterns.json`` whose files are the camera's images of those patterns (one view), decodes each view
with :func:`diffprocam.render.decode_gray` (refined by phase shift where the manifest has phase
images, :func:`diffprocam.render.refine_with_phase`) and writes per view ``map.npy``,
``confidence.npy``, ``valid.png``, ``confidence.png``, ``map.png`` (and with ``--robust`` ``direct.npy``,
``global.npy``), plus one ``decode.json`` with coverage and smoothness (docs/formats.md, "decode").
"""

import argparse
import json
import math
import pathlib

import cv2
import numpy as np

from . import CommandError

EXAMPLE = """\
examples:
  diffprocam decode capture/ --out decoded/
  diffprocam decode capture/ --out decoded/ --view view_03 --robust --json
  diffprocam decode scan/ --out decoded/ --full-scale 4095     # 12-bit images in 16-bit PNGs

CAPTURE is a diffprocam.capture/1 folder (capture.json), or a folder holding patterns.json and the
camera's image of each pattern under the pattern's file name. 8- and 16-bit images decode alike:
thresholds are in 8-bit grey levels (a fraction of full scale times 255).
Per view (OUT/<view>/, or OUT/ for a patterns folder):
  map.npy         float32 (H, W, 2): projector (u, v) per camera pixel, NaN where not decoded
  confidence.npy  float32 (H, W): smallest bit margin / (white - black), 0..1
  valid.png       255 decoded, 128 lit but undecodable, 0 shadow (the projector does not light it)
  confidence.png  8-bit, 255 x confidence;  map.png  colour view (red = u, green = v)
  direct.npy, global.npy   with --robust: direct and global light, 8-bit grey levels
OUT/decode.json: per view coverage and smoothness (median |second difference| of the maps).
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "decode",
        help="decode a structured-light capture into camera-to-projector maps",
        description="Decode Gray-code (+ phase-shift) captures into dense camera → projector maps.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("capture", type=pathlib.Path, help="capture folder (capture.json or patterns.json)")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    parser.add_argument("--view", action="append", help="decode only this view (repeatable)")
    parser.add_argument(
        "--min-contrast", type=float, default=10.0, help="smallest bit margin, 8-bit grey levels (default 10)"
    )
    parser.add_argument(
        "--min-lit-contrast",
        type=float,
        default=20.0,
        help="smallest white - black of a lit pixel, 8-bit grey levels (default 20)",
    )
    parser.add_argument(
        "--full-scale", type=float, help="white level of the images (default: from bit depth)"
    )
    parser.add_argument(
        "--robust",
        action="store_true",
        help="direct/global separation and Moreno-Taubin's robust bit rule (strong indirect light)",
    )
    parser.add_argument(
        "--high-frequency-bits",
        type=int,
        default=2,
        help="finest bits per axis used to separate direct and global light (default 2)",
    )
    parser.add_argument(
        "--black-level", type=float, default=0.0, help="projector black / white, without a black image"
    )
    parser.add_argument("--json", action="store_true", help="print the summary JSON on stdout")
    parser.set_defaults(handler=run)


def read_view_images(folder: pathlib.Path, patterns) -> np.ndarray:
    """The camera image of every pattern of ``patterns`` found in ``folder``: ``(N, H, W)``, uint8 or
    uint16 as stored (colour → luminance)."""
    from .calibrate_procam import read_grey

    images = [read_grey(folder / entry.file) for entry in patterns.images]
    shapes = {im.shape for im in images}
    if len(shapes) != 1:
        raise CommandError(f"{folder}: images of different sizes {sorted(shapes)}")
    dtypes = {im.dtype.name for im in images}
    if len(dtypes) != 1:
        raise CommandError(f"{folder}: images of different bit depths {sorted(dtypes)}")
    return np.stack(images)


def decode_images(stack: np.ndarray, patterns, min_contrast: float = 10.0, **options):
    """Gray decoding of one view, refined by phase shift where ``patterns`` has phase images.

    **Arguments:** ``stack``: :func:`read_view_images`; ``min_contrast`` and ``options``
    (``min_lit_contrast``, ``full_scale``, ``robust``, ``high_frequency_bits``, ``black_level``) go to
    :func:`~diffprocam.render.decode_gray` (thresholds in 8-bit grey levels).

    **Returns:** ``(decoding, u, v, valid)``: the :class:`~diffprocam.render.GrayDecoding` and the final
    maps (phase-refined where possible) as NumPy arrays.
    """
    import jax.numpy as jnp

    from ..structured_light import decode_gray, refine_with_phase

    images = jnp.asarray(stack)
    decoding = decode_gray(images, patterns, min_contrast=min_contrast, **options)
    u, v, valid = decoding.u, decoding.v, decoding.valid
    if any(entry.role == "phase" for entry in patterns.images):
        u, v, valid, _ = refine_with_phase(
            images, patterns, u, v, valid, min_amplitude=4.0, full_scale=options.get("full_scale")
        )
    return decoding, np.asarray(u), np.asarray(v), np.asarray(valid)


def _finite_or_none(x: float):
    return float(x) if math.isfinite(float(x)) else None


def _write_png(path: pathlib.Path, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write {path}")


def _write_view(out: pathlib.Path, decoding, u, v, valid, projector_size) -> None:
    out.mkdir(parents=True, exist_ok=True)
    proj_map = np.stack([np.where(valid, u, np.nan), np.where(valid, v, np.nan)], axis=-1).astype(np.float32)
    np.save(out / "map.npy", proj_map, allow_pickle=False)
    confidence = np.asarray(decoding.confidence, np.float32)
    np.save(out / "confidence.npy", confidence, allow_pickle=False)
    shadow = np.asarray(decoding.shadow)
    _write_png(out / "valid.png", np.where(valid, 255, np.where(shadow, 0, 128)).astype(np.uint8))
    _write_png(out / "confidence.png", np.round(255 * np.clip(confidence, 0, 1)).astype(np.uint8))
    colour = np.zeros(valid.shape + (3,), np.uint8)  # BGR
    for channel, m, size in ((2, u, projector_size[0]), (1, v, projector_size[1])):
        colour[..., channel] = np.where(valid, np.clip(np.nan_to_num(m) / max(size - 1, 1), 0, 1) * 255, 0)
    _write_png(out / "map.png", colour)
    if decoding.direct_light is not None:
        np.save(out / "direct.npy", np.asarray(decoding.direct_light, np.float32), allow_pickle=False)
        np.save(out / "global.npy", np.asarray(decoding.global_light, np.float32), allow_pickle=False)


def run(args) -> int:
    from ..io import load
    from ..io.atomic import atomic_write_text
    from ..structured_light import CaptureManifest, PatternManifest, decode_quality

    manifest = load(args.capture)
    if isinstance(manifest, CaptureManifest):
        patterns = manifest.patterns
        views = manifest.views if not args.view else args.view
        unknown = sorted(set(views) - set(manifest.views))
        if unknown:
            raise CommandError(f"--view: {', '.join(unknown)} not in {args.capture}/capture.json")
        folders = [(view, args.capture / view, args.out / view) for view in views]
    elif isinstance(manifest, PatternManifest):
        if args.view:
            raise CommandError("--view: a patterns folder holds one view")
        patterns = manifest
        folders = [(".", args.capture, args.out)]
    else:
        raise CommandError(
            f"{args.capture}: expected a capture or patterns folder, got {type(manifest).__name__}"
        )
    options = {
        "min_lit_contrast": args.min_lit_contrast,
        "full_scale": args.full_scale,
        "robust": args.robust,
        "high_frequency_bits": args.high_frequency_bits,
        "black_level": args.black_level,
    }
    projector_size = (patterns.projector_width, patterns.projector_height)
    summary_views = []
    for name, folder, out in folders:
        stack = read_view_images(folder, patterns)
        decoding, u, v, valid = decode_images(stack, patterns, args.min_contrast, **options)
        _write_view(out, decoding, u, v, valid, projector_size)
        quality = decode_quality(u, v, valid)
        shadow = np.asarray(decoding.shadow)
        summary_views.append({
            "view": name,
            "folder": str(out),
            "size": [int(stack.shape[2]), int(stack.shape[1])],
            "bit_depth": 16 if stack.dtype == np.uint16 else 8,
            "coverage": float(quality.coverage),
            "coverage_lit": float(valid.sum() / max(int((~shadow).sum()), 1)),
            "shadow": float(shadow.mean()),
            "undecodable": float((~shadow & ~valid).mean()),
            "median_confidence": _finite_or_none(np.median(np.asarray(decoding.confidence)[valid]))
            if valid.any() else None,
            "smoothness_px": {"u": _finite_or_none(quality.smoothness_px[0]),
                              "v": _finite_or_none(quality.smoothness_px[1])},
            "mean_second_difference_px": {"u": _finite_or_none(quality.mean_second_difference_px[0]),
                                          "v": _finite_or_none(quality.mean_second_difference_px[1])},
            "jumps_over_2px": {"u": float(quality.outliers[0]), "v": float(quality.outliers[1])},
        })  # fmt: skip
    summary = {
        "format": "diffprocam.decode/1",
        "source": str(args.capture),
        "projector": {"width": projector_size[0], "height": projector_size[1]},
        "options": {"min_contrast": args.min_contrast, **options},
        "views": summary_views,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(summary, indent=1, allow_nan=False)
    atomic_write_text(args.out / "decode.json", text + "\n")
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    return 0
