"""Salient objects spotlit through the trifocal tensor, on simulated table-top scenes (Shen et al. 2013).

The must-show numbers are asserted on three scenes of the simulator (3–6 objects, one occluding another,
one seen by one camera only): the simulator's ground-truth masks of both cameras and of the projector are
the independent reference.
"""

import json
import sys

import cv2
import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.perceive import (
    ModelSegmenter,
    SpotlightCycle,
    itti_koch_saliency,
    remove_background,
    salient_candidates,
    stripe_disparity,
)
from diffprocam.pipelines import (
    InvalidTrifocalError,
    SpotlightScore,
    check_trifocal,
    score_overlay,
    spotlight_simulated_scene,
    stereo_scene_cameras,
    stereo_scene_trifocal,
)
from diffprocam.sim import stereo_object_scene, trace_stereo_objects
from diffprocam.structured_light import gray_code_patterns

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def scenes():
    return [stereo_object_scene(seed) for seed in SEEDS]


@pytest.fixture(scope="module")
def runs(scenes):
    return [spotlight_simulated_scene(scene, seed=seed) for scene, seed in zip(scenes, SEEDS, strict=True)]


def test_scenes_have_what_the_issue_asks(scenes):
    for scene in scenes:
        assert 3 <= len(scene.objects) <= 6
        visibility = scene.visibility
        assert np.any(visibility.sum(axis=1) == 1), "an object seen by one camera only"
        left, right, projector = scene.masks
        assert left.shape == (240, 320) and projector.shape == (200, 320)
    # The second object stands right behind the first: traced alone it shows more of itself than in the
    # scene, where the first hides part of it (and yet the cameras still see part of it).
    hidden = []
    for scene in scenes:
        alone = trace_stereo_objects(scene.rig, scene.T_left_room, scene.objects[1:2])
        for k, (view, solo) in enumerate(zip(scene.views, alone.views, strict=True)):
            seen, unoccluded = np.sum(view.object_id == 1), np.sum(solo.object_id == 0)
            hidden.append((unoccluded - seen) / unoccluded if scene.visibility[1, k] else 0.0)
    assert max(hidden) > 0.15, hidden


