"""Argument types shared by subcommands (``argparse`` ``type=`` callables) and the checks of outputs."""

import argparse
import pathlib
import re
import tempfile

_SIZE = re.compile(r"^\s*(\d{1,5})\s*[xX×]\s*(\d{1,5})\s*$")


def image_size(text: str) -> tuple[int, int]:
    """``"1280x800"`` → ``(1280, 800)``: width × height in pixels."""
    match = _SIZE.match(text)
    if not match or min(int(match.group(1)), int(match.group(2))) < 1:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels such as 1280x800, got {text!r}")
    return int(match.group(1)), int(match.group(2))


def output_path(path, option: str = "--out", folder: bool = False) -> pathlib.Path:
    """``path`` checked as a place to write, before any work: the rule of every command that writes.

    Missing folders above the output are created now (as ``mkdir -p``), so ``--out results/rig.json``
    works in a fresh checkout (a folder output itself is made by the work); but a path whose nearest
    existing folder cannot be written in, that runs through a file, or that names a folder where a file
    is written (``folder=False``) or a file where a folder is (``folder=True``) is a
    :class:`CommandError` naming ``option``, and nothing is created then. Commands write their outputs
    only when the work has succeeded, so an existing output survives a failed run.
    """
    from . import CommandError

    path = pathlib.Path(path)
    if folder and path.exists() and not path.is_dir():
        raise CommandError(f"{option}: {path} is a file, not a folder")
    if not folder and path.is_dir():
        raise CommandError(f"{option}: {path} is a folder; give the file to write")
    parent = path if folder else path.parent
    existing = parent.absolute()
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise CommandError(f"{option}: cannot write {path}: {existing} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=existing):  # the only sure test (permissions, read-only mounts)
            pass
        path.parent.mkdir(parents=True, exist_ok=True)  # a folder output itself is the work's to make
    except OSError as error:
        raise CommandError(
            f"{option}: cannot write {path}: {error.strerror or error} in {existing}"
        ) from None
    return path
