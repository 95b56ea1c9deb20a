"""diffprocam: a differentiable projector–camera engine.

The names here are what a script needs: the models, ``load``/``save`` for every file kind, the pipelines
(:mod:`diffprocam.pipelines`) and the warp. The pipelines and the warp are imported on first use, so that
``import diffprocam`` (and the command line's ``--help``) does not pay for the fitting and rasterising
stacks it may not need.
"""

import importlib

from .io import Calibration as Calibration
from .io import load as load
from .io import save as save
from .models import Camera as Camera
from .models import DirectMatrix as DirectMatrix
from .models import ProcamRig as ProcamRig
from .models import Projector as Projector
from .models import RigidTransform as RigidTransform

__version__ = "0.1.0"

# public name -> module that defines it, imported on first access (PEP 562)
_LAZY = {
    "Board": "diffprocam.boards",
    "Warper": "diffprocam.render",
    "calibrate_camera": "diffprocam.pipelines",
    "calibrate_procam": "diffprocam.pipelines",
    "decode_capture": "diffprocam.pipelines",
    "fit_direct": "diffprocam.pipelines",
    "fit_trifocal": "diffprocam.pipelines",
    "simulate_procam_capture": "diffprocam.pipelines",
    "simulate_rgbd_sequence": "diffprocam.pipelines",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'diffprocam' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
