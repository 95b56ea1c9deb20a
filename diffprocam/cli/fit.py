"""``diffprocam fit``: fit a model to correspondences in a CSV file."""

import importlib

_FIT_MODULES = ("fit_direct", "fit_trifocal")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "fit", help="fit a direct depth->projector matrix or a trifocal tensor to a CSV"
    )
    fit_subparsers = parser.add_subparsers(dest="fit_command", metavar="MODEL", required=True)
    for name in _FIT_MODULES:
        importlib.import_module(f"diffprocam.cli.{name}").register(fit_subparsers)
