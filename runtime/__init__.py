"""The runtime on the robot: live depth in, projector frames out (the only package with threads and devices).

:class:`LiveLoop` runs capture → content → warp → sink with latest-frame hand-over and counts every
fault; sources, sinks and contents are small objects that it composes (``runtime.sources``,
``runtime.sinks``, ``runtime.content``), typed by the Protocols :class:`Source`, :class:`Sink` and
:class:`ThreadBoundSink`; :class:`FaultInjector` makes any source misbehave on purpose.

Importing the runtime makes OpenMP's idle workers sleep at once (``OMP_WAIT_POLICY=PASSIVE`` unless
set): numba's rasteriser workers otherwise spin after each frame's parallel loop and take the cores
from the OpenCV and XLA threads that run next, which on a machine with few cores slows every frame.
It must be set before numba starts its OpenMP pool, so import the runtime first.
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from . import content as content
from . import sinks as sinks
from . import sources as sources
from .errors import MissingDependency as MissingDependency
from .errors import RosMasterUnavailable as RosMasterUnavailable
from .errors import SinkUnavailable as SinkUnavailable
from .errors import SourceDisconnected as SourceDisconnected
from .errors import SourceExhausted as SourceExhausted
from .faults import FaultInjector as FaultInjector
from .faults import FaultPlan as FaultPlan
from .frames import Frame as Frame
from .health import Health as Health
from .loop import DropPolicy as DropPolicy
from .loop import LiveLoop as LiveLoop
from .loop import LoopResult as LoopResult
from .mailbox import Mailbox as Mailbox
from .protocols import Sink as Sink
from .protocols import Source as Source
from .protocols import ThreadBoundSink as ThreadBoundSink
from .sinks import open_sink as open_sink
from .sources import open_source as open_source
