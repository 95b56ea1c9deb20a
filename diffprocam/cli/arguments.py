"""Argument types shared by subcommands (``argparse`` ``type=`` callables)."""

import argparse
import re

_SIZE = re.compile(r"^\s*(\d{1,5})\s*[xX×]\s*(\d{1,5})\s*$")


def image_size(text: str) -> tuple[int, int]:
    """``"1280x800"`` → ``(1280, 800)``: width × height in pixels."""
    match = _SIZE.match(text)
    if not match or min(int(match.group(1)), int(match.group(2))) < 1:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels such as 1280x800, got {text!r}")
    return int(match.group(1)), int(match.group(2))