def test_an_empty_table_gets_no_spotlight(files, capsys):
    """No objects: nothing on the wood-grained table is matched and lit, in the verified loop or from two
    still images (``diffprocam spotlight`` prints an empty list and succeeds)."""
    scene = stereo_object_scene(0, n_objects=0, one_camera_only=0)
    assert not np.any(scene.masks[0] >= 0) and scene.visibility.shape == (0, 2)
    objects, score, _ = spotlight_simulated_scene(scene, seed=0)
    assert objects == [] and score == SpotlightScore(0, 0, 0, 0)
    folder, _ = files
    for name, image in zip(("empty_L.png", "empty_R.png"), scene.capture(seed=3), strict=True):
        cv2.imwrite(str(folder / name), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    code, out, _ = _run(capsys, "--left", str(folder / "empty_L.png"), "--right", str(folder / "empty_R.png"),
                        "--calib", str(folder / "tri.json"), "--json")  # fmt: skip
    assert code == 0 and json.loads(out) == {"objects": []}


def test_must_show_spotlights(runs):
    total = SpotlightScore(0, 0, 0, 0)
    for _, score, _ in runs:
        total = total + score
    assert total.both >= 10
    assert total.recall >= 0.9, total
    assert total.bad_fraction <= 0.1, total


def test_a_fitted_tensor_spotlights_as_the_true_one(scenes, runs, tmp_path, capsys):
    """The calibration the loop builds on: a tensor fitted (``diffprocam fit trifocal``'s Gold Standard)
    to 40 point triplets of the rig with 0.3 px noise, cameras in its own projective frame, passes the
    check, spotlights scene 0 as well as the true tensor, within 1 px of the true tensor's projector
    points, and is accepted by the command."""
    from diffprocam import save
    from diffprocam.pipelines import fit_trifocal

    scene = scenes[0]
    rng = np.random.default_rng(0)
    X = np.asarray(scene.T_left_room.apply(rng.uniform([-0.25, -0.15, 0.4], [0.25, 0.0, 0.9], (40, 3))))
    triplets = []
    for P in stereo_scene_cameras(scene):
        x = np.c_[X, np.ones(len(X))] @ P.T
        triplets.append(x[:, :2] / x[:, 2:] + rng.normal(0.0, 0.3, (len(X), 2)))
    record = fit_trifocal(tuple(triplets))
    assert record.rms_px < 0.5
    objects, score, _ = spotlight_simulated_scene(scene, check_trifocal(record), seed=0)
    true_objects, true_score, _ = runs[0]
    assert score.spotlit >= true_score.spotlit and score.bad == 0
    assert len(objects) == len(true_objects)
    for o, t in zip(objects, true_objects, strict=True):
        assert np.linalg.norm(o.projector - t.projector) < 1.0
    save(record, tmp_path / "fitted.json")
    left, right = scene.capture(seed=5)
    for name, image in (("L.png", left), ("R.png", right)):
        cv2.imwrite(str(tmp_path / name), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    code, out, err = _run(capsys, "--left", str(tmp_path / "L.png"), "--right", str(tmp_path / "R.png"),
                          "--calib", str(tmp_path / "fitted.json"), "--json")  # fmt: skip
    assert code == 0 and json.loads(out)["objects"], err


def test_one_camera_objects_are_never_matched(scenes, runs):
    for scene, (objects, _, _) in zip(scenes, runs, strict=True):
        one_camera = set(np.flatnonzero(scene.visibility.sum(axis=1) == 1).tolist())
        left, right, _ = scene.masks
        for o in objects:
            u, v = np.round(o.left.centroid).astype(int)
            ur, vr = np.round(o.right.centroid).astype(int)
            assert left[v, u] not in one_camera and right[vr, ur] not in one_camera
            assert o.verified and o.ellipse is not None and min(o.coverage) >= 0.3


def test_spotlights_in_saliency_order(runs):
    for objects, _, _ in runs:
        saliency = [o.saliency for o in objects]
        assert saliency == sorted(saliency, reverse=True)


@pytest.fixture(scope="module")
def decodings(scenes):
    """Both cameras' stripe decodings of each scene (disparity and the camera → projector map)."""
    out = []
    for scene, seed in zip(scenes, SEEDS, strict=True):
        patterns, manifest = gray_code_patterns(scene.rig.projector.width, scene.rig.projector.height)
        out.append(stripe_disparity(*scene.gray_stripes(patterns, seed=seed), manifest))
    return out


def _overlay_scores(scene, masks, projector_uv) -> np.ndarray:
    """``(precision, recall)`` of the masks of objects the projector lights; every mask on one object."""
    scores = score_overlay(scene, masks, projector_uv)
    assert np.all(scores[:, 0] >= 0), "a mask on the table, or on two objects"
    return scores[scores[:, 3] > 0, 1:3]


def test_segmentation_overlay_lands_on_the_objects(scenes, decodings):
    """The depth + colour segmenter's masks, lit through the stripe decoding's camera → projector map,
    light their own object in the projector image and little else."""
    scores = []
    for scene, (left, _), seed in zip(scenes, decodings, SEEDS, strict=True):
        image = scene.capture(seed=seed)[0]
        saliency = itti_koch_saliency(image, remove_background(left.disparity)).saliency
        masks = [c.mask for c in salient_candidates(image, saliency, left.disparity)]
        scores.append(_overlay_scores(scene, masks, left.projector_uv))
    scores = np.concatenate(scores)
    assert len(scores) >= 10
    assert scores[:, 0].min() > 0.95, scores  # precision: the overlay's pixels on the right object
    assert scores[:, 1].min() > 0.5 and scores[:, 1].mean() > 0.7, scores  # recall of the object


def test_segmentation_model_plugs_in_through_dlpack(scenes, decodings):
    """A segmentation model returning torch masks ``(n, 1, H, W)`` (here the simulator's own left masks,
    a perfect model) feeds the same overlay: its masks arrive intact and land on their objects."""
    torch = pytest.importorskip("torch")
    scene, (left, _) = scenes[0], decodings[0]
    truth = [scene.masks[0] == i for i in np.flatnonzero(scene.visibility[:, 0])]

    def model(rgb):
        assert rgb.shape == (240, 320, 3)
        return torch.from_numpy(np.stack(truth).astype(np.float32))[:, None]

    image = scene.capture(seed=0)[0]
    regions = ModelSegmenter(model)(image, itti_koch_saliency(image).saliency)
    masks = [mask for mask, _ in regions]
    assert sorted(int(m.sum()) for m in masks) == sorted(int(t.sum()) for t in truth)
    scores = _overlay_scores(scene, masks, left.projector_uv)
    assert len(scores) >= 3
    assert scores[:, 0].min() > 0.98 and scores[:, 1].min() > 0.6, scores


def test_stripe_disparity_against_the_geometry(scenes):
    """Decoded disparity vs the truth: the left pixel's surface point projected into the right camera."""
    scene = scenes[0]
    rig = scene.rig
    patterns, manifest = gray_code_patterns(rig.projector.width, rig.projector.height)
    left, right = stripe_disparity(*scene.gray_stripes(patterns), manifest)
    view = scene.views[0]
    K1, K2 = np.asarray(rig.left.K), np.asarray(rig.right.K)
    T = np.asarray(rig.T_right_left.matrix())
    v, u = np.nonzero(left.valid & np.isfinite(view.depth))
    rays = np.linalg.solve(K1, np.stack([u, v, np.ones_like(u)]).astype(float))
    X = rays * view.depth[v, u]
    x2 = K2 @ (T[:3, :3] @ X + T[:3, 3:])
    truth = u - x2[0] / x2[2]
    error = left.disparity[v, u] - truth
    assert left.valid.mean() > 0.2
    assert np.median(np.abs(error)) < 1.0
    assert np.mean(np.abs(error) < 3.0) > 0.9
    # The foreground after background removal is on the objects.
    foreground = remove_background(left.disparity) > 0
    on_objects = (view.object_id >= 0)[foreground].mean()
    assert on_objects > 0.8
    assert right.valid.mean() > 0.2


def test_remove_background_plane_and_box():
    """A tilted plane of disparity (a table) with a raised block: exactly the block is kept."""
    v, u = np.mgrid[0:120, 0:160]
    d = 20.0 + 0.05 * u + 0.2 * v
    d[40:60, 50:80] += 6.0
    d[::7, ::5] = np.nan
    out = remove_background(d)
    block = np.zeros_like(out, bool)
    block[40:60, 50:80] = True
    known = np.isfinite(d)
    assert np.all(out[block & known] > 5.0)
    assert np.all(out[~block] == 0.0)


def test_spotlight_cycle_dwell_confirm_skip():
    cycle = SpotlightCycle(3, dwell_s=5.0)
    assert cycle.presented == 0
    assert cycle.update(0.0) == 0 and cycle.presented == 1
    assert cycle.update(4.9) == 0
    assert cycle.update(5.0) == 1  # dwell over
    assert cycle.update(6.0, "skip") == 2
    assert cycle.update(11.0) == 0 and cycle.presented == 4  # wraps to the most salient
    assert cycle.update(12.0, "confirm") == 0 and cycle.confirmed == 0
    assert cycle.update(30.0) == 0 and cycle.presented == 4
    assert SpotlightCycle(0).update(0.0) is None
    alone = SpotlightCycle(1, dwell_s=1.0)  # one object is presented again when its dwell ends
    assert [alone.update(t) for t in (0.0, 0.5, 1.0, 2.0)] == [0, 0, 0, 0] and alone.presented == 3
    with pytest.raises(ValueError, match="command"):
        SpotlightCycle(2).update(0.0, "jump")


# ----------------------------------------------------------------------------------------- command line
@pytest.fixture(scope="module")
def files(scenes, tmp_path_factory):
    folder = tmp_path_factory.mktemp("spotlight")
    scene = scenes[2]
    left, right = scene.capture(seed=5)
    for name, image in (("L.png", left), ("R.png", right), ("small.png", left[:200])):
        cv2.imwrite(str(folder / name), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(folder / "uniform.png"), np.full((240, 320, 3), 128, np.uint8))
    T, P = stereo_scene_trifocal(scene), stereo_scene_cameras(scene)
    record = {"format": "diffprocam.trifocal/1", "T": T.tolist(), "P": P.tolist()}
    (folder / "tri.json").write_text(json.dumps(record))
    rng = np.random.default_rng(0)
    (folder / "random.json").write_text(json.dumps({**record, "T": rng.standard_normal((3, 3, 3)).tolist()}))
    (folder / "zero.json").write_text(json.dumps({**record, "T": np.zeros((3, 3, 3)).tolist()}))
    other = P.copy()
    other[2] = rng.standard_normal((3, 4))
    (folder / "other_cameras.json").write_text(json.dumps({**record, "P": other.tolist()}))
    return folder, scene


def _run(capsys, *argv):
    code = main(["spotlight", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_json(files, capsys):
    folder, scene = files
    code, out, _ = _run(capsys, "--left", str(folder / "L.png"), "--right", str(folder / "R.png"),
                        "--calib", str(folder / "tri.json"), "--projector", "320x200", "--json")  # fmt: skip
    assert code == 0
    result = json.loads(out)
    assert set(result) == {"objects"} and result["objects"]
    left, right, projector = scene.masks
    hits = 0
    for o in result["objects"]:
        assert {"left", "right", "projector"} <= set(o)
        ids = [m[int(round(p[1])), int(round(p[0]))] for m, p in zip((left, right, projector),
                                                                        (o["left"], o["right"], o["projector"]), strict=True)]  # fmt: skip
        hits += ids[0] == ids[1] == ids[2] >= 0
    assert hits >= 0.8 * len(result["objects"])


def test_cli_bad_input(files, capsys):
    folder, _ = files
    base = ["--calib", str(folder / "tri.json"), "--json"]
    code, out, err = _run(
        capsys, "--left", str(folder / "uniform.png"), "--right", str(folder / "uniform.png"), *base
    )
    assert code == 0 and json.loads(out) == {"objects": []}
    code, out, err = _run(
        capsys, "--left", str(folder / "L.png"), "--right", str(folder / "small.png"), *base
    )
    assert code == 2 and "different sizes" in err and "small.png is 320x200" in err and out == ""
    assert err.count("\n") == 1
    for bad in ("random.json", "other_cameras.json", "zero.json"):
        code, out, err = _run(capsys, "--left", str(folder / "L.png"), "--right", str(folder / "R.png"),
                              "--calib", str(folder / bad))  # fmt: skip
        assert code == 2 and bad in err and out == "" and err.count("\n") == 1, err
    assert "not a valid trifocal tensor" in _run(capsys, "--left", str(folder / "L.png"), "--right",
                                                 str(folder / "R.png"), "--calib", str(folder / "random.json"))[2]  # fmt: skip
    code, out, err = _run(
        capsys, "--left", str(folder / "missing.png"), "--right", str(folder / "R.png"), *base
    )
    assert code == 2 and "missing.png" in err and out == "" and err.count("\n") == 1


def test_check_trifocal(files):
    from diffprocam import load

    folder, _ = files
    assert check_trifocal(load(folder / "tri.json")).shape == (3, 3, 3)
    with pytest.raises(InvalidTrifocalError, match="not a valid trifocal tensor"):
        check_trifocal(load(folder / "random.json"), "random.json")


# ---------------------------------------------------------------------------------- the live application
@pytest.mark.slow
def test_live_app_confirms_and_grasps_the_object_shown(scenes, tmp_path, capsys):
    """``diffprocam live --app spotlight --source sim`` end to end on scene 0: the simulated user confirms
    the second object lit; the ellipse of that frame lights one object (the simulator's projector mask),
    the object reconstructed from the two views is that one, and the gripper reaches its grasp pose."""
    scene = scenes[0]
    out = tmp_path / "frames"
    code = main(["live", "--app", "spotlight", "--source", "sim", "--seed", "0", "--sink", f"dir:{out}",
                 "--spotlight-input", "auto:2", "--spotlight-dwell", "2", "--json"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert summary["confirmed"] == 1 and summary["frames"] == 2
    assert summary["spotlit"] == summary["both_views"] and summary["bad"] == 0
    lit_objects = []
    for k in range(2):
        lit = cv2.imread(str(out / f"frame_{k:06d}.png"), cv2.IMREAD_GRAYSCALE) > 127
        ids = scene.projector_ids[lit]
        obj = int(np.bincount(ids + 1).argmax()) - 1
        assert obj >= 0 and np.mean(ids == obj) > 0.6  # the ellipse is on one object
        lit_objects.append(obj)
    assert lit_objects[0] != lit_objects[1]
    assert scene.visibility[lit_objects[1]].all()
    distances = np.linalg.norm(scene.object_centres() - np.array(summary["target_m"]), axis=1)
    assert int(np.argmin(distances)) == lit_objects[1] and distances.min() < 0.03
    assert summary["servo_error_mm"] < 5.0 and summary["servo_error_deg"] < 2.0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--source", "realsense"], "--source realsense"),
        (["--spotlight-input", "auto:0"], "auto:K"),
        (["--spotlight-input", "keyboard"], "expected auto:K, stdin, ros[:TOPIC] or touch[:TOPIC]"),
        (["--spotlight-dwell", "0"], "--spotlight-dwell"),
    ],
)
def test_live_app_bad_options(tmp_path, capsys, argv, message):
    out = tmp_path / "frames"
    base = ["live", "--app", "spotlight", "--sink", f"dir:{out}", "--json"]
    code = main(base + (argv if "--source" in argv else ["--source", "sim", *argv]))
    captured = capsys.readouterr()
    assert code == 2 and captured.out == "" and not out.exists()
    assert message in captured.err and captured.err.count("\n") == 1, captured.err


def test_touch_interface_events_as_confirm_and_skip():
    """The touch app's JSON events (its ROS topic): a press on section 1 confirms, on section 2 skips."""
    from runtime.apps.spotlight import touch_command

    press = {"frame": 3, "event": "press", "section": "1", "touch": 0, "ui": [0.1, 0.05]}
    assert touch_command(json.dumps(press)) == "confirm"
    assert touch_command(json.dumps({**press, "section": "2"})) == "skip"
    assert touch_command(json.dumps({**press, "event": "hold"})) is None
    assert touch_command(json.dumps({**press, "section": "3"})) is None
    assert touch_command("not json") is None and touch_command("[1, 2]") is None


@pytest.mark.slow
def test_live_app_waits_for_the_keyboard(tmp_path, capsys, monkeypatch):
    """``--spotlight-input stdin``: the loop waits for the person (a dwell far longer than the test; were
    the input lost, ``--frames`` would end the loop unconfirmed), who skips the first object and confirms
    the second."""
    import io

    monkeypatch.setattr(sys, "stdin", io.StringIO("s\nc\n"))
    code = main(["live", "--app", "spotlight", "--source", "sim", "--seed", "0", "--sink", "null",
                 "--spotlight-input", "stdin", "--spotlight-dwell", "20", "--frames", "3", "--json"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert summary["confirmed"] == 1 and summary["servo_error_mm"] < 5.0
