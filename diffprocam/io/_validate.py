"""Typed readers for fields of a parsed JSON document, with errors that say where and what.

A :class:`Field` is a value plus where it came from (file and JSON path). Its readers check type, range
and shape and return plain Python / numpy values, or raise :class:`FileFormatError` with a message such as
``rig.json: camera.K: expected a 3x3 array of finite numbers, got 3x2``. Booleans are never numbers here
(Python's ``json`` makes ``true`` an ``int``), and arrays are checked level by level so a million-element
list is refused on its length before anything is converted.
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._errors import FileFormatError

MAX_LIST_LENGTH = 100_000
"""Longest list a reader accepts where the format does not fix the length (views, images, points)."""

_MISSING = object()


def describe(value) -> str:
    """A short phrase for a JSON value, as used in error messages ("a string", "3x2", "true")."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return f"the string {value[:40]!r}"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        shape = _array_shape(value)
        return "x".join(map(str, shape)) if shape is not None else f"a list of {len(value)} items"
    return type(value).__name__


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _array_shape(value) -> tuple[int, ...] | None:
    """Shape of a rectangular nested list of numbers, or ``None``."""
    shape = []
    level = value
    while isinstance(level, list):
        shape.append(len(level))
        if not level:
            break
        level = level[0]
    if len(shape) > 8 or math.prod(shape) > MAX_LIST_LENGTH:
        return None
    try:
        flat = np.array(value, dtype=object)
    except ValueError:
        return None
    if flat.shape != tuple(shape) or not all(_is_number(x) for x in flat.ravel()):
        return None
    return tuple(shape)


@dataclass(frozen=True)
class Field:
    """A JSON value at ``path`` in ``file``; readers return it validated or raise :class:`FileFormatError`."""

    file: str
    path: str
    value: Any

    def error(self, reason: str) -> FileFormatError:
        return FileFormatError(self.file, self.path, reason)

    def expected(self, what: str) -> FileFormatError:
        return self.error(f"expected {what}, got {describe(self.value)}")

    # --- navigation -----------------------------------------------------------------------------------
    def _child_path(self, key) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    def get(self, key: str, default=_MISSING) -> "Field | None":
        """The member ``key`` of this object; ``None`` (or a missing-field error) when absent or null."""
        members = self.object()
        if key not in members or members[key] is None:
            if default is _MISSING:
                raise FileFormatError(self.file, self._child_path(key), "missing (required)")
            return default
        return Field(self.file, self._child_path(key), members[key])

    def has(self, key: str) -> bool:
        return self.object().get(key) is not None

    def items(self, max_length: int = MAX_LIST_LENGTH) -> list["Field"]:
        """The elements of this list."""
        if not isinstance(self.value, list):
            raise self.expected("a list")
        if len(self.value) > max_length:
            raise self.error(f"expected at most {max_length} items, got {len(self.value)}")
        return [Field(self.file, self._child_path(i), item) for i, item in enumerate(self.value)]

    def extra(self, known: set[str]) -> dict:
        """Members of this object whose keys are not in ``known`` (kept so a round trip preserves them)."""
        return {key: value for key, value in self.object().items() if key not in known}

    # --- scalars --------------------------------------------------------------------------------------
    def object(self) -> dict:
        if not isinstance(self.value, dict):
            raise self.expected("an object")
        return self.value

    def number(self, *, minimum: float | None = None, positive: bool = False) -> float:
        if not _is_number(self.value):
            raise self.expected("a number")
        try:
            value = float(self.value)
        except OverflowError:
            value = math.inf
        if not math.isfinite(value):
            raise self.expected("a finite number")
        if positive and value <= 0:
            raise self.expected("a positive number")
        if minimum is not None and value < minimum:
            raise self.expected(f"a number >= {minimum}")
        return value

    def integer(self, *, minimum: int | None = None, maximum: int | None = None) -> int:
        if not isinstance(self.value, int) or isinstance(self.value, bool):
            raise self.expected("an integer")
        if minimum is not None and self.value < minimum:
            raise self.expected(f"an integer >= {minimum}")
        if maximum is not None and self.value > maximum:
            raise self.expected(f"an integer <= {maximum}")
        return self.value

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.expected("true or false")
        return self.value

    def string(self, *, choices=None, max_length: int = 4096) -> str:
        if not isinstance(self.value, str) or not self.value:
            raise self.expected("a non-empty string")
        if len(self.value) > max_length:
            raise self.error(f"expected a string of at most {max_length} characters, got {len(self.value)}")
        if choices is not None and self.value not in choices:
            raise self.expected("one of " + ", ".join(repr(c) for c in choices))
        return self.value

    def image_size(self) -> tuple[int, int]:
        """``(width, height)`` from an object ``{"width": W, "height": H}``, each in 1..65536 pixels."""
        return (
            self.get("width").integer(minimum=1, maximum=65536),
            self.get("height").integer(minimum=1, maximum=65536),
        )

    # --- arrays ---------------------------------------------------------------------------------------
    def array(self, *shape: int | tuple[int, ...] | None) -> np.ndarray:
        """A float64 array; each entry of ``shape`` is a length, a tuple of allowed lengths, or ``None``.

        ``field.array(3, 3)`` reads a 3×3 matrix, ``field.array((4, 5, 8))`` a vector of 4, 5 or 8 numbers.
        """
        wanted = "x".join(
            "N" if n is None else "|".join(map(str, n)) if isinstance(n, tuple) else str(n) for n in shape
        )
        what = (
            f"a {wanted} array of finite numbers" if len(shape) > 1 else f"a list of {wanted} finite numbers"
        )
        level = [self.value]
        for n in shape:
            next_level = []
            for item in level:
                if not isinstance(item, list):
                    raise self.expected(what)
                ok = n is None or (len(item) in n if isinstance(n, tuple) else len(item) == n)
                if not ok or len(item) > MAX_LIST_LENGTH:
                    raise self.expected(what)
                next_level.extend(item)
            if len(next_level) > MAX_LIST_LENGTH:
                raise self.error(f"expected {what}, got more than {MAX_LIST_LENGTH} numbers")
            level = next_level
        if not all(_is_number(x) for x in level):
            raise self.expected(what)
        try:
            values = np.array(self.value, dtype=np.float64)
        except OverflowError:
            raise self.error(f"expected {what}, got a number too large for float64") from None
        if not np.all(np.isfinite(values)):
            raise self.error(f"expected {what}, got a non-finite value")
        return values


