"""Cameras in ROS ``camera_info`` YAML (``camera_calibration_parsers``, ``camera_info_manager``).

```yaml
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}   # also as a block mapping
distortion_model: plumb_bob            # 5 coefficients; rational_polynomial: 8
distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
rectification_matrix: {rows: 3, cols: 3, data: [...]}
projection_matrix: {rows: 3, cols: 4, data: [...]}
```
The schema is fixed, so it is read with a small parser for the YAML subset these files use (block
mappings, flow or block lists of numbers, plain or quoted strings, comments) instead of a general YAML
library: nothing in the file can construct objects. Written files use OpenCV's pixel convention, which is
ROS's too. ``rectification_matrix`` and ``projection_matrix`` describe a rectified stereo pair; for one
camera we write ``R = I`` and ``P = [K | 0]`` and keep the ones read in ``extra["ros"]``.
"""

import json
import re

import numpy as np

from ._atomic import atomic_write_text
from ._calibration import Calibration, device_from_arrays
from ._errors import FileFormatError
from ._textfile import read_text
from ._validate import Field

DISTORTION_MODELS = {"plumb_bob": (0, 4, 5), "rational_polynomial": (8,)}
_MAX_DEPTH = 8
_KEY = re.compile(r"^([A-Za-z_][\w.-]*)\s*:(?:\s+(.*))?$")
_INT = re.compile(r"^[-+]?\d{1,18}$")
_FLOAT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")
_PLAIN_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_./-]*$")


def _scalar(text: str):
    lowered = text.lower()
    if _INT.match(text):
        return int(text)
    if _FLOAT.match(text):
        return float(text)
    if lowered in (".nan", ".inf", "-.inf", "+.inf"):
        return float(lowered.replace(".", ""))
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered in ("null", "~"):
        return None
    if len(text) >= 2 and text[0] == text[-1] == '"':
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return text[1:-1]
    if len(text) >= 2 and text[0] == text[-1] == "'":
        return text[1:-1].replace("''", "'")
    return text


def _strip_comment(line: str) -> str:
    quote = None
    for i, char in enumerate(line):
        if quote:
            quote = None if char == quote else quote
        elif char in "\"'":
            quote = char
        elif char == "#" and (i == 0 or line[i - 1] in " \t"):
            return line[:i]
    return line


class _Parser:
    """The YAML subset of camera_info files: block mappings, flow/block sequences of scalars."""

    def __init__(self, path, text: str):
        self.path = path
        self.lines = []  # (line number, indent, content)
        for number, raw in enumerate(text.splitlines(), 1):
            line = _strip_comment(raw).rstrip()
            stripped = line.strip()
            if not stripped or stripped in ("---", "...") or stripped.startswith("%"):
                continue
            indent = len(line) - len(line.lstrip(" "))
            if line[indent] == "\t":
                self.fail(number, "tabs are not allowed for indentation in YAML")
            self.lines.append((number, indent, stripped))
        self.pos = 0

    def fail(self, number, reason):
        raise FileFormatError(self.path, "", f"line {number}: {reason}")

    def document(self) -> dict:
        if not self.lines:
            raise FileFormatError(self.path, "", "empty file")
        value = self.block(self.lines[0][1], 0)
        if self.pos < len(self.lines):
            self.fail(self.lines[self.pos][0], "unexpected indentation")
        if not isinstance(value, dict):
            raise FileFormatError(self.path, "", "expected a mapping of keys at the top level")
        return value

    def block(self, indent: int, depth: int):
        if depth > _MAX_DEPTH:
            self.fail(self.lines[self.pos][0], "nested too deeply")
        if self.lines[self.pos][2].startswith("-"):
            return self.sequence(indent, depth)
        mapping = {}
        while self.pos < len(self.lines) and self.lines[self.pos][1] == indent:
            number, _, content = self.lines[self.pos]
            match = _KEY.match(content)
            if not match:
                self.fail(number, f"expected 'key: value', got {content[:40]!r}")
            key, rest = match.group(1), (match.group(2) or "").strip()
            if key in mapping:
                self.fail(number, f"duplicate key {key!r}")
            self.pos += 1
            mapping[key] = self.value(rest, number, indent, depth)
        if self.pos < len(self.lines) and self.lines[self.pos][1] > indent:
            self.fail(self.lines[self.pos][0], "unexpected indentation")
        return mapping

    def value(self, rest: str, number: int, indent: int, depth: int):
        if rest.startswith("[") or rest.startswith("{"):
            return self.flow(rest, number)
        if rest:
            return _scalar(rest)
        if self.pos < len(self.lines):
            _, next_indent, content = self.lines[self.pos]
            if next_indent > indent or (next_indent == indent and content.startswith("-")):
                return self.block(next_indent, depth + 1)
        return None

    def sequence(self, indent: int, depth: int) -> list:
        items = []
        while self.pos < len(self.lines) and self.lines[self.pos][1] == indent:
            number, _, content = self.lines[self.pos]
            if not content.startswith("-"):
                break
            self.pos += 1
            items.append(self.value(content[1:].strip(), number, indent, depth))
        return items

    def flow(self, text: str, number: int):
        """A flow list ``[1, 2, ...]`` (possibly over several lines) or mapping ``{rows: 3, ...}``."""
        while text.count("[") + text.count("{") > text.count("]") + text.count("}"):
            if self.pos >= len(self.lines):
                self.fail(number, "unterminated '[' or '{'")
            text += " " + self.lines[self.pos][2]
            self.pos += 1
        return self.flow_value(text.strip(), number, 0)

    def flow_value(self, text: str, number: int, depth: int):
        if depth > _MAX_DEPTH:
            self.fail(number, "nested too deeply")
        if not (text.startswith("[") or text.startswith("{")):
            return _scalar(text)
        closing = "]" if text[0] == "[" else "}"
        if not text.endswith(closing):
            self.fail(number, f"expected {closing!r} at the end of {text[:40]!r}")
        parts, level, start = [], 0, 1
        for i, char in enumerate(text[1:-1], 1):
            level += char in "[{"
            level -= char in "]}"
            if char == "," and level == 0:
                parts.append(text[start:i].strip())
                start = i + 1
        last = text[start:-1].strip()
        if last:
            parts.append(last)
        if text[0] == "[":
            return [self.flow_value(part, number, depth + 1) for part in parts]
        mapping = {}
        for part in parts:
            key, sep, rest = part.partition(":")
            if not sep:
                self.fail(number, f"expected 'key: value' inside '{{}}', got {part[:40]!r}")
            mapping[key.strip()] = self.flow_value(rest.strip(), number, depth + 1)
        return mapping


