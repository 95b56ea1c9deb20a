"""diffprocam: a differentiable projector–camera engine."""

from .io import load as load
from .io import save as save
from .models import Camera as Camera
from .models import Projector as Projector
from .models import RigidTransform as RigidTransform

__version__ = "0.1.0"
