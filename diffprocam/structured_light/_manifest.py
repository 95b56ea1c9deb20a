"""The manifests of structured light: what a pattern set holds and how a capture set is laid out.

A :class:`PatternManifest` lists a projector's pattern images in the order they are shown, each with its
role (white, black, a Gray-code bit, a phase step, …); a :class:`CaptureManifest` adds the calibration
board and the views (one folder of camera images per board pose). Their files are ``patterns.json``
(``diffprocam.patterns/1``) and ``capture.json`` (``diffprocam.capture/1``), read and written by
:mod:`diffprocam.io` (docs/formats.md).
"""

import pathlib
from dataclasses import dataclass


@dataclass(frozen=True, eq=False)
class PatternImage:
    """One pattern image. ``role``: white, black, gray, phase, circles, checker, …; ``axis``/``bit``: which
    Gray-code bit it shows; ``inverted``: the complementary image; ``extra``: unknown keys, kept."""

    file: str
    role: str
    axis: str | None = None
    bit: int | None = None
    inverted: bool = False
    extra: dict | None = None


@dataclass(frozen=True, eq=False)
class PatternManifest:
    """A pattern set: ``kind`` (graycode, …), the projector size it is drawn for, and its images in order."""

    kind: str
    projector_width: int
    projector_height: int
    images: list[PatternImage]
    extra: dict | None = None


@dataclass(frozen=True, eq=False)
class CaptureManifest:
    """A capture set. **Fields:** projector size; ``board``: the calibration target, e.g.
    ``{"kind": "chessboard", "inner_corners": [9, 6], "square_m": 0.03}``; ``patterns``: what was
    projected; ``views``: folder names, one per board pose; ``extra``: unknown keys, kept."""

    projector_width: int
    projector_height: int
    board: dict
    patterns: PatternManifest
    views: list[str]
    extra: dict | None = None

    def image_path(self, capture_dir, view: str, image) -> pathlib.Path:
        """Where the camera image of pattern ``image`` (a :class:`PatternImage`) in ``view`` lies."""
        return pathlib.Path(capture_dir) / view / image.file
