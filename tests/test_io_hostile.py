"""Malformed and hostile files: each gives a FileFormatError naming the file, the field and the expectation."""

import copy
import json

import numpy as np
import pytest

from diffprocam.io import FileFormatError, load
from diffprocam.io._textfile import MAX_FILE_BYTES

GOOD = {
    "format": "diffprocam.calibration/1",
    "camera": {
        "width": 640,
        "height": 480,
        "K": [[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]],
        "dist": [0.1, 0, 0, 0, 0],
    },
    "projector": {
        "width": 1280,
        "height": 800,
        "K": [[1500.0, 0, 640], [0, 1500.0, 1200], [0, 0, 1]],
        "dist": [0] * 5,
    },
    "T_projector_camera": [[1, 0, 0, 0.2], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
    "rms_px": {"camera": 0.1},
}


def write(tmp_path, text, name="rig.json"):
    path = tmp_path / name
    path.write_text(text) if isinstance(text, str) else path.write_bytes(text)
    return path


def modified(path_keys, value):
    doc = copy.deepcopy(GOOD)
    target = doc
    for key in path_keys[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path_keys[-1]]
    else:
        target[path_keys[-1]] = value
    return doc


def test_the_good_file_loads(tmp_path):
    assert load(write(tmp_path, json.dumps(GOOD))).projector.height == 800


@pytest.mark.parametrize(
    "keys, value, field, message",
    [
        (
            ("camera", "K"),
            [[500.0, 0], [0, 500.0], [0, 0]],
            "camera.K",
            "expected a 3x3 array of finite numbers, got 3x2",
        ),
        (("camera", "K"), "eye(3)", "camera.K", "got the string 'eye(3)'"),
        (("camera", "K"), [[True, 0, 320], [0, 500.0, 240], [0, 0, 1]], "camera.K", "expected a 3x3 array"),
        (("camera", "K"), [[500.0, 0, 320], [0, 500.0, 240], [0, 0, 2]], "camera.K", "[0, 0, 1]"),
        (("camera", "K"), [[-500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]], "camera.K", "positive"),
        (("camera", "K"), [[-12345.678, 0, 320], [0, 500.0, 240], [0, 0, 1]], "camera.K", "non-finite"),
        (("camera", "dist"), [0.1, 0.2, 0.3], "camera.dist", "4|5|8"),
        (("camera", "dist"), [0.0] * 1_000_000, "camera.dist", "4|5|8"),
        (("camera", "width"), True, "camera.width", "expected an integer, got true"),
        (("camera", "width"), 640.5, "camera.width", "expected an integer"),
        (("camera", "width"), 0, "camera.width", ">= 1"),
        (("camera", "height"), 10**9, "camera.height", "<= 65536"),
        (("camera", "height"), KeyError, "camera.height", "missing"),
        (("camera",), KeyError, "camera", "missing"),
        (("camera",), [1, 2], "camera", "expected an object"),
        (("T_projector_camera",), KeyError, "T_projector_camera", "missing"),
        (
            ("T_projector_camera",),
            [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
            "T_projector_camera",
            "rotation",
        ),
        (
            ("T_projector_camera",),
            [[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
            "T_projector_camera",
            "det",
        ),
        (
            ("T_projector_camera",),
            [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]],
            "T_projector_camera",
            "last row",
        ),
        (("rms_px", "camera"), -1.0, "rms_px.camera", ">= 0"),
        (("rms_px", "camera"), "0.1", "rms_px.camera", "expected a number"),
        (("views",), {"a": 1}, "views", "expected a list"),
    ],
)
def test_bad_fields_are_named(tmp_path, keys, value, field, message):
    text = json.dumps(modified(keys, value)).replace("-12345.678", "1e400")  # overflows to inf on parsing
    path = write(tmp_path, text)
    with pytest.raises(FileFormatError) as info:
        load(path)
    assert info.value.field == field and info.value.file == str(path)
    assert message in str(info.value) and str(info.value).startswith(f"{path}: {field}: ")


def test_rotation_tolerance_is_1e_minus_6(tmp_path):
    angle = 0.3
    R = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = R * (1 + 1e-8)
    assert load(write(tmp_path, json.dumps(modified(("T_projector_camera",), T.tolist()))))
    T[:3, :3] = R * (1 + 1e-5)
    with pytest.raises(FileFormatError, match="orthonormal"):
        load(write(tmp_path, json.dumps(modified(("T_projector_camera",), T.tolist()))))


@pytest.mark.parametrize(
    "text, message",
    [
        (json.dumps(GOOD)[:-40], "truncated JSON"),
        ("", "truncated JSON"),
        ('{"format": "diffprocam.calibration/1", "camera": NaN}', "NaN is not a JSON number"),
        ('{"format": "diffprocam.calibration/1", "camera": -Infinity}', "-Infinity is not a JSON number"),
        ("[1, 2, 3]", "expected a JSON object at the top level, got list"),
        ('"camera"', "expected a JSON object at the top level, got str"),
        ("[" * 200_000 + "]" * 200_000, "nested too deeply"),
        ('{"format": "diffprocam.calibration/1", "camera": {"width": 1' + "0" * 5000 + "}}", "digits"),
        (b"\xff\xfe{}", "not UTF-8"),
    ],
)
def test_broken_json_is_refused_with_a_reason(tmp_path, text, message):
    with pytest.raises(FileFormatError, match=message):
        load(write(tmp_path, text))


def test_format_is_required_and_checked(tmp_path):
    with pytest.raises(FileFormatError, match=r"format: missing"):
        load(write(tmp_path, json.dumps(modified(("format",), KeyError))))
    with pytest.raises(FileFormatError, match=r"format: expected a non-empty string, got 1"):
        load(write(tmp_path, json.dumps(modified(("format",), 1))))
    with pytest.raises(FileFormatError) as info:
        load(write(tmp_path, json.dumps(modified(("format",), "diffprocam.calibration/2"))))
    assert "this build, which reads diffprocam.calibration/1" in str(info.value)
    with pytest.raises(FileFormatError) as info:
        load(write(tmp_path, json.dumps(modified(("format",), "kalibr.camchain/1"))))
    assert "unknown format 'kalibr.camchain/1'" in str(info.value) and "diffprocam.capture/1" in str(
        info.value
    )


def test_oversized_files_are_refused_before_parsing(tmp_path):
    path = tmp_path / "huge.json"
    with open(path, "wb") as handle:
        handle.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(FileFormatError, match="larger than 64 MiB"):
        load(path)


def test_folder_without_manifest(tmp_path):
    with pytest.raises(FileFormatError, match="capture.json"):
        load(tmp_path)


DIRECT = {
    "format": "diffprocam.direct/1",
    "M": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]],
    "projector": {"width": 8, "height": 8},
    "inliers": 10,
    "n": 20,
}
TRIFOCAL = {
    "format": "diffprocam.trifocal/1",
    "T": np.ones((3, 3, 3)).tolist(),
    "P": np.ones((3, 3, 4)).tolist(),
}
IMAGES = [{"file": "white.png", "role": "white"}, {"file": "x00.png", "role": "gray", "axis": "x", "bit": 0}]
PATTERNS = {
    "format": "diffprocam.patterns/1",
    "kind": "graycode",
    "projector": {"width": 8, "height": 8},
    "images": IMAGES,
}
CAPTURE = {
    "format": "diffprocam.capture/1",
    "projector": {"width": 8, "height": 8},
    "board": {"kind": "chessboard", "inner_corners": [9, 6], "square_m": 0.03},
    "patterns": {k: v for k, v in PATTERNS.items() if k != "format"},
    "views": ["view_00"],
}


@pytest.mark.parametrize(
    "doc, keys, value, field, message",
    [
        (DIRECT, ("M",), [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "M", "3x4 array"),
        (DIRECT, ("M",), [[0] * 4] * 3, "M", "all zeros"),
        (DIRECT, ("projector",), {"width": 8}, "projector.height", "missing"),
        (DIRECT, ("model",), "cubic", "model", "one of 'direct'"),
        (DIRECT, ("distortion",), {"center": [0, 0], "scale": 1, "k": [0.1]}, "distortion", "only allowed"),
        (DIRECT, ("inliers",), 30, "inliers", "at most n = 20"),
        (DIRECT, ("n",), -1, "n", ">= 0"),
        (TRIFOCAL, ("T",), np.ones((3, 3)).tolist(), "T", "3x3x3 array"),
        (TRIFOCAL, ("P",), np.ones((3, 3, 3)).tolist(), "P", "3x3x4 array"),
        (PATTERNS, ("images",), [], "images", "at least one"),
        (
            PATTERNS,
            ("images",),
            [{"file": "../../etc/passwd", "role": "white"}],
            "images[0].file",
            "relative file name",
        ),
        (
            PATTERNS,
            ("images",),
            [{"file": "/etc/passwd", "role": "white"}],
            "images[0].file",
            "relative file name",
        ),
        (
            PATTERNS,
            ("images",),
            [{"file": "x.png", "role": "gray", "axis": "x"}],
            "images[0]",
            "needs 'axis'",
        ),
        (
            PATTERNS,
            ("images",),
            [{"file": "x.png", "role": "gray", "axis": "z", "bit": 0}],
            "images[0].axis",
            "'x', 'y'",
        ),
        (
            PATTERNS,
            ("images",),
            [{"file": "x.png", "role": "gray", "axis": "x", "bit": 3}],
            "images[0].bit",
            "below 3",
        ),
        (
            PATTERNS,
            ("images",),
            [{"file": "x.png", "role": "white", "inverted": 0}],
            "images[0].inverted",
            "true or false",
        ),
        (PATTERNS, ("images",), [{"file": "x.png", "role": "white"}] * 5000, "images", "at most 4096"),
        (CAPTURE, ("views",), ["view_00", "view_00"], "views", "distinct"),
        (CAPTURE, ("views",), ["../elsewhere"], "views[0]", "relative file name"),
        (CAPTURE, ("board", "inner_corners"), [9, 6, 1], "board.inner_corners", "two integers"),
        (CAPTURE, ("board", "square_m"), 0, "board.square_m", "positive"),
        (CAPTURE, ("board",), KeyError, "board", "missing"),
        (CAPTURE, ("patterns", "projector"), {"width": 16, "height": 8}, "patterns.projector", "8x8"),
        (
            CAPTURE,
            ("patterns", "format"),
            "diffprocam.calibration/1",
            "patterns.format",
            "diffprocam.patterns/1",
        ),
    ],
)
def test_bad_fields_in_every_format(tmp_path, doc, keys, value, field, message):
    assert load(write(tmp_path, json.dumps(doc))) is not None
    changed = copy.deepcopy(doc)
    target = changed
    for key in keys[:-1]:
        target = target[key]
    if value is KeyError:
        del target[keys[-1]]
    else:
        target[keys[-1]] = value
    with pytest.raises(FileFormatError) as info:
        load(write(tmp_path, json.dumps(changed)))
    assert info.value.field == field
    assert message is None or message in str(info.value)
