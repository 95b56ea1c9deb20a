"""Reading a file's text with the limits that keep hostile input harmless."""

import pathlib

from ._errors import FileFormatError

MAX_FILE_BYTES = 64 * 1024 * 1024
"""Largest file any reader accepts: calibrations are kilobytes, a manifest of thousands of images a few
hundred; anything bigger is a mistake (or an attack on memory) and is refused before it is parsed."""


def read_text(path) -> str:
    """The UTF-8 text of ``path``, refusing files over :data:`MAX_FILE_BYTES`.

    **Raises:** :class:`FileFormatError` for a missing, unreadable, oversized or non-UTF-8 file.
    """
    path = pathlib.Path(path)
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise FileFormatError(path, "", "no such file") from None
    except IsADirectoryError:
        raise FileFormatError(path, "", "is a folder, expected a file") from None
    except OSError as error:
        raise FileFormatError(path, "", f"cannot be read ({error.strerror or error})") from None
    if len(data) > MAX_FILE_BYTES:
        raise FileFormatError(
            path, "", f"larger than {MAX_FILE_BYTES // (1024 * 1024)} MiB; not a calibration file"
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise FileFormatError(path, "", f"not UTF-8 text (byte {error.start})") from None
