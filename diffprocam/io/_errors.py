"""The one exception every reader and writer in :mod:`diffprocam.io` raises for bad files."""


class FileFormatError(ValueError):
    """A file is missing, malformed, of an unknown format, or holds a value that fails validation.

    The message names the file, the field (a JSON path such as ``camera.K``) and what was expected, so a
    user can open the file and fix it: ``rig.json: camera.K: expected a 3x3 array of finite numbers, got 3x2``.

    **Attributes:** ``file``: the path as given; ``field``: the JSON path of the offending value (``""``
    for the file as a whole); ``reason``: what was expected and found.
    """

    def __init__(self, file, field: str, reason: str):
        self.file = str(file)
        self.field = field
        self.reason = reason
        where = f"{self.file}: {field}: " if field else f"{self.file}: "
        super().__init__(where + reason)