def fit_counts_from_json(root: Field) -> tuple[float | None, int | None, int | None]:
    """``rms_px``, ``inliers``, ``n`` of a fit (each optional; ``inliers ≤ n``)."""
    rms = root.get("rms_px").number(minimum=0.0) if root.has("rms_px") else None
    inliers = root.get("inliers").integer(minimum=0) if root.has("inliers") else None
    n = root.get("n").integer(minimum=0) if root.has("n") else None
    if inliers is not None and n is not None and inliers > n:
        raise root.get("inliers").error(f"expected at most n = {n} inliers, got {inliers}")
    return rms, inliers, n


def check_fit_counts(rms_px, inliers, n) -> None:
    """A record's fit quality as its constructor gets it: ``rms_px`` a finite real number ≥ 0, ``inliers``
    and ``n`` integers ≥ 0 with ``inliers ≤ n``, each optional (``ValueError`` naming the field otherwise).
    numpy and JAX scalars count as numbers."""

    def scalar_of(value, kinds: str) -> bool:  # a 0-d number of these numpy kinds (bools are not)
        return hasattr(value, "__float__") and np.ndim(value) == 0 and np.asarray(value).dtype.kind in kinds

    if rms_px is not None and not (scalar_of(rms_px, "iuf") and math.isfinite(float(rms_px)) and rms_px >= 0):
        raise ValueError(f"rms_px: expected a finite number >= 0 (pixels) or None, got {rms_px!r}")
    for name, value in (("inliers", inliers), ("n", n)):
        if value is not None and not (scalar_of(value, "iu") and value >= 0):
            raise ValueError(f"{name}: expected an integer >= 0 or None, got {value!r}")
    if inliers is not None and n is not None and inliers > n:
        raise ValueError(f"inliers: expected at most n = {n}, got {inliers}")


def fit_counts_to_json(rms_px, inliers, n) -> dict:
    out = {}
    if rms_px is not None:
        out["rms_px"] = float(rms_px)
    if inliers is not None:
        out["inliers"] = int(inliers)
    if n is not None:
        out["n"] = int(n)
    return out