def _ros_matrix(field: Field, rows: int, cols: int | tuple) -> np.ndarray:
    n_rows = field.get("rows").integer(minimum=0, maximum=16)
    n_cols = field.get("cols").integer(minimum=0, maximum=16)
    allowed = cols if isinstance(cols, tuple) else (cols,)
    if n_rows != rows or n_cols not in allowed:
        raise field.error(
            f"expected rows: {rows}, cols: {'|'.join(map(str, allowed))}, got {n_rows}x{n_cols}"
        )
    return field.get("data").array(n_rows * n_cols).reshape(n_rows, n_cols)


def read_ros_camera_info(path) -> Calibration:
    """A camera-only :class:`Calibration` from a ROS ``camera_info`` YAML file.

    **Raises:** :class:`FileFormatError` naming the key that is missing or malformed; for a distortion
    model other than ``plumb_bob`` (5 coefficients) or ``rational_polynomial`` (8), such as ``equidistant``.
    """
    root = Field(str(path), "", _Parser(path, read_text(path)).document())
    width = root.get("image_width").integer(minimum=1, maximum=65536)
    height = root.get("image_height").integer(minimum=1, maximum=65536)
    K_field = root.get("camera_matrix")
    K = _ros_matrix(K_field, 3, 3)
    model_field = root.get("distortion_model", None)
    model = model_field.string(choices=tuple(DISTORTION_MODELS)) if model_field is not None else "plumb_bob"
    dist = None
    if root.has("distortion_coefficients"):
        dist = _ros_matrix(root.get("distortion_coefficients"), 1, DISTORTION_MODELS[model]).ravel()
    ros = {}
    if root.has("camera_name"):
        ros["camera_name"] = str(root.get("camera_name").value)
    if root.has("rectification_matrix"):
        ros["rectification_matrix"] = _ros_matrix(root.get("rectification_matrix"), 3, 3).tolist()
    if root.has("projection_matrix"):
        ros["projection_matrix"] = _ros_matrix(root.get("projection_matrix"), 3, 4).tolist()
    camera = device_from_arrays(K_field, K, dist, width, height)
    return Calibration(camera, extra={"ros": ros} if ros else None)


def _block_matrix(name: str, matrix: np.ndarray) -> str:
    data = ", ".join(repr(float(x)) for x in matrix.ravel())
    return f"{name}:\n  rows: {matrix.shape[0]}\n  cols: {matrix.shape[1]}\n  data: [{data}]\n"


def ros_camera_info_text(camera, camera_name: str = "camera") -> str:
    """The ``camera_info`` YAML for ``camera`` (``R = I``, ``P = [K | 0]``)."""
    K = np.asarray(camera.K, dtype=np.float64)
    dist = np.asarray(camera.dist, dtype=np.float64)
    model = "plumb_bob" if dist.size == 5 else "rational_polynomial"
    name = camera_name if _PLAIN_NAME.match(camera_name) else json.dumps(camera_name)
    return (
        f"image_width: {camera.width}\n"
        f"image_height: {camera.height}\n"
        f"camera_name: {name}\n"
        + _block_matrix("camera_matrix", K)
        + f"distortion_model: {model}\n"
        + _block_matrix("distortion_coefficients", dist.reshape(1, -1))
        + _block_matrix("rectification_matrix", np.eye(3))
        + _block_matrix("projection_matrix", np.concatenate([K, np.zeros((3, 1))], axis=1))
    )


def write_ros_camera_info(camera, path, camera_name: str = "camera") -> None:
    """Write ``camera`` as ROS ``camera_info`` YAML, atomically."""
    atomic_write_text(path, ros_camera_info_text(camera, camera_name))
