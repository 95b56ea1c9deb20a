"""The command line's help and usage errors: every command's ``--help`` works and shows examples, building
the parser imports no JAX (``--help`` stays fast), and errors read ``diffprocam fit direct: error: ...``
on one line."""

import argparse
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from diffprocam.cli import build_parser, main
from diffprocam.cli.arguments import image_size


def _commands(parser: argparse.ArgumentParser, path=()):
    """Every command path of ``parser`` (``("calibrate", "procam")``, groups too) with its parser."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*path, name), sub
                yield from _commands(sub, (*path, name))


COMMANDS = dict(_commands(build_parser()))


@pytest.mark.parametrize(
    "code",
    [
        "import diffprocam",
        "import diffprocam.cli; diffprocam.cli.build_parser()",
        "import diffprocam.cli; diffprocam.cli.build_parser().parse_args(['info', 'rig.json'])",
    ],
)
def test_the_package_and_the_parser_import_no_jax(code):
    check = "import sys; heavy = [m for m in ('jax', 'equinox', 'cv2', 'matplotlib') if m in sys.modules]"
    done = subprocess.run(
        [sys.executable, "-c", f"{code}\n{check}\nprint(heavy)"], capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == "[]", f"{code!r} imported {done.stdout.strip()}"


def test_lazy_names_resolve():
    import diffprocam

    assert diffprocam.Camera.__name__ == "Camera" and callable(diffprocam.load)
    assert {"Camera", "load", "save", "calibrate_procam", "Warper"} <= set(dir(diffprocam))
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        diffprocam.nonexistent  # noqa: B018


@pytest.mark.parametrize(
    "path",
    [(), *COMMANDS],
    ids=lambda path: " ".join(path) or "diffprocam",
)
def test_every_help_exits_0_with_examples(path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*path, "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert "example" in text, f"diffprocam {' '.join(path)} --help has no examples"
    for phrase in ("the report", "the paper", "report's"):
        assert phrase not in text.lower(), f"diffprocam {' '.join(path)} --help refers to {phrase!r}"


PROJECTOR_COMMANDS = [
    path
    for path, parser in COMMANDS.items()
    if any(action.dest == "projector" and action.type is image_size for action in parser._actions)
]


def test_projector_size_commands_found():
    assert ("patterns", "circles") in PROJECTOR_COMMANDS and ("fit", "direct") in PROJECTOR_COMMANDS


@pytest.mark.parametrize("path", PROJECTOR_COMMANDS, ids=" ".join)
def test_projector_0x0_is_one_line_exit_2(path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*path, "--projector", "0x0"])
    assert exit_.value.code == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and not captured.out, captured.err
    assert lines[0].startswith(f"diffprocam {' '.join(path)}: error: argument --projector:"), lines[0]
    assert "'0x0'" in lines[0]


def test_usage_error_names_the_nested_command(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["calibrate", "procam"])
    assert exit_.value.code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("diffprocam calibrate procam: error: the following arguments are required")


def test_handler_error_names_the_nested_command(tmp_path, capsys):
    assert main(["patterns", "circles", "--projector", "64x64", "--out", str(tmp_path), "--frames", "0"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line == "diffprocam patterns circles: error: --frames: expected at least 1 frame, got 0"


def test_handler_error_of_calibrate_procam(tmp_path, capsys):
    assert main(["calibrate", "procam", str(tmp_path / "missing"), "--out", str(tmp_path / "rig.json")]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("diffprocam calibrate procam: error: "), line


def test_patterns_circles_writes_rgb_circles_at_the_manifest_centres(tmp_path, capsys):
    code = main(["patterns", "circles", "--projector", "320x200", "--out", str(tmp_path)])
    assert code == 0
    assert capsys.readouterr().out.startswith("wrote 41 circles images and patterns.json to ")
    manifest = json.loads((tmp_path / "patterns.json").read_text())
    assert manifest["kind"] == "circles" and manifest["projector"] == {"width": 320, "height": 200}
    black, first = manifest["images"][0], manifest["images"][1]
    assert black["role"] == "black" and not cv2.imread(str(tmp_path / black["file"])).any()
    image = cv2.imread(str(tmp_path / first["file"]))[..., ::-1]  # RGB
    for channel, (x, y) in enumerate(first["centres"]):
        pixel = image[round(y), round(x)]
        assert pixel[channel] == 255 and np.count_nonzero(pixel) == 1


def test_patterns_circles_json_summary(tmp_path, capsys):
    argv = [
        "patterns",
        "circles",
        "--projector",
        "320x200",
        "--out",
        str(tmp_path),
        "--frames",
        "2",
        "--json",
    ]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == {"out": str(tmp_path), "images": 3, "projector": [320, 200], "frames": 2}


def test_patterns_circles_too_small_for_the_radius(tmp_path, capsys):
    assert main(["patterns", "circles", "--projector", "64x40", "--out", str(tmp_path)]) == 2
    assert "do not fit three to a 64x40 frame" in capsys.readouterr().err


def test_parser_choices_match_the_readers():
    from diffprocam.cli import convert, info
    from diffprocam.io import TARGETS
    from diffprocam.io._opencv_storage import TRANSLATION_UNITS

    assert convert.TARGETS == TARGETS
    assert info.TRANSLATION_UNITS == tuple(TRANSLATION_UNITS)
