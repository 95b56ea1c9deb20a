"""``diffprocam.capture/1``: a capture set, ``CAPTURE/capture.json`` + ``CAPTURE/<view>/<image file>``.

```json
{"format": "diffprocam.capture/1", "projector": {"width": 1280, "height": 800},
 "board": {"kind": "chessboard", "inner_corners": [9, 6], "square_m": 0.03},
 "patterns": {"kind": "graycode", "projector": {...}, "images": [...]},
 "views": ["view_00", "view_01"]}
```
Each view folder holds the camera's image of every pattern in ``patterns.images`` under that image's
``file`` name. The pattern set need not come from our generator: any manifest of this form decodes.
"""

from ..structured_light import CaptureManifest
from ._patterns import FORMAT as PATTERNS_FORMAT
from ._patterns import patterns_from_json, patterns_to_json, relative_name
from ._validate import Field

FORMAT = "diffprocam.capture/1"
FILE_NAME = "capture.json"
MAX_VIEWS = 10_000


def _board_from_json(field: Field) -> dict:
    board = dict(field.object())
    board["kind"] = field.get("kind").string(max_length=64)
    if field.has("inner_corners"):
        corners = field.get("inner_corners")
        items = corners.items()
        if len(items) != 2:
            raise corners.expected("two integers >= 2 (columns, rows)")
        board["inner_corners"] = [item.integer(minimum=2, maximum=1000) for item in items]
    if field.has("square_m"):
        board["square_m"] = field.get("square_m").number(positive=True)
    return board


def capture_from_json(root: Field) -> CaptureManifest:
    width, height = root.get("projector").image_size()
    board = _board_from_json(root.get("board"))
    patterns_field = root.get("patterns")
    if patterns_field.has("format") and patterns_field.get("format").string() != PATTERNS_FORMAT:
        raise patterns_field.get("format").expected(repr(PATTERNS_FORMAT))
    patterns = patterns_from_json(patterns_field)
    if (patterns.projector_width, patterns.projector_height) != (width, height):
        raise patterns_field.get("projector").error(
            f"expected the capture's projector size {width}x{height},"
            f" got {patterns.projector_width}x{patterns.projector_height}"
        )
    views_field = root.get("views")
    views = [relative_name(item) for item in views_field.items(MAX_VIEWS)]
    if len(set(views)) != len(views):
        raise views_field.error("expected distinct view names, got duplicates")
    extra = root.extra({"format", "projector", "board", "patterns", "views"})
    return CaptureManifest(width, height, board, patterns, views, extra or None)


def capture_to_json(manifest: CaptureManifest) -> dict:
    out = {
        "format": FORMAT,
        "projector": {"width": int(manifest.projector_width), "height": int(manifest.projector_height)},
        "board": dict(manifest.board),
        "patterns": patterns_to_json(manifest.patterns),
        "views": [str(view) for view in manifest.views],
    }
    for key, value in (manifest.extra or {}).items():
        out.setdefault(key, value)
    return out
