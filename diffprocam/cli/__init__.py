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
    "live",
    "demo",
)


class CommandError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="diffprocam",
        description="Differentiable projector-camera calibration, simulation and projection mapping.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in _COMMAND_MODULES:
        importlib.import_module(f"diffprocam.cli.{name}").register(subparsers)
    return parser


def _enable_compilation_cache() -> None:
    """Reuse compiled XLA programs across runs (first calls compile for seconds); opt out with
    ``JAX_COMPILATION_CACHE_DIR=""``. Every program is cached, not only those that took over a second to
    compile (JAX's default): a calibration traces many small ones, and together they dominate a run."""
    cache_home = pathlib.Path(os.environ.get("XDG_CACHE_HOME", pathlib.Path.home() / ".cache"))
    path = os.environ.get("JAX_COMPILATION_CACHE_DIR", str(cache_home / "diffprocam" / "jax"))
    if path:
        import jax

        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _enable_compilation_cache()
    try:
        return int(args.handler(args) or 0)
    except (CommandError, ValueError, OSError) as error:
        print(f"diffprocam {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"diffprocam {args.command}: interrupted", file=sys.stderr)
        return 130
