"""Keeping the live loop's calibration true: photometric refinement in the background (``live --refine``).

The loop already has what :func:`diffprocam.refine` needs: every frame's colour and depth, and the
projector image that was on while it was exposed. :class:`LiveRefiner` watches them from its own thread
and refines in a worker process of its own:

1. *Frames.* It keeps the last ``window`` frames whose projector images differ (a mean change of at
   least ``min_change`` grey levels: the refinement needs content that varies at every pixel) and whose
   depth agrees with the others' (a static scene; a frame that moved restarts the window).
2. *Drift.* On each new window it predicts the camera images from the current calibration
   (:func:`diffprocam.render.projector_light`, each pixel's albedo and room light eliminated:
   :func:`diffprocam.fit.eliminate_affine`) and compares the residual with the one it measured when the
   calibration was last known good. A residual ``drift_ratio`` times higher means the projector moved.
3. *Refinement.* From the next window whose frames all come after the drift, it refines the calibration
   (:func:`diffprocam.refine`, coarse to fine) on half of the pixels — a checkerboard of 16×16 blocks —
   and predicts the other half, the held-back pixels, with the current and the refined calibration.
4. *Swap.* If the refined one predicts the held-back pixels better, it is swapped into the warper
   (:meth:`diffprocam.render.Warper.set_calibration`: one assignment, between two frames) and logged.

The loop never waits for any of this: :meth:`LiveRefiner.observe` only leaves the newest frame in a
mailbox (older ones are dropped while the refiner is busy). The refiner's thread only keeps the window;
steps 2–3 run in a worker process at a low scheduling priority (nice 18), so that the loop wins every
contest for a core and the refinement takes the time it leaves. A process, not a low-priority thread,
for two reasons: XLA runs a compiled program on a pool of threads that take the priority of the thread
that created them (the loop's, which compiled its own programs first); and a low-priority thread that
is preempted while it holds Python's interpreter lock stalls the loop until it runs again. ``diffprocam live --refine`` runs it
(:func:`run`); with ``--source sim`` the source is a closed loop,
:class:`~runtime.sources.PhotometricSimSource`, whose projector is knocked at ``--bump-at``.
"""

import dataclasses
import json
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import Connection

import numpy as np

from .frames import Frame
from .mailbox import Mailbox, MailboxClosed

_BLOCK = 16  # camera pixels: the checkerboard of fitted and held-back pixels
_EVAL_PIXELS = 4096  # pixels a drift check or a held-back comparison predicts
_NICE = 18  # the refinement's scheduling priority: the lowest but one
_STRIDE = 4  # pixels: the window's change tests look at every fourth pixel each way


@dataclasses.dataclass(frozen=True)
class RefineEvent:
    """Something the refiner did. **Fields:** ``kind``: ``"baseline"``, ``"drift"``, ``"swap"`` or
    ``"rejected"``; ``frame``: the newest frame of the window it judged; ``loop_frame``: the newest frame
    the loop had processed when it happened (a swap takes effect from the next); ``t``: ``perf_counter()`` seconds;
    ``residual``: grey levels (the prediction residual that triggered it, or the held-back residual
    after a swap); ``before``: the held-back residual of the calibration it replaced (swaps and
    rejections); ``seconds``: how long the refinement took."""

    kind: str
    frame: int
    loop_frame: int
    t: float
    residual: float
    before: float | None = None
    seconds: float | None = None


class _Window:
    """The last frames of distinct content of a static scene. The tests compare every ``_STRIDE``-th
    pixel each way: a mean over a sixteenth of the image says as much, and the loop's thread, which
    runs them, stays light."""

    def __init__(self, size: int, min_change: float, max_depth_change: float = 0.02):
        self.size, self.min_change, self.max_depth_change = size, min_change, max_depth_change
        self.frames: list = []
        self._last = None  # the newest kept frame's (depth, projector image), subsampled

    def add(self, index: int, depth: np.ndarray, colour: np.ndarray, shown: np.ndarray) -> bool:
        """Add a frame; whether the window changed."""
        sparse_depth = np.where(np.isfinite(d := depth[::_STRIDE, ::_STRIDE]), d, 0.0)
        sparse_shown = shown[::_STRIDE, ::_STRIDE].astype(np.float32)
        if self._last is not None:
            last_depth, last_shown = self._last
            if np.mean(np.abs(sparse_shown - last_shown)) < self.min_change:
                return False
            both = (sparse_depth > 0) & (last_depth > 0)
            moved = np.abs(sparse_depth - last_depth) > self.max_depth_change * np.where(
                both, sparse_depth, 1.0
            )
            if both.any() and np.mean(moved[both]) > 0.05:
                self.frames.clear()  # the scene moved: start again
        self._last = sparse_depth, sparse_shown
        depth = np.where(np.isfinite(depth), depth, 0.0).astype(np.float64)
        self.frames.append((index, depth, _grey(colour), np.round(shown).astype(np.uint8)))
        del self.frames[: -self.size]
        return True

    @property
    def full(self) -> bool:
        return len(self.frames) == self.size


