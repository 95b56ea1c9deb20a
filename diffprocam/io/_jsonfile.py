"""JSON text in and out: strict parsing of hostile input, and readable output with exact floats."""

import json
import math
import sys

import numpy as np

from ._errors import FileFormatError
from ._textfile import read_text


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a JSON number; calibration values must be finite")


def read_json_object(path) -> dict:
    """Parse ``path`` as a JSON object.

    ``NaN``/``Infinity`` (which Python's ``json`` accepts by default) are refused, as are top-level
    values other than an object and documents nested so deeply that the parser would exhaust the stack.

    **Raises:** :class:`FileFormatError` naming the line and column of a syntax error.
    """
    text = read_text(path)
    try:
        value = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as error:
        reason = "truncated JSON" if error.pos >= len(text.rstrip()) else "invalid JSON"
        raise FileFormatError(
            path, "", f"{reason} at line {error.lineno} column {error.colno}: {error.msg}"
        ) from None
    except ValueError as error:
        raise FileFormatError(path, "", str(error)) from None
    except RecursionError:
        raise FileFormatError(path, "", "JSON nested too deeply") from None
    if not isinstance(value, dict):
        raise FileFormatError(
            path, "", f"expected a JSON object at the top level, got {type(value).__name__}"
        )
    return value


def _scalar(value) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite number {value} to a JSON file")
    return json.dumps(value, ensure_ascii=False)


def _is_jax_array(value) -> bool:
    """Whether ``value`` is a JAX array, without importing JAX (none exists before it is imported)."""
    jax = sys.modules.get("jax")
    return jax is not None and isinstance(value, jax.Array)


def _is_scalar(value) -> bool:
    return value is None or isinstance(value, bool | int | float | str)


def dumps_json(value, indent: int = 2) -> str:
    """``value`` as indented JSON text; lists of numbers stay on one line (a matrix row per line).

    Floats are written with ``repr``, the shortest text that reads back to the identical float64.

    **Raises:** ``ValueError`` for NaN/inf or a value JSON cannot hold (the caller writes nothing).
    """
    return _dumps(value, 0, indent) + "\n"


def _dumps(value, level: int, indent: int) -> str:
    if isinstance(value, np.generic | np.ndarray) or _is_jax_array(value):
        value = np.asarray(value).tolist()  # numbers from a fit, written as plain JSON
    if _is_scalar(value):
        return _scalar(value)
    pad, inner = " " * (indent * level), " " * (indent * (level + 1))
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = []
        for key, item in value.items():
            if not isinstance(key, str):
                raise ValueError(f"JSON object keys must be strings, got {key!r}")
            items.append(f"{inner}{_scalar(key)}: {_dumps(item, level + 1, indent)}")
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list | tuple):
        if all(_is_scalar(item) for item in value):
            return "[" + ", ".join(_scalar(item) for item in value) + "]"
        return (
            "[\n" + ",\n".join(inner + _dumps(item, level + 1, indent) for item in value) + "\n" + pad + "]"
        )
    raise ValueError(f"cannot write a {type(value).__name__} to a JSON file")
