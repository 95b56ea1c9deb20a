"""``diffprocam.patterns/1``: the manifest (``patterns.json``) written next to a set of pattern images.

```json
{"format": "diffprocam.patterns/1", "kind": "graycode", "projector": {"width": 1280, "height": 800},
 "images": [{"file": "white.png", "role": "white"}, {"file": "black.png", "role": "black"},
            {"file": "x09.png", "role": "gray", "axis": "x", "bit": 9, "inverted": false}]}
```
File names are relative to the manifest's folder and may not leave it (no absolute paths, no ``..``), so a
manifest from elsewhere cannot make a reader open arbitrary files. Gray-code images (``role: gray``) name
their ``axis`` (``x``: columns, ``y``: rows) and ``bit`` (0 = least significant, DESIGN §1).
"""

import pathlib

from ..structured_light import PatternImage, PatternManifest
from ._validate import Field

FORMAT = "diffprocam.patterns/1"
MAX_IMAGES = 4096
_ROLES_WITH_BITS = ("gray",)


def relative_name(field: Field) -> str:
    """A file or folder name relative to the manifest's folder that stays inside it."""
    name = field.string(max_length=255)
    path = pathlib.PurePosixPath(name.replace("\\", "/"))
    if path.is_absolute() or ".." in path.parts or ":" in name or name.strip() != name:
        raise field.expected("a relative file name inside the manifest's folder")
    return name


_IMAGE_KEYS = {"file", "role", "axis", "bit", "inverted"}


def _image_from_json(field: Field) -> PatternImage:
    role = field.get("role").string(max_length=64)
    axis = field.get("axis").string(choices=("x", "y")) if field.has("axis") else None
    bit = field.get("bit").integer(minimum=0, maximum=30) if field.has("bit") else None
    if role in _ROLES_WITH_BITS and (axis is None or bit is None):
        raise field.error(f"a {role!r} image needs 'axis' (x or y) and 'bit'")
    inverted = field.get("inverted").boolean() if field.has("inverted") else False
    return PatternImage(
        relative_name(field.get("file")), role, axis, bit, inverted, field.extra(_IMAGE_KEYS) or None
    )


def _image_to_json(image: PatternImage) -> dict:
    out = {"file": image.file, "role": image.role}
    if image.axis is not None:
        out["axis"] = image.axis
    if image.bit is not None:
        out["bit"] = int(image.bit)
    out["inverted"] = bool(image.inverted)
    for key, value in (image.extra or {}).items():
        out.setdefault(key, value)
    return out


_KNOWN = {"format", "kind", "projector", "images"}


def patterns_from_json(root: Field) -> PatternManifest:
    kind = root.get("kind").string(max_length=64)
    width, height = root.get("projector").image_size()
    images = [_image_from_json(item) for item in root.get("images").items(MAX_IMAGES)]
    if not images:
        raise root.get("images").error("expected at least one image")
    for image, item in zip(images, root.get("images").items(MAX_IMAGES), strict=True):
        limit = max(1, ((width if image.axis == "x" else height) - 1).bit_length())
        if image.bit is not None and image.bit >= limit:
            raise item.get("bit").error(
                f"expected a bit below {limit} for a {width}x{height} projector's {image.axis} axis, got {image.bit}"
            )
    return PatternManifest(kind, width, height, images, root.extra(_KNOWN) or None)


def patterns_to_json(manifest: PatternManifest) -> dict:
    out = {
        "format": FORMAT,
        "kind": manifest.kind,
        "projector": {"width": int(manifest.projector_width), "height": int(manifest.projector_height)},
        "images": [_image_to_json(image) for image in manifest.images],
    }
    for key, value in (manifest.extra or {}).items():
        out.setdefault(key, value)
    return out
