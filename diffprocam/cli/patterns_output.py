"""What every ``diffprocam patterns`` kind does with its images: write them with the manifest, and
print one summary line."""

import json
import pathlib


def write_pattern_set(out: pathlib.Path, images, manifest) -> None:
    """Write ``images`` under the file names of ``manifest``'s entries, then ``out/patterns.json``;
    an image that cannot be written is an ``OSError`` naming the file."""
    import cv2

    from ..io import save

    out.mkdir(parents=True, exist_ok=True)
    for image, entry in zip(images, manifest.images, strict=True):
        if not cv2.imwrite(str(out / entry.file), image):
            raise OSError(f"could not write {out / entry.file}")
    save(manifest, out / "patterns.json")


def print_summary(args, manifest, **extra) -> None:
    """The command's one summary line on stdout: JSON with ``--json`` (``extra`` adds keys), else a
    sentence."""
    width, height = args.projector
    if args.json:
        summary = {"out": str(args.out), "images": len(manifest.images), "projector": [width, height]}
        print(json.dumps(summary | extra))
    else:
        what = f"{len(manifest.images)} {manifest.kind} images"
        print(f"wrote {what} and patterns.json to {args.out} for a {width}x{height} projector")
