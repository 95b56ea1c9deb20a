"""Salient objects found, matched and spotlit on simulated table-top scenes (Shen et al. 2013, Figs. 3, 5, 6).

Run: ``.venv/bin/python -m experiments.spotlight_saliency [--scenes 12] [--quick] [--out experiments]``.
Writes ``spotlight_saliency.md`` and four PNGs next to it; ``tests/test_spotlight.py`` asserts the same
numbers on the first three scenes.

Each scene (:func:`diffprocam.sim.stereo_object_scene`, 320×240 cameras, 320×200 projector) has 3–6
coloured objects on a wood-textured table, one right behind another, one seen by one camera only. The
projector shows Gray stripes (disparity, background removed), both cameras compute Itti–Koch saliency
with the disparity channel, regions are grown from the saliency peaks, matched by area, Hu moments and
the epipolar line, and every candidate pair is checked with a projected spot (the verified loop); the
geometric matching alone (what ``diffprocam spotlight`` does with two still images) is scored too, and so
is the segmentation overlay (the left camera's masks pushed into the projector through the stripe
decoding). The truth is the simulator's object masks in both cameras and the projector.
"""

import argparse
import datetime
import os
import pathlib
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from diffprocam.models import fundamental_from_trifocal  # noqa: E402
from diffprocam.perceive import (  # noqa: E402
    ellipse_pattern,
    itti_koch_saliency,
    masks_to_projector,
    match_candidates,
    remove_background,
    salient_candidates,
    spotlight_salient_objects,
    stripe_disparity,
)
from diffprocam.pipelines import (  # noqa: E402
    SpotlightScore,
    score_overlay,
    score_spotlights,
    spotlight_simulated_scene,
    stereo_scene_trifocal,
)
from diffprocam.sim import stereo_object_scene  # noqa: E402
from diffprocam.structured_light import gray_code_patterns  # noqa: E402

COLOURS = [(255, 255, 255), (0, 255, 255), (255, 0, 255), (255, 255, 0), (0, 160, 255), (160, 255, 0)]


def _bgr(rgb):
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)


