"""``diffprocam live --app touch``: the projected touch interface of the robot-arm paper, live.

The loop learns the empty surface from the first frames, lays the interface out on the largest
projection area (:class:`diffprocam.pipelines.TouchInterface`), and from then on, per frame: detects the
touches, turns them into section events (press, hold, release), draws the interface in its own content
pixels — the sections outlined, the touched ones lit; or, with ``--touch-ui drawing``, the finger's
strokes — and keystones it into the projector (the area's homography), so it appears undistorted on the
surface. Events are printed as JSON lines on stdout, ``{"frame", "event", "section", "touch", "ui"}``,
and with ``--sink ros`` also published as JSON ``std_msgs/String`` on the ``touch/events`` topic.

``--source sim`` is the hand simulator: the Kinect-v2-like camera 1 m above a tilted table, a hand
tapping points of it again and again, rendered live at ``--fps``.
"""

import json
import sys
import time

import cv2
import numpy as np

from diffprocam.perceive import FingerDrawing, TouchSettings, parse_grid
from diffprocam.pipelines import TouchInterface, simulate_touch
from diffprocam.render import keystone_homography
from diffprocam.sim import default_rgbd_rig

from ..frames import Frame
from ..sources.pacing import Pacer

CONTENT_SIZE = (640, 400)  # the interface's own pixels, keystoned onto the area
_CLEAR = [("clear", (0.85, 0.0, 1.0, 0.18))]


class HandSimSource:
    """The hand simulator as a live source: depth frames of a scripted touch session, looping.

    **Attributes:** ``rig``: the simulated RGB-D rig; ``camera_size``; ``session``: the
    :class:`~diffprocam.pipelines.SimulatedTouch` being played."""

    def __init__(self, fps: float | None = 30.0, seed: int = 0, hands: int = 1):
        self.rig = default_rgbd_rig()
        self.session = simulate_touch(seed=seed, hands=hands, n_points=15, camera=self.rig.depth_camera)
        self.camera_size = (self.rig.depth_camera.width, self.rig.depth_camera.height)
        self._frames = self.session.frames()
        self._pacer = Pacer(fps)
        self._index = 0
        self._seed = seed

    def read(self) -> Frame:
        try:
            depth = next(self._frames)
        except StopIteration:  # play the touches again; the surface stays learnt
            self._seed += 1
            self.session = simulate_touch(
                seed=self._seed, n_points=15, renderer=self.session.renderer, empty_frames=0
            )
            self._frames = self.session.frames()
            depth = next(self._frames)
        t = self._pacer.wait()
        self._index += 1
        return Frame(self._index - 1, t, depth)

    def close(self) -> None:
        pass


class RosEvents:
    """Publishes each event as a JSON ``std_msgs/String`` on ``topic``."""

    def __init__(self, topic: str = "touch/events"):
        from ..ros import import_rospy, init_node

        rospy, _ = import_rospy()
        from std_msgs.msg import String

        init_node()
        self._string = String
        self._publisher = rospy.Publisher(topic, String, queue_size=10)

    def publish(self, event: dict) -> None:
        self._publisher.publish(self._string(data=json.dumps(event)))

    def close(self) -> None:
        self._publisher.unregister()


