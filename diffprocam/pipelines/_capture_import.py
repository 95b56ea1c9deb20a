"""Captures of other tools, described as they are shipped: a ``diffprocam.capture/1`` manifest over the
source images, never renamed (DESIGN §2).

Layout ``opencv-graycode``: OpenCV's ``structured_light::GrayCodePattern`` captured as
kamino410/procam-calibration and OpenCV's tutorials store it, one folder per board pose
(``capture_0/``, ``capture_1/``, …) holding ``graycode_00.png`` … in the pattern's generation order
(:func:`~diffprocam.structured_light.opencv_graycode_manifest`).
"""

import pathlib
import re
import shutil
from collections.abc import Callable

from ..boards import Board
from ..io import save
from ..structured_light import CaptureManifest, opencv_graycode_manifest
from ._decode import CaptureError

CAPTURE_LAYOUTS = ("opencv-graycode",)
"""The capture layouts :func:`import_capture` understands."""


class CaptureImportError(CaptureError):
    """A source folder that does not hold a usable capture of the layout (the message says what is missing)."""


def _natural_key(name: str):
    """``capture_2`` before ``capture_10``."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def _board_json(board: Board | dict) -> dict:
    if isinstance(board, dict):
        return dict(board)
    if board.kind != "chessboard":
        raise ValueError(f"board: the procam calibration uses a chessboard, got a {board.kind} board")
    return {
        "kind": "chessboard",
        "inner_corners": list(board.inner_corners),
        "square_m": float(board.square_m),
    }


def import_opencv_graycode(
    src: str | pathlib.Path,
    projector_size: tuple[int, int],
    board: Board | dict,
    out: str | pathlib.Path | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> CaptureManifest:
    """Describe a capture in OpenCV ``GrayCodePattern`` order as a ``diffprocam.capture/1`` set.

    Every sub-folder of ``src`` that holds a ``graycode_*.png`` is a view (board pose), in natural order
    (``capture_2`` before ``capture_10``). A view is kept when it holds every image of the layout for
    ``projector_size`` (:func:`~diffprocam.structured_light.opencv_graycode_manifest`); when no view
    does, the views holding every *positive* image with white and black are kept, with the manifest of
    those alone (they decode against the mid-level). Other views are skipped, each named in
    ``extra["import"]["skipped"]`` with what it lacks and reported through ``progress``.

    **Arguments:**
    - ``src``: the folder of view folders.
    - ``projector_size``: ``(width, height)`` the patterns were generated for (it fixes the bit counts,
      ``ceil(log2(width))`` and ``ceil(log2(height))``).
    - ``board``: the chessboard (a :class:`~diffprocam.boards.Board` or ``capture.json``'s ``board``).
    - ``out``: a new (or empty) folder to write: ``capture.json`` and one entry per kept view, a
      symbolic link to the source folder where the file system allows it, else a copy. ``None``: write
      nothing; the manifest then describes ``src`` itself (its views are ``src``'s sub-folders).
    - ``progress``: called with one line per skipped view.

    **Returns:** the :class:`~diffprocam.structured_light.CaptureManifest` (written to
    ``out/capture.json`` when ``out`` is given); the pattern files are the source image names.

    **Raises:** :class:`CaptureImportError` when ``src`` has no view folders, no view is complete, or
    ``out`` is a non-empty folder; ``OSError`` when a file cannot be written.
    """
    say = progress or (lambda text: None)
    src = pathlib.Path(src)
    width, height = (int(n) for n in projector_size)
    if not src.is_dir():
        raise CaptureImportError(
            f"{src}: not a folder (expected one folder of graycode_*.png per board pose)"
        )
    views = sorted((p.name for p in src.iterdir() if p.is_dir() and any(p.glob("graycode_*.png"))),
                   key=_natural_key)  # fmt: skip
    if not views:
        raise CaptureImportError(
            f"{src}: no sub-folder holds graycode_*.png images (one folder per board pose)"
        )
    full = opencv_graycode_manifest(width, height)
    positives = opencv_graycode_manifest(width, height, inverted=False)
    present = {view: {p.name for p in (src / view).iterdir()} for view in views}

    def lacking(view, manifest):
        return [image.file for image in manifest.images if image.file not in present[view]]

    kept = [view for view in views if not lacking(view, full)]
    patterns = full
    if not kept:
        kept = [view for view in views if not lacking(view, positives)]
        patterns = positives
    if not kept:
        counts = ", ".join(f"{view} {len(full.images) - len(lacking(view, full))}" for view in views)
        raise CaptureImportError(
            f"{src}: no view holds the {len(full.images)} images of OpenCV's GrayCodePattern for "
            f"{width}x{height} (graycode_00.png to {full.images[-1].file}), nor its positives with white "
            f"and black; images per view: {counts} (is --projector the size the patterns were made for?)"
        )
    skipped = []
    for view in views:
        if view not in kept:
            missing = lacking(view, patterns)
            skipped.append({"view": view, "images": len(patterns.images) - len(missing), "missing": missing})
            say(f"{view}: {len(patterns.images) - len(missing)} of {len(patterns.images)} images "
                f"(missing {', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''}); view skipped")  # fmt: skip
    extra = {"import": {"layout": "opencv-graycode", "source": str(src.resolve()), "skipped": skipped}}
    manifest = CaptureManifest(width, height, _board_json(board), patterns, kept, extra)
    if out is not None:
        _write_capture(manifest, src, pathlib.Path(out))
    return manifest


def _write_capture(manifest: CaptureManifest, src: pathlib.Path, out: pathlib.Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CaptureImportError(f"{out}: exists and is not an empty folder; choose a new one")
    out.mkdir(parents=True, exist_ok=True)
    for view in manifest.views:
        try:
            (out / view).symlink_to((src / view).resolve(), target_is_directory=True)
        except OSError:  # a file system without links (or without the right to make them)
            (out / view).mkdir()
            for image in manifest.patterns.images:
                shutil.copy2(src / view / image.file, out / view / image.file)
    save(manifest, out)


def import_capture(
    src: str | pathlib.Path,
    layout: str,
    projector_size: tuple[int, int],
    board: Board | dict,
    out: str | pathlib.Path | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> CaptureManifest:
    """Describe another tool's capture in ``layout`` (one of :data:`CAPTURE_LAYOUTS`) as a ``diffprocam.capture/1``
    set: :func:`import_opencv_graycode` for ``"opencv-graycode"`` (its arguments, returns and errors)."""
    if layout not in CAPTURE_LAYOUTS:
        raise ValueError(f"layout: expected one of {', '.join(CAPTURE_LAYOUTS)}, got {layout!r}")
    return import_opencv_graycode(src, projector_size, board, out, progress=progress)