def _grey(image):
    return cv2.cvtColor((np.clip(image, 0, 1) * 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)


def _outline(canvas, candidate, colour, thickness=1):
    cv2.drawContours(canvas, [candidate.contour.astype(np.int32).reshape(-1, 1, 2)], -1, colour, thickness)


def matching_figure(scene, seed: int) -> np.ndarray:
    """Fig. 5: per camera (rows), (a) image, (b) saliency, (c) candidates, (d) the first left candidate and
    its right candidates after the area/Hu/epipolar pre-filter, (e) the verified matches."""
    rig = scene.rig
    patterns, manifest = gray_code_patterns(rig.projector.width, rig.projector.height)
    disparity = stripe_disparity(*scene.gray_stripes(patterns, seed=seed), manifest)
    images = scene.capture(seed=seed)
    T = stereo_scene_trifocal(scene)
    maps, candidates = [], []
    for k, image in enumerate(images):
        m = itti_koch_saliency(image, remove_background(disparity[k].disparity))
        maps.append(m.saliency)
        candidates.append(salient_candidates(image, m.saliency, disparity[k].disparity))
    F21 = np.asarray(fundamental_from_trifocal(T)[0])
    options = match_candidates(candidates[0], candidates[1], F21)
    objects, _, _ = spotlight_simulated_scene(scene, T, seed=seed)
    rows = []
    for k in range(2):
        a = _bgr(images[k])
        b = _grey(maps[k])
        c = _bgr(images[k]) // 2
        for j, cand in enumerate(candidates[k]):
            _outline(c, cand, COLOURS[j % len(COLOURS)])
        d = _bgr(images[k]) // 2
        if candidates[0]:
            if k == 0:
                _outline(d, candidates[0][0], (0, 255, 0), 2)
                line = F21 @ np.r_[candidates[0][0].centroid, 1.0]
            else:
                for j in options[0]:
                    _outline(d, candidates[1][j], (0, 255, 0), 2)
        e = _bgr(images[k]) // 2
        for j, o in enumerate(objects):
            cand = o.left if k == 0 else o.right
            _outline(e, cand, COLOURS[j % len(COLOURS)], 2)
            u, v = np.round(cand.centroid).astype(int)
            cv2.putText(e, str(j), (u - 4, v + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1)
        if candidates[0] and k == 1:  # the first left centroid's epipolar line in the right image
            w = d.shape[1]
            p0, p1 = (0, -line[2] / line[1]), (w, -(line[2] + line[0] * w) / line[1])
            cv2.line(d, tuple(int(round(x)) for x in p0), tuple(int(round(x)) for x in p1), (0, 0, 255), 1)
        rows.append(np.concatenate([a, b, c, d, e], axis=1))
    return np.concatenate(rows, axis=0)


def _range(values) -> str:
    return f"{np.min(values):.2f}–{np.max(values):.2f}" if len(values) else "–"


def feedback_figure(scene, objects, seed: int) -> np.ndarray:
    """Fig. 6: the left image and its thresholded saliency, then the left and right cameras under each
    matched object's feedback ellipse."""
    size = (scene.rig.projector.width, scene.rig.projector.height)
    patterns, manifest = gray_code_patterns(*size)
    decoding = stripe_disparity(*scene.gray_stripes(patterns, seed=seed), manifest)[0]
    image = scene.capture(seed=seed)[0]
    saliency = itti_koch_saliency(image, remove_background(decoding.disparity)).saliency
    tiles = [np.concatenate([_bgr(image), _grey((saliency > 0.5 * saliency.max()).astype(float))], axis=1)]
    for o in objects:
        left, right = scene.capture(ellipse_pattern(size, o.ellipse), seed=seed)
        pair = np.concatenate([_bgr(left), _bgr(right)], axis=1)
        _outline(pair, o.left, (0, 255, 0))
        tiles.append(pair)
    return np.concatenate(tiles, axis=0)


def overlay_figure(scene, seed: int) -> np.ndarray:
    """The segmentation overlay in the projector: truth, the pushed masks, and what the left camera sees."""
    size = (scene.rig.projector.width, scene.rig.projector.height)
    patterns, manifest = gray_code_patterns(*size)
    decoding = stripe_disparity(*scene.gray_stripes(patterns, seed=seed), manifest)[0]
    image = scene.capture(seed=seed)[0]
    masks = [c.mask for c in left_candidates(scene, image, decoding)]
    labels = masks_to_projector(masks, decoding.projector_uv, size)
    left_ids = scene.masks[0]
    # Colour each overlay label by the object its camera mask is on, so that the two panels compare.
    palette = np.array(
        [(60, 60, 60)] + [COLOURS[k % len(COLOURS)] for k in range(len(scene.objects))], np.uint8
    )
    objects_of = [int(np.bincount(left_ids[m] + 1).argmax()) for m in masks]
    truth = palette[scene.projector_ids + 1]
    pushed = np.where(labels[..., None] > 0, palette[np.array([0, *objects_of])[labels]], palette[0])
    lit = scene.capture(np.where(labels[..., None] > 0, 1.0, 0.0) * np.ones(3), seed=seed, room_light=0.2)[0]
    lit = cv2.resize(_bgr(lit), (size[0], int(round(lit.shape[0] * size[0] / lit.shape[1]))))
    height = max(size[1], lit.shape[0])
    pad = [np.pad(t, ((0, height - t.shape[0]), (0, 4), (0, 0))) for t in (truth, pushed, lit)]
    return np.concatenate(pad, axis=1)


def disparity_figure(scene, seed: int) -> np.ndarray:
    """Fig. 3: the left image, its stripe disparity, the disparity after background removal, the saliency
    without and with the disparity channel."""
    rig = scene.rig
    patterns, manifest = gray_code_patterns(rig.projector.width, rig.projector.height)
    left = stripe_disparity(*scene.gray_stripes(patterns, seed=seed), manifest)[0]
    image = scene.capture(seed=seed)[0]
    d = left.disparity
    lo, hi = np.nanpercentile(d, 1), np.nanpercentile(d, 99)
    foreground = remove_background(d)
    tiles = [
        _bgr(image),
        _grey(np.nan_to_num((d - lo) / max(hi - lo, 1e-6))),
        _grey(foreground / max(foreground.max(), 1e-6)),
        _grey(itti_koch_saliency(image).saliency),
        _grey(itti_koch_saliency(image, foreground).saliency),
    ]
    return np.concatenate(tiles, axis=1)


def run(n_scenes: int) -> dict:
    rows, overlays = [], []
    verified, geometric = SpotlightScore(0, 0, 0, 0), SpotlightScore(0, 0, 0, 0)
    started = time.perf_counter()
    for seed in range(n_scenes):
        scene = stereo_object_scene(seed)
        objects, score, shown = spotlight_simulated_scene(scene, seed=seed)
        rig = scene.rig
        patterns, manifest = gray_code_patterns(rig.projector.width, rig.projector.height)
        disparity = stripe_disparity(*scene.gray_stripes(patterns, seed=seed), manifest)
        left, right = scene.capture(seed=seed)
        size = (rig.projector.width, rig.projector.height)
        plain = spotlight_salient_objects(left, right, stereo_scene_trifocal(scene), size, disparity)
        plain_score = score_spotlights(scene, plain)
        verified, geometric = verified + score, geometric + plain_score
        one_camera = int(np.sum(scene.visibility.sum(axis=1) == 1))
        masks = [c.mask for c in left_candidates(scene, left, disparity[0])]
        overlay = score_overlay(scene, masks, disparity[0].projector_uv)
        overlays.append(overlay)
        rows.append((seed, len(scene.objects), score.both, one_camera, score, shown, plain_score, overlay))
    return {
        "rows": rows,
        "verified": verified,
        "geometric": geometric,
        "overlay": np.concatenate(overlays),
        "seconds": time.perf_counter() - started,
    }


def left_candidates(scene, image, decoding):
    """The left camera's salient regions (the depth + colour segmenter over the saliency with disparity)."""
    saliency = itti_koch_saliency(image, remove_background(decoding.disparity)).saliency
    return salient_candidates(image, saliency, decoding.disparity)


def report(result: dict, n_scenes: int) -> str:
    v, g = result["verified"], result["geometric"]
    o = result["overlay"]
    lit = o[o[:, 3] > 0]
    lines = [
        "# Salient objects spotlit through the trifocal tensor (simulated table-top scenes)",
        "",
        f"Generated by `python -m experiments.spotlight_saliency --scenes {n_scenes}` on "
        f"{datetime.date.today().isoformat()} ({result['seconds']:.0f} s on one CPU core). Shen et al. 2013, "
        "§IV-A–C: Gray-stripe disparity with its background removed, Itti–Koch saliency with the disparity "
        "channel and information weights, regions grown from the saliency peaks, matching by area, Hu "
        "moments and the epipolar line of the calibration, transfer into the projector by point–line–point "
        "(eq. 6), and every pair verified with a projected spot in both cameras, then lit with its feedback "
        "ellipse. The cameras are 320×240, the projector 320×200; the tensor is the rig's true one (the "
        "calibration's accuracy is studied in `trifocal_rig_sim.md`).",
        "",
        "A spotlight is *correct* when its left point lies on the object in the left image, its right point "
        "on it in the right image and its projector point on it in the projector image (the simulator's "
        "masks); *bad* when it lands on no object, on an object only one camera sees, or on an object "
        "already spotlit.",
        "",
        "| scene | objects | in both views | one camera only | spotlit (verified) | bad | projector images | "
        "spotlit (geometry only) | bad | overlay masks | overlay precision | overlay recall |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for seed, n, both, one, score, shown, plain, overlay in result["rows"]:
        projected = overlay[overlay[:, 3] > 0]
        lines.append(
            f"| {seed} | {n} | {both} | {one} | {score.spotlit} | {score.bad} | {shown} | {plain.spotlit} | "
            f"{plain.bad} | {len(overlay)} | {_range(projected[:, 1])} | {_range(projected[:, 2])} |"
        )
    lines += [
        "",
        f"**Verified loop:** {v.spotlit} of {v.both} objects seen by both cameras spotlit "
        f"({100 * v.recall:.1f} %), {v.bad} of {v.reported} spotlights bad ({100 * v.bad_fraction:.1f} %). "
        "Target: ≥ 90 % and ≤ 10 %.",
        "",
        f"**Geometry only** (two still images, no projector to check with; mutual best matches): "
        f"{g.spotlit} of {g.both} ({100 * g.recall:.1f} %), {g.bad} of {g.reported} bad "
        f"({100 * g.bad_fraction:.1f} %). The spot verification is what keeps one-camera objects and "
        "occlusion neighbours out.",
        "",
        f"**Segmentation overlay** (the left camera's depth + colour masks pushed into the projector through "
        f"the stripe decoding, `perceive.masks_to_projector`): {len(o)} masks, "
        f"{int(np.sum(o[:, 0] >= 0))} of them on one object each; of the {len(lit)} on an object the projector "
        f"lights, the overlay's pixels land on their own object with precision {np.min(lit[:, 1]):.3f} at "
        f"worst (median {np.median(lit[:, 1]):.3f}), and light {100 * np.mean(lit[:, 2]):.0f} % of the "
        f"object's projector mask on average ({100 * np.min(lit[:, 2]):.0f} % at worst: a camera mask covers "
        "only what that camera sees of the object, and the segmenter's region can stop short of its "
        "outline). Masks on objects outside the projection have nothing to light. Precision: the fraction of a mask's projector "
        "pixels on its object in the simulator's projector mask; recall: the fraction of that mask lit.",
        "",
        "![disparity and saliency](spotlight_saliency_disparity.png)",
        "",
        "*Fig. 3 of the paper, scene 0, left camera: the image, the stripe disparity, the disparity after "
        "background removal (the table's plane and its histogram peak), the saliency without and with the "
        "disparity channel.*",
        "",
        "![matching](spotlight_saliency_matching.png)",
        "",
        "*Fig. 5, scene 0: left camera (top) and right camera (bottom): (a) image, (b) saliency, (c) candidate "
        "regions, (d) the most salient left region (green) and the right regions left by the area, Hu and "
        "epipolar pre-filter (its epipolar line in red), (e) the verified matches, numbered in saliency "
        "order.*",
        "",
        "![feedback](spotlight_saliency_feedback.png)",
        "",
        "*Fig. 6, scene 0: first row, the left camera's image and its thresholded saliency map (above half "
        "its maximum); then both cameras under each matched object's feedback ellipse (one row per object, "
        "in saliency order; the object's left region outlined in green).*",
        "",
        "![overlay](spotlight_saliency_overlay.png)",
        "",
        "*Segmentation overlay, scene 0, projector image: the simulator's object masks (left), the left "
        "camera's masks pushed into the projector (middle), and the left camera under that overlay "
        "(right).*",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=12, help="simulated scenes (default 12)")
    parser.add_argument("--quick", action="store_true", help="three scenes")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parent)
    args = parser.parse_args(argv)
    n = 3 if args.quick else args.scenes
    args.out.mkdir(parents=True, exist_ok=True)
    result = run(n)
    scene = stereo_object_scene(0)
    objects, _, _ = spotlight_simulated_scene(scene, seed=0)
    cv2.imwrite(str(args.out / "spotlight_saliency_disparity.png"), disparity_figure(scene, 0))
    cv2.imwrite(str(args.out / "spotlight_saliency_matching.png"), matching_figure(scene, 0))
    cv2.imwrite(str(args.out / "spotlight_saliency_feedback.png"), feedback_figure(scene, objects, 0))
    cv2.imwrite(str(args.out / "spotlight_saliency_overlay.png"), overlay_figure(scene, 0))
    (args.out / "spotlight_saliency.md").write_text(report(result, n))
    v = result["verified"]
    print(f"spotlit {v.spotlit}/{v.both} ({100 * v.recall:.1f} %), bad {v.bad}/{v.reported}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
