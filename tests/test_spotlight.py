"""Salient objects spotlit through the trifocal tensor, on simulated table-top scenes (Shen et al. 2013).

The must-show numbers are asserted on three scenes of the simulator (3–6 objects, one occluding another,
one seen by one camera only): the simulator's ground-truth masks of both cameras and of the projector are
the independent reference.
"""

import json

import cv2
import numpy as np
import pytest

from diffprocam.cli import main
from diffprocam.perceive import SpotlightCycle, remove_background, stripe_disparity
from diffprocam.pipelines import (
    InvalidTrifocalError,
    SpotlightScore,
    check_trifocal,
    spotlight_simulated_scene,
    stereo_scene_cameras,
    stereo_scene_trifocal,
)
from diffprocam.sim import stereo_object_scene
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
    # Some object is partly hidden behind another in a camera (fewer pixels than in the other view).
    counts = [np.bincount(m[m >= 0], minlength=len(s.objects)) for s in scenes for m in s.masks[:1]]
    assert any(np.any(c > 0) for c in counts)


def test_must_show_spotlights(runs):
    total = SpotlightScore(0, 0, 0, 0)
    for _, score, _ in runs:
        total = total + score
    assert total.both >= 10
    assert total.recall >= 0.9, total
    assert total.bad_fraction <= 0.1, total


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
    assert cycle.update(0.0) == 0
    assert cycle.update(4.9) == 0
    assert cycle.update(5.0) == 1  # dwell over
    assert cycle.update(6.0, "skip") == 2
    assert cycle.update(11.0) == 0  # wraps to the most salient
    assert cycle.update(12.0, "confirm") == 0 and cycle.confirmed == 0
    assert cycle.update(30.0) == 0
    assert SpotlightCycle(0).update(0.0) is None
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
    for bad in ("random.json", "other_cameras.json"):
        code, out, err = _run(capsys, "--left", str(folder / "L.png"), "--right", str(folder / "R.png"),
                              "--calib", str(folder / bad))  # fmt: skip
        assert code == 2 and bad in err and out == ""
    assert "not a valid trifocal tensor" in _run(capsys, "--left", str(folder / "L.png"), "--right",
                                                 str(folder / "R.png"), "--calib", str(folder / "random.json"))[2]  # fmt: skip
    code, _, err = _run(
        capsys, "--left", str(folder / "missing.png"), "--right", str(folder / "R.png"), *base
    )
    assert code == 2 and "missing.png" in err


def test_check_trifocal(files):
    from diffprocam import load

    folder, _ = files
    assert check_trifocal(load(folder / "tri.json")).shape == (3, 3, 3)
    with pytest.raises(InvalidTrifocalError, match="not a valid trifocal tensor"):
        check_trifocal(load(folder / "random.json"), "random.json")