def _lower_priority() -> None:
    """Nice the calling process to :data:`_NICE`; where that is not possible it keeps its priority."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, _NICE)
    except (AttributeError, OSError):
        pass


def _grey(image: np.ndarray) -> np.ndarray:
    return image.mean(axis=-1) if image.ndim == 3 else image.astype(np.float64)


class LiveRefiner:
    """Background photometric refinement of a live loop's calibration (see the module docstring).

    **Arguments:** ``calibration``: the warper's calibration now (a ``Calibration`` or
    :class:`~diffprocam.models.ProcamRig`); ``warper``: the loop's :class:`~diffprocam.render.Warper`;
    ``log``: called with a line per event; ``window``: frames per refinement (≥ 3); ``min_change``:
    grey levels two kept frames' projector images differ by at least; ``drift_ratio``: residual rise
    that counts as drift; ``options``: :class:`~diffprocam.fit.PhotometricOptions` of the refinement
    (default: 4096 pixels, 10 steps per level: the loop shares the CPU); ``check_every_s``: the most often a window is checked for
    drift (each check predicts the window: CPU time the loop may need); ``seed``: the pixel samples'.

    **Attributes:** ``calibration``: the current one; ``events``: :class:`RefineEvent` s so far.

    The worker process starts at :meth:`warm_up` (or :meth:`start`) and ends at :meth:`stop`.
    """

    def __init__(self, calibration, warper, log: Callable[[str], None] | None = None, window: int = 4,
                 min_change: float = 8.0, drift_ratio: float = 1.5, options=None, check_every_s: float = 1.0,
                 seed: int = 0):  # fmt: skip
        import diffprocam
        from diffprocam.fit import PhotometricOptions

        if not isinstance(calibration, diffprocam.Calibration):
            calibration = diffprocam.Calibration.from_rig(calibration)
        self.calibration = calibration
        self.warper, self.log = warper, log or (lambda _: None)
        self.check_every_s = float(check_every_s)
        self._last_check = -np.inf
        options = options or PhotometricOptions(max_pixels=4096, max_steps=10)
        self.events: list[RefineEvent] = []
        self._window = _Window(int(window), float(min_change))
        self._box = Mailbox()
        self._settings = (calibration, options, float(drift_ratio), seed)
        self._worker = self._pipe = None
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._latest = -1  # the newest frame the loop has offered

    # --- the loop's side -------------------------------------------------------------------------------

    def observe(self, frame: Frame, shown: np.ndarray | None) -> None:
        """Offer a processed frame and the projector image that lit it (never blocks)."""
        self._latest = frame.index
        if shown is None or frame.colour is None:
            return
        self._box.put((frame.index, frame.depth, frame.colour, shown))

    def start(self) -> "LiveRefiner":
        self._start_worker()
        self._thread = threading.Thread(target=self._run, name="live-refine", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 60.0) -> None:
        """Stop after the current step (a refinement in progress finishes first), and end the worker."""
        self._box.close()
        if self._thread is not None:
            self._thread.join(timeout_s)
        if self._worker is not None:
            try:
                self._pipe.send(("stop",))
                self._worker.wait(timeout_s)
            except (OSError, subprocess.TimeoutExpired):
                self._worker.kill()
                self._worker.wait()
            self._pipe.close()
            self._worker = None

    def warm_up(self, distance_m: float = 2.0) -> None:
        """Start the worker and compile the refinement now, before the loop starts, so that the first
        drift does not wait for it: one refinement of frames the model itself predicts for a wall
        ``distance_m`` ahead (the compiled programs depend on the image sizes only)."""
        self._start_worker()
        self._ask(("warm_up", float(distance_m), self._window.size))

    # --- the refiner's thread --------------------------------------------------------------------------

    def _start_worker(self) -> None:
        """Start the worker: a fresh interpreter (as ``multiprocessing``'s spawn, but without
        re-running the caller's main script) on this one's module path, connected by a socket pair."""
        if self._worker is not None:
            return
        ours, theirs = socket.socketpair()
        for end in (ours, theirs):  # blocking whatever socket.setdefaulttimeout says (rospy sets one)
            end.setblocking(True)
        code = "import json, sys; sys.path[:0] = json.loads(sys.argv[1]); import runtime.refine as r; r._serve(int(sys.argv[2]))"
        self._worker = subprocess.Popen([sys.executable, "-c", code, json.dumps(sys.path), str(theirs.fileno())],
                                        pass_fds=[theirs.fileno()])  # fmt: skip
        theirs.close()
        self._pipe = Connection(ours.detach())
        self._pipe.send(self._settings)

    def _ask(self, request):
        """Send the worker a request and wait for its answer; a worker's error is raised here."""
        self._pipe.send(request)
        status, answer = self._pipe.recv()
        if status == "error":
            raise RuntimeError(f"the refinement worker failed: {answer}")
        return answer

    def _event(self, event: RefineEvent, line: str) -> None:
        with self._lock:
            self.events.append(event)
        self.log(f"refine: {line}")

    def _run(self) -> None:
        while True:
            try:
                item = self._box.take(0.05)
            except MailboxClosed:
                return
            if item is None:
                continue
            index, depth, colour, shown = item
            if not self._window.add(index, depth, colour, shown) or not self._window.full:
                continue
            if time.perf_counter() - self._last_check < self.check_every_s:
                continue
            self._last_check = time.perf_counter()
            try:
                outcome = self._ask(("step", index, list(self._window.frames)))
            except (RuntimeError, EOFError, OSError) as error:
                self.log(f"refine: stopped: {error or 'the refinement worker ended'}")
                return
            self._apply(index, outcome)

    def _apply(self, index: int, outcome) -> None:
        """Act on what the worker found for the window ending at frame ``index``."""
        kind, values, line, refined = outcome
        if kind is None:
            return
        if kind == "skipped":
            self.log(f"refine: frame {index}: skipped: {line}")
            return
        if kind == "swap":
            self.warper.set_calibration(refined)
            self.calibration = refined
        self._event(
            RefineEvent(kind, index, self._latest, time.perf_counter(), *values), f"frame {index}: {line}"
        )


def _serve(fd: int) -> None:
    """The worker process: reads its settings from the socket ``fd``, then answers
    :class:`LiveRefiner`'s requests with a :class:`_Refinement` until it is told to stop or the socket
    closes (the loop's process ended)."""
    _lower_priority()  # before JAX starts its threads: they inherit it
    pipe = Connection(fd)
    try:
        refinement = _Refinement(*pipe.recv())
    except (EOFError, OSError):
        return
    while True:
        try:
            request = pipe.recv()
        except (EOFError, OSError):
            return
        if request[0] == "stop":
            return
        try:
            if request[0] == "warm_up":
                answer = refinement.warm_up(*request[1:])
            else:
                answer = refinement.step(*request[1:])
            pipe.send(("ok", answer))
        except Exception as error:  # noqa: BLE001 — the loop's side logs it and stops refining
            pipe.send(("error", f"{type(error).__name__}: {error}"))


class _Refinement:
    """The worker's state: the calibration it holds true, its drift baseline, and the compiled
    prediction."""

    def __init__(self, calibration, options, drift_ratio: float, seed: int):
        import jax

        jax.config.update("jax_enable_x64", True)
        self.calibration, self.options, self.drift_ratio = calibration, options, drift_ratio
        self.gamma = options.gamma
        self._rng = np.random.default_rng(seed)
        self._baseline: float | None = None
        self._drift_frame: int | None = None
        self._evaluate = None

    def warm_up(self, distance_m: float, window: int) -> None:
        """Compile the refinement on a window of ``window`` frames of a wall ``distance_m`` ahead."""
        import jax
        import jax.numpy as jnp

        from diffprocam.pipelines import RefineFrame
        from diffprocam.render import blurred_content, projector_light
        from diffprocam.sim import ordinary_content

        rig = self.calibration.rig
        w, h = rig.camera.size
        content = ordinary_content(rig.projector.size, window, seed=7)
        grid = np.stack(np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float)), axis=-1).reshape(
            -1, 2
        )
        light, _ = projector_light(jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), rig), self.gamma,
                                   jnp.asarray(grid), jnp.full(len(grid), distance_m),
                                   jnp.asarray(blurred_content(content, self.options.defocus_px)))  # fmt: skip
        camera = np.clip(np.round(20 + 150 * np.asarray(light)), 0, 255).astype(np.uint8).reshape(-1, h, w)
        depth = np.full((h, w), distance_m)
        frames = [RefineFrame(c, i, depth, "warm-up") for c, i in zip(content, camera, strict=True)]
        try:
            self._residual(self.calibration, self.gamma, frames, held_back=None)
            diffprocam_refine(self.calibration, frames, self.options)
        except ValueError:  # the wall is not in the projector's view: the first drift compiles instead
            pass

    def step(self, index: int, window):
        """Judge the window ``[(frame index, depth, grey camera image, projector image), …]`` ending at
        frame ``index``: ``(kind, (residual, before, seconds), line, refined calibration)``, where
        ``kind`` is an event's, ``"skipped"`` (``line`` says why) or ``None`` (nothing happened)."""
        from diffprocam.pipelines import RefineFrame

        frames = [RefineFrame(shown, camera, depth, f"frame {i}") for i, depth, camera, shown in window]
        try:
            residual = self._residual(self.calibration, self.gamma, frames, held_back=None)
            if self._baseline is None:
                self._baseline = residual
                return (
                    "baseline",
                    (residual,),
                    f"prediction residual {residual:.2f} grey levels (baseline)",
                    None,
                )
            if self._drift_frame is None:
                if residual <= self.drift_ratio * self._baseline:
                    return None, (), "", None
                self._drift_frame = index
                line = (f"prediction residual {residual:.2f} grey levels, {residual / self._baseline:.1f}x the "
                        "baseline: the projector moved")  # fmt: skip
                return "drift", (residual,), line, None
            if window[0][0] <= self._drift_frame:
                return None, (), "", None  # wait for a window taken wholly after the drift
            return self._refine(frames)
        except ValueError as error:  # a window the model cannot use (no lit pixel, flat content)
            return "skipped", (), str(error), None

    def _refine(self, frames):
        import dataclasses as dc

        from diffprocam.pipelines import RefineFrame

        start = time.perf_counter()
        h, w = frames[0].depth.shape
        v, u = np.mgrid[0:h, 0:w]
        fitted = ((u // _BLOCK + v // _BLOCK) % 2) == 0
        fit_frames = [
            RefineFrame(f.projector, f.camera, np.where(fitted, f.depth, 0.0), f.name) for f in frames
        ]
        options = dc.replace(self.options, gamma=self.gamma)
        refined = diffprocam_refine(self.calibration, fit_frames, options)
        gamma = refined.extra["photometric_refinement"]["gamma"]
        before = self._residual(self.calibration, self.gamma, frames, held_back=~fitted)
        after = self._residual(refined, gamma, frames, held_back=~fitted)
        seconds = time.perf_counter() - start
        if after >= before:
            line = (f"kept the calibration: the refined one predicts held-back pixels worse ({after:.2f} vs "
                    f"{before:.2f} grey levels)")  # fmt: skip
            return "rejected", (after, before, seconds), line, None
        self.calibration, self.gamma = refined, gamma
        self._baseline, self._drift_frame = self._residual(refined, gamma, frames, None), None
        line = (f"swapped in the refined calibration: held-back residual {before:.2f} -> {after:.2f} grey levels "
                f"(refined in {seconds:.1f} s)")  # fmt: skip
        return "swap", (after, before, seconds), line, refined

    def _residual(self, calibration, gamma, frames, held_back) -> float:
        """RMS prediction residual (grey levels per frame) of ``calibration`` on the window: each pixel's
        albedo and room light eliminated, over up to ``_EVAL_PIXELS`` lit pixels with depth (of
        ``held_back`` only, if given)."""
        import jax
        import jax.numpy as jnp

        from diffprocam.fit import eliminate_affine
        from diffprocam.pipelines import static_depth
        from diffprocam.render import blurred_content, projector_light, projector_visibility

        jax.config.update("jax_enable_x64", True)
        rig = calibration.rig if hasattr(calibration, "rig") else calibration
        depth = static_depth(frames)
        lit = projector_visibility(rig, depth.astype(np.float32))
        if held_back is not None:
            lit &= held_back
        vs, us = np.nonzero(lit)
        if len(us) == 0:
            raise ValueError("no lit camera pixel with depth")
        pick = self._rng.choice(len(us), min(_EVAL_PIXELS, len(us)), replace=False)
        n = len(pick)
        weight = np.zeros(_EVAL_PIXELS)
        weight[:n] = 1.0

        def pad(a, fill):
            return np.pad(a, [(0, _EVAL_PIXELS - n)] + [(0, 0)] * (a.ndim - 1), constant_values=fill)

        uv = pad(np.stack([us[pick], vs[pick]], axis=-1).astype(np.float64), 0.0)
        # float64 whatever the frames hold (the warm-up's are uint8, the loop's float): one compiled program
        camera = np.stack([f.camera for f in frames])[:, vs[pick], us[pick]].T.astype(np.float64)
        content = jnp.asarray(
            blurred_content(np.stack([f.projector for f in frames]), self.options.defocus_px)
        )
        if self._evaluate is None:

            @jax.jit
            def evaluate(rig, gamma, uv, depth, observed, weight, content):
                light, _ = projector_light(rig, gamma, uv, depth, content)
                r = eliminate_affine(light.T, observed)
                return jnp.sqrt(jnp.sum(weight[:, None] * r**2) / (jnp.sum(weight) * r.shape[-1]))

            self._evaluate = evaluate
        rig64 = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), rig)
        return float(self._evaluate(rig64, jnp.float64(gamma), jnp.asarray(uv), jnp.asarray(pad(depth[vs[pick], us[pick]], 1.0)),
                                    jnp.asarray(pad(camera, 0.0)), jnp.asarray(weight), content))  # fmt: skip


