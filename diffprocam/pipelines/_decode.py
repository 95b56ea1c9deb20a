"""Decoding a structured-light capture into camera → projector maps, per view and for a whole capture.

A view's images are decoded by :func:`~diffprocam.structured_light.decode_gray` and refined to sub-pixel
by :func:`~diffprocam.structured_light.refine_with_phase` where the pattern set has phase-shift images.
:func:`decode_capture` runs that over a ``diffprocam.capture/1`` folder (or a single ``patterns.json``
folder) and writes the maps and their quality (docs/formats.md, "decode").
"""

import json
import math
import pathlib
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..io import load
from ..io._atomic import atomic_write_text
from ..structured_light import (
    CaptureManifest,
    GrayDecoding,
    PatternManifest,
    decode_gray,
    decode_quality,
    refine_with_phase,
)
from ._images import read_view_images, write_image

DECODE_FORMAT = "diffprocam.decode/1"
_PHASE_MIN_AMPLITUDE = 4.0


class CaptureError(ValueError):
    """A capture folder that cannot be decoded as asked (wrong kind of folder, unknown view, no white image)."""


class ViewDecoding(NamedTuple):
    """One decoded view: the :class:`~diffprocam.structured_light.GrayDecoding` and the final maps
    ``u``, ``v``, ``valid`` ``(H, W)`` as NumPy arrays (phase-refined where the patterns allow)."""

    decoding: GrayDecoding
    u: np.ndarray
    v: np.ndarray
    valid: np.ndarray


def decode_view_images(stack: np.ndarray, patterns: PatternManifest, min_contrast: float = 10.0, **options):
    """Gray decoding of one view's images ``stack (N, H, W)`` (:func:`read_view_images`), refined by
    phase shift where ``patterns`` has phase images.

    ``min_contrast`` and ``options`` (``min_lit_contrast``, ``full_scale``, ``robust``,
    ``high_frequency_bits``, ``black_level``) go to :func:`~diffprocam.structured_light.decode_gray`;
    thresholds are in 8-bit grey levels for 8- and 16-bit images alike. **Returns** a
    :class:`ViewDecoding`.
    """
    import jax.numpy as jnp

    images = jnp.asarray(stack)
    decoding = decode_gray(images, patterns, min_contrast=min_contrast, **options)
    u, v, valid = decoding.u, decoding.v, decoding.valid
    if any(entry.role == "phase" for entry in patterns.images):
        u, v, valid, _ = refine_with_phase(
            images,
            patterns,
            u,
            v,
            valid,
            min_amplitude=_PHASE_MIN_AMPLITUDE,
            full_scale=options.get("full_scale"),
        )
    return ViewDecoding(decoding, np.asarray(u), np.asarray(v), np.asarray(valid))


def decode_view(capture_dir: pathlib.Path, manifest: CaptureManifest, view: str, min_contrast: float):
    """Read one view of a capture and decode it: ``(white (H, W), projector_map (H, W, 2), valid (H, W))``,
    the white image being where a calibration finds the board."""
    patterns = manifest.patterns
    white_index = next((i for i, e in enumerate(patterns.images) if e.role == "white"), None)
    if white_index is None:
        raise CaptureError(
            "capture.json: the pattern set has no white image (role 'white') to find the board in"
        )
    stack = read_view_images(pathlib.Path(capture_dir) / view, patterns)
    _, u, v, valid = decode_view_images(stack, patterns, min_contrast)
    return stack[white_index], np.stack([u, v], axis=-1).astype(np.float64), valid


def _finite_or_none(x: float):
    return float(x) if math.isfinite(float(x)) else None


