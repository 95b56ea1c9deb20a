"""Touch detection rate against the angle between camera and surface: the paper's Fig. 6, in simulation.

Run: ``.venv/bin/python -m experiments.touch_angle_detection [--quick] [--out experiments]``. Writes
``touch_angle_detection.md`` and ``touch_angle_detection.png`` to the output folder.

The paper (Claassen et al. 2014, §4, Fig. 6) projects an interface of six sections onto a plane and
counts, over n = 1080 inputs given by hand, how often the selected section is detected, against the
angle between the projection system and the plane: the rate "drops significantly if the projection
angle becomes too steep and exceeds 50 degrees", partly because "the movement of the hands over the
desired interface area before actually touching it" selects other sections, more so when the space above
one section occludes others in an oblique view.

Here the same trial runs in the hand simulator: the Kinect-v2-like camera (512×424) 1 m from a table
along its normal, its optical axis at 10–60° to the normal (the colour image is registered to the depth
pixels, as the RGB-D camera delivers it); a 30 × 18 cm interface of six sections around the axis's hit;
each input a hand moving in from the user's side or from the last section at 7 cm, hovering 15–40 mm
above a random point of the target section, tapping it at an approach angle of 20–70° and lifting. An
input succeeds when the section pressed during it is the target and no other section is pressed.

- **MOG2 + colour** (the paper's route, :class:`~diffprocam.perceive.ColourTouchDetector`): Zivkovic's
  background subtraction and a skin-colour filter; a section is pressed when 5 % of it is foreground skin.
- **Depth** (ours, :class:`~diffprocam.perceive.TouchDetector`): fingertips in contact, their contact
  points' sections (:class:`~diffprocam.perceive.SectionEvents`).
"""

import argparse
import os
import pathlib
import re
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from diffprocam.perceive import ColourTouchDetector, SectionEvents, TouchDetector, UiLayout  # noqa: E402
from diffprocam.pipelines import simulate_touch  # noqa: E402
from diffprocam.sim import simulate_touch_sequence  # noqa: E402

ANGLES = (10, 20, 30, 40, 50, 60)
UI_SIZE = (0.30, 0.18)
# The paper's Fig. 6 as its text states it (the stored text of the paper holds the figure's caption and
# description, not its values): a very high rate, roughly constant up to 30°, that drops significantly
# beyond 50°.
PAPER_FLAT_DEG, PAPER_STEEP_DEG = 30, 50


def _trials(sequence) -> list[tuple[int, int]]:
    """``(first, end)`` frames of each input: from the first frame after one tap's lift to the next's."""
    bounds, start, touched = [], sequence.empty_frames, False
    for k in range(sequence.empty_frames, len(sequence)):
        state = sequence.truth[k][0].state
        if touched and state == "away":
            bounds.append((start, k))
            start, touched = k, False
        touched |= state == "touch"
    bounds.append((start, len(sequence)))
    return bounds


def run_angle(angle: float, n: int, seed: int, renderer=None):
    """Success rates ``(depth, mog2)`` and the renderer, for ``n`` inputs at ``angle`` degrees."""
    rng = np.random.default_rng(seed)
    session = simulate_touch(seed=seed, n_points=1, tilt_deg=angle, renderer=renderer)
    surface, camera = session.surface, session.camera
    w, h = UI_SIZE
    corners = surface.to_camera(
        np.array([[-w / 2, -h / 2, 0], [w / 2, -h / 2, 0], [w / 2, h / 2, 0], [-w / 2, h / 2, 0]])
    )
    layout = UiLayout.from_corners(corners).with_grid(3, 2)
    targets = rng.integers(0, 6, n)
    centres = []
    for t in targets:
        x0, y0, x1, y1 = layout.sections[t].rect
        c = np.array([(x0 + x1) / 2, (y0 + y1) / 2]) + rng.uniform(-0.25, 0.25, 2) * [x1 - x0, y1 - y0]
        centres.append(c - np.array([w / 2, h / 2]))  # UI → surface coordinates (same axes)
    sequence = simulate_touch_sequence(surface, hands=1, seed=seed, points=np.array(centres))
    depth_detector = TouchDetector(camera)
    events = SectionEvents(layout)
    colour_detector = ColourTouchDetector(layout.outlines_image(camera), camera.size[::-1])
    depth_presses, colour_presses = [], []
    previous = set()
    frame_rng = np.random.default_rng(seed + 1)
    for hands in sequence.poses:
        depth, colour = session.renderer.render(hands, frame_rng, colour=True)
        touch = depth_detector.update(depth)
        found = events.update({t.id: layout.to_ui(t.point) for t in touch.touches})
        depth_presses.append([e["section"] for e in found if e["event"] == "press"])
        pressed = colour_detector.update(colour)
        colour_presses.append(sorted(pressed - previous))
        previous = pressed
    trials = _trials(sequence)
    if len(trials) != n:
        raise RuntimeError(f"expected {n} inputs, the script has {len(trials)}")
    rates = []
    for presses in (depth_presses, colour_presses):
        ok = 0
        for (a, b), target in zip(trials, targets, strict=True):
            sections = [s for k in range(a, b) for s in presses[k]]
            ok += bool(sections) and set(sections) == {layout.sections[target].name}
        rates.append(ok / n)
    return rates, session.renderer


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="n = 180 inputs (30 per angle) instead of 1080")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).parent)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    per_angle = 30 if args.quick else 1080 // len(ANGLES)
    started = time.perf_counter()
    renderer, rows = None, []
    for i, angle in enumerate(ANGLES):
        (depth_rate, colour_rate), renderer = run_angle(angle, per_angle, args.seed + i, renderer)
        rows.append((angle, depth_rate, colour_rate))
        print(
            f"{angle:3d} deg: depth {100 * depth_rate:5.1f} %, MOG2 + colour {100 * colour_rate:5.1f} %",
            flush=True,
        )
    write_report(rows, per_angle, args.seed, time.perf_counter() - started, args.quick, args.out)