def diffprocam_refine(calibration, frames, options):
    """:func:`diffprocam.refine`, imported on first use (the runtime's import stays light)."""
    import diffprocam

    return diffprocam.refine(calibration, frames, options=options)


class FeedbackSink:
    """A sink that also tells a closed-loop source what the projector shows (:meth:`show`), so that the
    source's next camera image is rendered under it."""

    def __init__(self, sink, source):
        self.sink, self.source = sink, source

    def write(self, image: np.ndarray) -> None:
        self.sink.write(image)
        self.source.show(image)

    def close(self) -> None:
        self.sink.close()


class CyclingContent:
    """Camera-space content that changes every ``period`` frames: a cycle of grey 1/f-noise images
    (:func:`diffprocam.sim.ordinary_content`) of the camera's size, as RGB — ordinary content with
    structure at every scale, which the refinement needs."""

    def __init__(self, camera_size, period: int = 6, count: int = 8, seed: int = 0):
        from diffprocam.sim import ordinary_content

        self.images = [
            np.repeat(i[..., None], 3, axis=-1) for i in ordinary_content(camera_size, count, seed)
        ]
        self.period, self._n = int(period), 0

    def __call__(self, frame: Frame) -> np.ndarray:
        image = self.images[(self._n // self.period) % len(self.images)]
        self._n += 1
        return image


def run(args, log) -> int:
    """``diffprocam live --refine``: the loop with a :class:`LiveRefiner`; with ``--source sim`` a closed
    loop whose projector is knocked at ``--bump-at`` (its calibration is the rig before the knock), with
    the mapping error against the true rig in the summary."""
    import diffprocam
    from diffprocam.render import Warper, projector_mapping_error, projector_visibility

    from . import open_sink, open_source
    from .loop import LiveLoop
    from .sources import PhotometricSimSource

    if args.source == "sim":
        source = PhotometricSimSource(scale=args.sim_scale, fps=args.fps or None, bump_at=args.bump_at,
                                      seed=args.seed)  # fmt: skip
        calibration = diffprocam.load(args.calib) if args.calib is not None else source.rig
    else:
        if args.calib is None:
            raise ValueError(f"--calib FILE is required for --source {args.source} with --refine")
        calibration = diffprocam.load(args.calib)
        source = open_source(args.source, fps=args.fps or None, depth_scale=args.depth_scale, seed=args.seed)
    try:
        warper = Warper(calibration, camera_size=source.camera_size)
        refiner = LiveRefiner(calibration, warper, log=log, seed=args.seed)
        log("live: compiling the refinement ...")
        refiner.warm_up()
        sink = open_sink(args.sink, warper.projector_size, fps=args.fps or 30.0, identify_s=args.identify)
        if isinstance(source, PhotometricSimSource):
            sink = FeedbackSink(sink, source)
        try:
            loop = LiveLoop(source, CyclingContent(source.camera_size, seed=args.seed), warper, sink, log=log,
                            log_every_s=args.log_every, observer=refiner.observe)  # fmt: skip
            refiner.start()
            try:
                result = loop.run(frames=args.frames)
            finally:
                refiner.stop()
        finally:
            sink.close()
    finally:
        source.close()
    summary = result.summary()
    summary["refine"] = [dataclasses.asdict(e) for e in refiner.events]
    if isinstance(source, PhotometricSimSource):
        truth = source.true_rig(source._index)
        lit = projector_visibility(truth, source.true_depth)
        error = projector_mapping_error(refiner.calibration, truth, source.true_depth, lit)
        summary["mapping_error_px"] = {
            "mean": float(np.nanmean(error)),
            "p95": float(np.nanpercentile(error, 95)),
        }
    if args.json:
        print(json.dumps(summary))
    return 0
