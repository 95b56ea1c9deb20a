"""Package exports imported on first use (PEP 562).

A package lists each public name with the module that defines it; the module is imported when a caller
first asks for the name. Importing the package then costs only what is used: above all, JAX (about a
second of start-up) stays out of a process that only reads, summarises or converts calibration files,
or prints the command line's help.
"""

import importlib
import sys


def lazy_exports(package: str, names: dict[str, str]):
    """``(__getattr__, __dir__)`` for the ``__init__`` of ``package``: ``names`` maps each public name
    to the module that defines it, relative to ``package`` (``"._camera"``) or absolute."""

    def __getattr__(name: str):
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(names))

    return __getattr__, __dir__
