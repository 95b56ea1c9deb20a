"""Keeping the live loop's calibration true: photometric refinement in the background (``live --refine``).

The loop already has what :func:`diffprocam.refine` needs: every frame's colour and depth, and the
projector image that was on while it was exposed. :class:`LiveRefiner` watches them from its own thread:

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
mailbox (older ones are dropped while the refiner is busy). ``diffprocam live --refine`` runs it
(:func:`run`); with ``--source sim`` the source is a closed loop, :class:`~runtime.sources.PhotometricSimSource`,
whose projector is knocked at ``--bump-at``.
"""

import dataclasses
import json
import os
import threading
import time
from collections.abc import Callable

import numpy as np

from .frames import Frame
from .mailbox import Mailbox, MailboxClosed

_BLOCK = 16  # camera pixels: the checkerboard of fitted and held-back pixels
_EVAL_PIXELS = 4096  # pixels a drift check or a held-back comparison predicts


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
    """The last frames of distinct content of a static scene."""

    def __init__(self, size: int, min_change: float, max_depth_change: float = 0.02):
        self.size, self.min_change, self.max_depth_change = size, min_change, max_depth_change
        self.frames: list = []

    def add(self, index: int, depth: np.ndarray, camera: np.ndarray, shown: np.ndarray) -> bool:
        """Add a frame; whether the window changed."""
        if self.frames:
            last = self.frames[-1]
            if np.mean(np.abs(shown.astype(np.float32) - last[3])) < self.min_change:
                return False
            both = (depth > 0) & (last[1] > 0)
            moved = np.abs(depth - last[1]) > self.max_depth_change * np.where(both, depth, 1.0)
            if both.any() and np.mean(moved[both]) > 0.05:
                self.frames.clear()  # the scene moved: start again
        self.frames.append((index, depth, camera, shown.astype(np.float32)))
        del self.frames[: -self.size]
        return True

    @property
    def full(self) -> bool:
        return len(self.frames) == self.size


def _background_priority() -> None:
    """Give the calling thread the lowest scheduling priority but one (Linux applies nice per thread), so
    that on a machine with few cores the loop's threads win every contest for a core and the refinement
    takes the time they leave; where that is not possible, the thread keeps its priority."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 18)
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
        self.drift_ratio = float(drift_ratio)
        self.check_every_s = float(check_every_s)
        self._last_check = -np.inf
        self.options = options or PhotometricOptions(max_pixels=4096, max_steps=10)
        self.gamma = self.options.gamma
        self.events: list[RefineEvent] = []
        self._window = _Window(int(window), float(min_change))
        self._box = Mailbox()
        self._rng = np.random.default_rng(seed)
        self._baseline: float | None = None
        self._drift_frame: int | None = None
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._evaluate = None
        self._latest = -1  # the newest frame the loop has offered

    # --- the loop's side -------------------------------------------------------------------------------

    def observe(self, frame: Frame, shown: np.ndarray | None) -> None:
        """Offer a processed frame and the projector image that lit it (never blocks)."""
        self._latest = frame.index
        if shown is None or frame.colour is None:
            return
        self._box.put((frame.index, frame.depth, frame.colour, shown))

    def start(self) -> "LiveRefiner":
        self._thread = threading.Thread(target=self._run, name="live-refine", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 60.0) -> None:
        """Stop after the current step (a refinement in progress finishes first)."""
        self._box.close()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def warm_up(self, distance_m: float = 2.0) -> None:
        """Compile the refinement now, before the loop starts, so that the first drift does not wait for
        it: one refinement of frames the model itself predicts for a wall ``distance_m`` ahead (the
        compiled programs depend on the image sizes only)."""
        import jax
        import jax.numpy as jnp

        from diffprocam.pipelines import RefineFrame
        from diffprocam.render import blurred_content, projector_light
        from diffprocam.sim import ordinary_content

        jax.config.update("jax_enable_x64", True)
        rig = self.calibration.rig
        w, h = rig.camera.size
        content = ordinary_content(rig.projector.size, self._window.size, seed=7)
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

    # --- the refiner's thread --------------------------------------------------------------------------

    def _event(self, event: RefineEvent, line: str) -> None:
        with self._lock:
            self.events.append(event)
        self.log(f"refine: {line}")

    def _run(self) -> None:
        _background_priority()
        while True:
            try:
                item = self._box.take(0.05)
            except MailboxClosed:
                return
            if item is None:
                continue
            index, depth, colour, shown = item
            depth = np.where(np.isfinite(depth), depth, 0.0).astype(np.float64)
            if not self._window.add(index, depth, _grey(colour), shown) or not self._window.full:
                continue
            if time.perf_counter() - self._last_check < self.check_every_s:
                continue
            self._last_check = time.perf_counter()
            try:
                self._step(index)
            except ValueError as error:  # a window the model cannot use (no lit pixel, flat content)
                self.log(f"refine: frame {index}: skipped: {error}")

    def _frames(self):
        from diffprocam.pipelines import RefineFrame

        return [RefineFrame(np.round(shown).astype(np.uint8), camera, depth, f"frame {index}")
                for index, depth, camera, shown in self._window.frames]  # fmt: skip

    def _step(self, index: int) -> None:
        frames = self._frames()
        residual = self._residual(self.calibration, self.gamma, frames, held_back=None)
        if self._baseline is None:
            self._baseline = residual
            self._event(RefineEvent("baseline", index, self._latest, time.perf_counter(), residual),
                        f"frame {index}: prediction residual {residual:.2f} grey levels (baseline)")  # fmt: skip
            return
        if self._drift_frame is None:
            if residual <= self.drift_ratio * self._baseline:
                return
            self._drift_frame = index
            self._event(RefineEvent("drift", index, self._latest, time.perf_counter(), residual),
                        f"frame {index}: prediction residual {residual:.2f} grey levels, "
                        f"{residual / self._baseline:.1f}x the baseline: the projector moved")  # fmt: skip
            return
        if self._window.frames[0][0] <= self._drift_frame:
            return  # wait for a window taken wholly after the drift
        self._refine(index, frames)

    def _refine(self, index: int, frames) -> None:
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
        if after < before:
            self.warper.set_calibration(refined)
            self.calibration, self.gamma = refined, gamma
            self._baseline, self._drift_frame = self._residual(refined, gamma, frames, None), None
            self._event(RefineEvent("swap", index, self._latest, time.perf_counter(), after, before, seconds),
                        f"frame {index}: swapped in the refined calibration: held-back residual {before:.2f} -> "
                        f"{after:.2f} grey levels (refined in {seconds:.1f} s)")  # fmt: skip
        else:
            self._event(RefineEvent("rejected", index, self._latest, time.perf_counter(), after, before, seconds),
                        f"frame {index}: kept the calibration: the refined one predicts held-back pixels "
                        f"worse ({after:.2f} vs {before:.2f} grey levels)")  # fmt: skip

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