class TouchApp:
    """The content and warp stages of the loop: detect, publish, draw the interface, keystone it.

    **Arguments:** ``interface``: a :class:`~diffprocam.pipelines.TouchInterface` with a rig;
    ``projector_size``: ``(W, H)``; ``drawing``: the finger-drawing interface instead of buttons;
    ``publish``: called with every event (a dict); ``log``: called with status changes.
    """

    def __init__(
        self, interface: TouchInterface, projector_size, drawing: bool = False, publish=None, log=None
    ):
        self.interface, self.projector_size, self.drawing = interface, tuple(projector_size), drawing
        self.publish, self.log = publish or (lambda event: None), log or (lambda line: None)
        self._canvas = None
        self._homography = None
        self._area = None
        self.status = None
        self.events = 0

    def content(self, frame: Frame) -> np.ndarray:
        """One frame → the interface image in content pixels (black while there is no layout)."""
        interface = self.interface
        touch = interface.update(frame.depth)
        if touch.status != self.status:
            self.status = touch.status
            self.log(f"touch: {touch.status}" + (f" ({touch.message})" if touch.message else ""))
        layout = interface.layout
        w, h = CONTENT_SIZE
        image = np.zeros((h, w, 3), np.uint8)
        if layout is None:
            return image
        if interface.area is not self._area:
            self._area = interface.area
            self._homography = keystone_homography(interface.area, CONTENT_SIZE)
            self._canvas = FingerDrawing(layout, CONTENT_SIZE) if self.drawing else None
        for event in interface.events:
            if event["event"] != "hold":
                event = {"frame": frame.index, **event}
                self.events += 1
                self.publish(event)
        touched = {e["section"] for e in interface.events if e["event"] != "release"}
        for section in layout.sections:
            x0, y0, x1, y1 = section.rect
            (u0, v0), (u1, v1) = np.round(
                layout.to_content(np.array([[x0, y0], [x1, y1]]), CONTENT_SIZE)
            ).astype(int)
            lit = section.name in touched
            cv2.rectangle(
                image, (u0, v0), (u1, v1), (255, 200, 40) if lit else (90, 90, 90), -1 if lit else 3
            )
            cv2.putText(image, section.name, (u0 + 8, v0 + 30), cv2.FONT_HERSHEY_SIMPLEX, 0.9,
                        (0, 0, 0) if lit else (200, 200, 200), 2, cv2.LINE_AA)  # fmt: skip
        if self._canvas is not None:
            self._canvas.update({t.id: layout.to_ui(t.point) for t in touch.touches})
            image = self._canvas.render(image)
        for t in touch.touches:  # a ring under each fingertip: the user sees the touch was seen
            u, v = np.round(layout.to_content(layout.to_ui(t.point), CONTENT_SIZE)).astype(int)
            cv2.circle(image, (int(u), int(v)), 14, (255, 255, 255), 2, cv2.LINE_AA)
        return image

    def warp(self, depth: np.ndarray, image: np.ndarray) -> np.ndarray:
        """The interface image keystoned onto the projection area (the surface is flat: no depth needed)."""
        if self._homography is None:
            return np.zeros((self.projector_size[1], self.projector_size[0], 3), np.uint8)
        return cv2.warpPerspective(image, self._homography, self.projector_size, flags=cv2.INTER_LINEAR)


def run(args, log) -> int:
    import diffprocam
    import runtime

    try:
        columns, rows = parse_grid(args.touch_sections)
    except ValueError as error:
        raise ValueError(f"--touch-sections: {error}") from None
    if args.frames is not None and args.frames < 1:
        raise ValueError("--frames: expected a positive number of frames")
    if args.source == "sim":
        source = HandSimSource(fps=args.fps or None, seed=args.seed)
    else:
        source = runtime.open_source(args.source, fps=args.fps or None, depth_scale=args.depth_scale)
    try:
        if args.calib is not None:
            calibration = diffprocam.load(args.calib)
            if getattr(calibration, "projector", None) is None:
                raise ValueError(f"--calib: {args.calib} has no projector: the touch interface needs a rig")
            rig = calibration.rig
        elif hasattr(source, "rig"):
            rig = source.rig.procam
        else:
            raise ValueError(f"--calib FILE (a camera-projector rig) is required for --source {args.source}")
        if source.camera_size != rig.camera.size:
            raise ValueError(f"--source {args.source}: depth is {source.camera_size[0]}x{source.camera_size[1]}, "
                             f"the calibrated camera {rig.camera.width}x{rig.camera.height}")  # fmt: skip
        drawing = args.touch_ui == "drawing"
        interface = TouchInterface(rig.camera, rig, TouchSettings(), columns=columns, rows=rows,
                                   sections=_CLEAR if drawing else None)  # fmt: skip
        ros = RosEvents() if args.sink.partition(":")[0] == "ros" else None

        def publish(event):
            print(json.dumps(event), flush=True)
            if ros is not None:
                ros.publish(event)

        projector_size = rig.projector.size
        if args.projector is not None and tuple(args.projector) != tuple(projector_size):
            raise ValueError(f"--projector: the interface is keystoned for the calibrated {projector_size[0]}x"
                             f"{projector_size[1]} projector, not {args.projector[0]}x{args.projector[1]}")  # fmt: skip
        app = TouchApp(interface, projector_size, drawing, publish, log)
        sink = runtime.open_sink(args.sink, projector_size, fps=args.fps or 30.0, identify_s=args.identify)
        try:
            loop = runtime.LiveLoop(source, app.content, app.warp, sink, log=log, log_every_s=args.log_every)
            if hasattr(sink, "on_quit"):
                sink.on_quit = loop.stop
            log(f"live: touch interface, {args.source} -> {args.sink}" + (" (drawing)" if drawing else ""))
            started = time.perf_counter()
            result = loop.run(frames=args.frames)
        finally:
            sink.close()
            if ros is not None:
                ros.close()
    finally:
        source.close()
    if args.json:
        summary = result.summary()
        summary["touch"] = {
            "events": app.events,
            "status": app.status,
            "wall_s": round(time.perf_counter() - started, 2),
        }
        print(json.dumps(summary), file=sys.stdout)
    return 0