def write_view_decoding(out: pathlib.Path, view: ViewDecoding, projector_size: tuple[int, int]) -> None:
    """``map.npy``, ``confidence.npy``, ``valid.png``, ``confidence.png``, ``map.png`` (and with robust
    decoding ``direct.npy``, ``global.npy``) of one view into ``out``."""
    decoding, u, v, valid = view
    out.mkdir(parents=True, exist_ok=True)
    proj_map = np.stack([np.where(valid, u, np.nan), np.where(valid, v, np.nan)], axis=-1).astype(np.float32)
    np.save(out / "map.npy", proj_map, allow_pickle=False)
    confidence = np.asarray(decoding.confidence, np.float32)
    np.save(out / "confidence.npy", confidence, allow_pickle=False)
    shadow = np.asarray(decoding.shadow)
    write_image(out / "valid.png", np.where(valid, 255, np.where(shadow, 0, 128)).astype(np.uint8))
    write_image(out / "confidence.png", np.round(255 * np.clip(confidence, 0, 1)).astype(np.uint8))
    colour = np.zeros(valid.shape + (3,), np.uint8)  # BGR
    for channel, m, size in ((2, u, projector_size[0]), (1, v, projector_size[1])):
        colour[..., channel] = np.where(valid, np.clip(np.nan_to_num(m) / max(size - 1, 1), 0, 1) * 255, 0)
    write_image(out / "map.png", colour)
    if decoding.direct_light is not None:
        np.save(out / "direct.npy", np.asarray(decoding.direct_light, np.float32), allow_pickle=False)
        np.save(out / "global.npy", np.asarray(decoding.global_light, np.float32), allow_pickle=False)


def _view_summary(name: str, folder: pathlib.Path, stack: np.ndarray, view: ViewDecoding) -> dict:
    decoding, u, v, valid = view
    quality = decode_quality(u, v, valid)
    shadow = np.asarray(decoding.shadow)
    return {
        "view": name,
        "folder": str(folder),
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
    }  # fmt: skip


def decode_capture(
    source: pathlib.Path,
    out: pathlib.Path,
    *,
    views: list[str] | None = None,
    min_contrast: float = 10.0,
    min_lit_contrast: float = 20.0,
    full_scale: float | None = None,
    robust: bool = False,
    high_frequency_bits: int = 2,
    black_level: float = 0.0,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Decode every view of a capture (or those named in ``views``) and write the maps into ``out``.

    **Arguments:** ``source``: a ``diffprocam.capture/1`` folder (one sub-folder per view), or a folder
    holding ``patterns.json`` and the camera's image of each pattern under its file name (one view,
    written into ``out`` itself); the thresholds and options as :func:`decode_view_images` takes them;
    ``progress``: called with one line per view decoded.

    **Returns** the summary also written to ``out/decode.json`` (``diffprocam.decode/1``): per view its
    coverage, shadow, undecodable fraction, median confidence and map smoothness.
    """
    source, out = pathlib.Path(source), pathlib.Path(out)
    manifest = load(source)
    if isinstance(manifest, CaptureManifest):
        patterns = manifest.patterns
        names = manifest.views if not views else views
        unknown = sorted(set(names) - set(manifest.views))
        if unknown:
            raise CaptureError(f"--view: {', '.join(unknown)} not in {source}/capture.json")
        folders = [(view, source / view, out / view) for view in names]
    elif isinstance(manifest, PatternManifest):
        if views:
            raise CaptureError("--view: a patterns folder holds one view")
        patterns = manifest
        folders = [(".", source, out)]
    else:
        raise CaptureError(f"{source}: expected a capture or patterns folder, got {type(manifest).__name__}")
    options = {
        "min_lit_contrast": min_lit_contrast,
        "full_scale": full_scale,
        "robust": robust,
        "high_frequency_bits": high_frequency_bits,
        "black_level": black_level,
    }
    projector_size = (patterns.projector_width, patterns.projector_height)
    summary_views = []
    for name, folder, view_out in folders:
        stack = read_view_images(folder, patterns)
        view = decode_view_images(stack, patterns, min_contrast, **options)
        write_view_decoding(view_out, view, projector_size)
        summary_views.append(_view_summary(name, view_out, stack, view))
        if progress is not None:
            done = summary_views[-1]
            progress(f"{name}: {len(stack)} images, {100 * done['coverage']:.1f}% of the image decoded, "
                     f"{100 * done['shadow']:.1f}% in shadow -> {view_out}")  # fmt: skip
    summary = {
        "format": DECODE_FORMAT,
        "source": str(source),
        "projector": {"width": projector_size[0], "height": projector_size[1]},
        "options": {"min_contrast": min_contrast, **options},
        "views": summary_views,
    }
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "decode.json", json.dumps(summary, indent=1, allow_nan=False) + "\n")
    return summary