def write_report(rows, per_angle: int, seed: int, wall: float, quick: bool, out: pathlib.Path) -> None:
    """``touch_angle_detection.md`` and ``.png`` in ``out`` from ``rows`` of ``(angle, depth rate, colour
    rate)`` measured with ``per_angle`` inputs per angle in ``wall`` seconds."""
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    angles = [r[0] for r in rows]
    ax.plot(angles, [100 * r[1] for r in rows], "o-", label="depth (ours)")
    ax.plot(angles, [100 * r[2] for r in rows], "s--", label="MOG2 + colour (the paper's route)")
    ax.set_xlabel("angle between camera axis and surface normal (deg)")
    ax.set_ylabel("successful input detection (%)")
    ax.axvspan(min(ANGLES) - 5, PAPER_FLAT_DEG, color="tab:green", alpha=0.08,
               label="the paper: very high, about constant")  # fmt: skip
    ax.axvspan(PAPER_STEEP_DEG, max(ANGLES) + 5, color="tab:red", alpha=0.08,
               label="the paper: drops significantly")  # fmt: skip
    ax.set_xlim(min(ANGLES) - 5, max(ANGLES) + 5)
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(f"n = {per_angle * len(ANGLES)} simulated inputs ({per_angle} per angle)")
    fig.tight_layout()
    fig.savefig(out / "touch_angle_detection.png", dpi=120)
    steep = [r for r in rows if r[1] < 0.95]
    flat = [r for r in rows if r[1] >= 0.95]
    lowest_flat = min((r[1] for r in flat), default=None)
    depth_summary = (
        (f"{100 * lowest_flat:.0f} %" if lowest_flat == 1.0 else f"{100 * lowest_flat:.0f} % or more")
        + f" up to {max(r[0] for r in flat)}°"
        if flat
        else "below 95 %"
    ) + ("".join(f", {100 * r[1]:.0f} % at {r[0]}°" for r in steep))
    colour_flat = [r[2] for r in rows if r[0] <= PAPER_FLAT_DEG]
    colour_steep = [r[2] for r in rows if r[0] > PAPER_STEEP_DEG]
    colour_middle = [r[2] for r in rows if PAPER_FLAT_DEG < r[0] <= PAPER_STEEP_DEG]
    drop = bool(colour_steep and colour_middle) and max(colour_steep) < min(colour_middle)
    colour_shape = (
        f"at most {100 * max(colour_flat):.0f} % up to {PAPER_FLAT_DEG}°, "
        f"{100 * min(colour_middle):.0f}–{100 * max(colour_middle):.0f} % up to {PAPER_STEEP_DEG}°"
        + (f" and {100 * max(colour_steep):.0f} % beyond" if colour_steep else "")
    )
    table = "\n".join(f"| {a} | {100 * d:.1f} | {100 * c:.1f} |" for a, d, c in rows)
    # The docstring's description of the trial and the two routes, as markdown.
    doc = __doc__.split("\n\n", 2)[2].strip()
    doc = re.sub(r":class:`~?([\w.]+)`", lambda m: f"`{m.group(1)}`", doc)
    (out / "touch_angle_detection.md").write_text(
        f"""# Touch detection rate against the camera–surface angle (the paper's Fig. 6)

Reproduce: `.venv/bin/python -m experiments.touch_angle_detection{" --quick" if quick else ""}`
(n = {per_angle * len(ANGLES)}: {per_angle} inputs per angle, seed {seed}; {wall:.0f} s on two CPU cores
shared with other jobs).

{doc}

| angle (deg) | depth, ours (%) | MOG2 + colour, the paper's route (%) |
|---|---|---|
{table}

![detection rate against angle](touch_angle_detection.png)

**Against the paper.** The paper states Fig. 6's shape in its text, not its values (the stored text of
the paper holds the figure's caption, not the plot): "the very high rate of successful detections
remains relatively constant up to an angle of 30 degrees", and it "drops significantly if the projection
angle becomes too steep and exceeds 50 degrees". The plot shades those two ranges. Here the paper's
route detects {colour_shape}: {"it drops beyond 50° as the paper's does" if drop else "no drop beyond 50° like the paper's"},
but it is not "very high" at flat angles. The colour route presses whatever section the hand covers in
the image, and in these trials the hand crosses other sections on its way to the target and hovers
above the target before it taps; the paper names this effect ("the movement of the hands over the desired
interface area before actually touching it") as a source of its errors. It does not describe how its
users moved their hands, so the simulated hands may cross other sections more often than the paper's.

The depth detector presses a section only when a fingertip is in contact with it: {depth_summary}. At
steep angles the fingertip can be hidden behind its own finger and hand or seen at grazing incidence,
and the surface is twice as far away at 60° as along its normal (1 m / cos 60°), with three times the
depth noise (the camera model's σ(z) is 1.9 mm at 1 m and 6.1 mm at 2 m).
"""
    )


if __name__ == "__main__":
    main()
