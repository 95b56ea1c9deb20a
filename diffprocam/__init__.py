"""diffprocam: a differentiable projector–camera engine.

The names here are what a script needs: the models, ``load``/``save`` for every file kind, the pipelines
(:mod:`diffprocam.pipelines`) and the warp. Every one of them is imported on first use, so that
``import diffprocam`` (and the command line's ``--help``) does not pay for JAX (about a second) or the
fitting and rasterising stacks before a name is used.
"""

from typing import TYPE_CHECKING

from ._lazy import lazy_exports

if TYPE_CHECKING:  # what type checkers and editors see; at run time, __getattr__ below
    from .boards import Board as Board
    from .io import Calibration as Calibration
    from .io import load as load
    from .io import save as save
    from .models import Camera as Camera
    from .models import DirectMatrix as DirectMatrix
    from .models import ProcamRig as ProcamRig
    from .models import Projector as Projector
    from .models import RigidTransform as RigidTransform
    from .pipelines import calibrate_camera as calibrate_camera
    from .pipelines import calibrate_procam as calibrate_procam
    from .pipelines import decode_capture as decode_capture
    from .pipelines import fit_direct as fit_direct
    from .pipelines import fit_trifocal as fit_trifocal
    from .pipelines import refine as refine
    from .pipelines import simulate_procam_capture as simulate_procam_capture
    from .pipelines import simulate_rgbd_sequence as simulate_rgbd_sequence
    from .render import Warper as Warper

__version__ = "0.1.0"

# public name -> module that defines it, imported on first access (PEP 562)
_LAZY = {
    "Calibration": "diffprocam.io",
    "load": "diffprocam.io",
    "save": "diffprocam.io",
    "Camera": "diffprocam.models",
    "DirectMatrix": "diffprocam.models",
    "ProcamRig": "diffprocam.models",
    "Projector": "diffprocam.models",
    "RigidTransform": "diffprocam.models",
    "Board": "diffprocam.boards",
    "Warper": "diffprocam.render",
    "calibrate_camera": "diffprocam.pipelines",
    "calibrate_procam": "diffprocam.pipelines",
    "decode_capture": "diffprocam.pipelines",
    "fit_direct": "diffprocam.pipelines",
    "fit_trifocal": "diffprocam.pipelines",
    "refine": "diffprocam.pipelines",
    "simulate_procam_capture": "diffprocam.pipelines",
    "simulate_rgbd_sequence": "diffprocam.pipelines",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
