"""Atomic file replacement: a reader sees the old file or the new one, never a half-written one.

The text is written to a temporary file in the target's own folder (so the final ``os.replace`` is a
rename within one file system, which POSIX and Windows make atomic), flushed and ``fsync``-ed, then
renamed over the target; the folder is ``fsync``-ed so the rename survives a power cut. If anything fails
before the rename the temporary file is removed and an existing target is left untouched.
"""

import contextlib
import os
import pathlib
import tempfile


def _new_file_mode(path: pathlib.Path) -> int:
    # mkstemp creates files readable by the owner only; give the result the mode a plain open() would
    # (or keep the mode of the file being replaced).
    try:
        return path.stat().st_mode & 0o777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    **Arguments:** ``path``: the target file; its folder must exist. ``text``: the complete contents.

    **Raises:** ``OSError`` when the folder is missing or not writable (the target is then unchanged).
    """
    path = pathlib.Path(path)
    data = text.encode("utf-8")
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, _new_file_mode(path))
        os.replace(tmp_name, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        raise
    _fsync_folder(path.parent)


def _fsync_folder(folder: pathlib.Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # e.g. Windows, where folders cannot be opened; the rename is already durable there
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
