"""The ``diffprocam`` command line (structure of DESIGN §3).

Each subcommand lives in its own module with ``register(subparsers)``; the module's handler returns an
exit code. Errors that users can fix are raised as :class:`CommandError` (or any ``ValueError`` /
``OSError`` subclass) and printed as one line on stderr with exit code 2.
"""

import argparse
import importlib
import os
import pathlib
import sys

# Modules providing subcommands, in the order `--help` lists them.
_COMMAND_MODULES = (
    "info",
    "convert",
    "simulate",
    "calibrate",
    "fit",
    "warp",
    "patterns",
    "decode",
    "capture",
    "touch",
    "track",
    "spotlight",
    "live",
    "demo",
    "refine",
)


class CommandError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line, ``diffprocam fit direct: error: ...`` (as a handler's errors are),
    without argparse's usage block; ``--help`` shows the usage. Subcommands' parsers are of this class
    too (``add_subparsers`` makes parsers of its parent's class)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


EXAMPLES = """\
examples:
  diffprocam patterns graycode --projector 1280x800 --out patterns/   # images to project
  diffprocam simulate procam --out capture/                           # or a simulated capture
  diffprocam calibrate procam capture/ --out rig.json                 # camera + projector + pose
  diffprocam info rig.json
  diffprocam warp --calib rig.json --depth depth.png --image content.png --out projector.png
  diffprocam demo --out out/demo                                      # all of it on the simulated rig

`diffprocam COMMAND --help` shows each command's options and examples.
"""


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="diffprocam",
        description="Differentiable projector-camera calibration, simulation and projection mapping.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"diffprocam {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in _COMMAND_MODULES:
        importlib.import_module(f"diffprocam.cli.{name}").register(subparsers)
    return parser


def _enable_compilation_cache() -> None:
    """Reuse compiled XLA programs across runs (first calls compile for seconds); opt out with
    ``JAX_COMPILATION_CACHE_DIR=""``. Every program is cached, not only those that took over a second to
    compile (JAX's default): a calibration traces many small ones, and together they dominate a run.

    Set through JAX's environment variables, which it reads when it is imported, so that a command that
    never computes (``info``, ``convert``) does not import JAX for this; where JAX is already imported
    (``main`` called from a script), through its configuration."""
    cache_home = pathlib.Path(os.environ.get("XDG_CACHE_HOME", pathlib.Path.home() / ".cache"))
    path = os.environ.get("JAX_COMPILATION_CACHE_DIR", str(cache_home / "diffprocam" / "jax"))
    if not path:
        return
    os.environ["JAX_COMPILATION_CACHE_DIR"] = path
    os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
    jax = sys.modules.get("jax")
    if jax is not None:
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def command_path(args: argparse.Namespace) -> str:
    """``"diffprocam calibrate procam"``: the program and every subcommand level of ``args`` (a group's
    subparsers store their choice as ``<group>_command``)."""
    words, name = ["diffprocam", args.command], args.command
    while getattr(args, f"{name}_command", None):
        name = getattr(args, f"{name}_command")
        words.append(name)
    return " ".join(words)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _enable_compilation_cache()
    try:
        return int(args.handler(args) or 0)
    except (CommandError, ValueError, OSError) as error:
        print(f"{command_path(args)}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{command_path(args)}: interrupted", file=sys.stderr)
        return 130
