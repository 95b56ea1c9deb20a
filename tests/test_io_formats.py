"""Round trips of every diffprocam JSON format: what is saved is what loads, to the last bit."""

import json
import pathlib
import re

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffprocam.io import Calibration, DirectCalibration, FileFormatError, TrifocalCalibration, load, save
from diffprocam.models import Camera, ProcamRig, Projector, RigidTransform
from diffprocam.structured_light import CaptureManifest, PatternImage, PatternManifest

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
small = st.floats(-0.5, 0.5, allow_nan=False, allow_infinity=False)


@st.composite
def cameras(draw, cls=Camera):
    width, height = draw(st.integers(1, 8000)), draw(st.integers(1, 8000))
    fx, fy = draw(st.floats(1.0, 1e5)), draw(st.floats(1.0, 1e5))
    cx, cy = draw(finite), draw(finite)
    dist = draw(st.lists(small, min_size=5, max_size=5) | st.lists(small, min_size=8, max_size=8))
    return cls(fx, fy, cx, cy, width, height, dist=dist)


@st.composite
def poses(draw):
    rvec = np.array(draw(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)))
    R, _ = cv2.Rodrigues(rvec)
    return RigidTransform(R, np.array(draw(st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3))))


def assert_same_device(a: Camera, b: Camera):
    assert type(a) is type(b)
    assert (a.width, a.height) == (b.width, b.height)
    np.testing.assert_array_equal(np.asarray(a.K), np.asarray(b.K))
    np.testing.assert_array_equal(np.asarray(a.dist), np.asarray(b.dist))


def rig_calibration() -> Calibration:
    camera = Camera(1402.5, 1401.25, 639.3, 481.7, 1280, 960, dist=[-0.31, 0.12, 1e-3, -2e-4, -0.02])
    projector = Projector.from_throw_ratio(1280, 800, 1.2, lens_shift=(0.01, 0.55))
    pose = RigidTransform(cv2.Rodrigues(np.array([0.02, -0.3, 0.01]))[0], np.array([0.21, -0.02, 0.015]))
    return Calibration(
        camera,
        projector,
        pose,
        rms_px={"camera": 0.12, "projector": 0.15},
        std={"camera": {"fx": 0.3}},
        views=[{"name": "view_00", "rms_px": 0.1}],
        extra={"note": "kept", "tool": {"name": "x", "version": 3}},
    )


@settings(max_examples=25, deadline=None)
@given(camera=cameras(), projector=cameras(Projector), pose=poses(), rms=st.floats(0, 10))
def test_calibration_round_trip_is_exact(tmp_path_factory, camera, projector, pose, rms):
    path = tmp_path_factory.mktemp("rt") / "rig.json"
    save(Calibration(camera, projector, pose, rms_px={"camera": rms}), path)
    loaded = load(path)
    assert_same_device(loaded.camera, camera)
    assert_same_device(loaded.projector, projector)
    np.testing.assert_array_equal(np.asarray(loaded.T_projector_camera.matrix()), np.asarray(pose.matrix()))
    assert loaded.rms_px == {"camera": rms}


def test_calibration_keeps_every_field_and_extra_keys(tmp_path):
    calibration = rig_calibration()
    save(calibration, tmp_path / "rig.json")
    loaded = load(tmp_path / "rig.json")
    assert loaded.rms_px == calibration.rms_px and loaded.std == calibration.std
    assert loaded.views == calibration.views and loaded.extra == calibration.extra
    assert isinstance(loaded.rig, ProcamRig)
    text = (tmp_path / "rig.json").read_text()
    assert json.loads(text)["format"] == "diffprocam.calibration/1"
    assert '"K": [\n' in text and "[0.0, 0.0, 1.0]" in text  # one matrix row per line


def test_save_accepts_a_camera_or_a_rig(tmp_path):
    calibration = rig_calibration()
    save(calibration.camera, tmp_path / "camera.json")
    alone = load(tmp_path / "camera.json")
    assert alone.projector is None and alone.T_projector_camera is None
    assert_same_device(alone.camera, calibration.camera)
    with pytest.raises(ValueError, match="camera only"):
        _ = alone.rig
    save(calibration.rig, tmp_path / "rig.json")
    assert_same_device(load(tmp_path / "rig.json").projector, calibration.projector)


def test_camera_without_dist_means_no_distortion(tmp_path):
    path = tmp_path / "camera.json"
    camera = {"width": 64, "height": 48, "K": [[50, 0, 32], [0, 50, 24], [0, 0, 1]]}
    path.write_text(json.dumps({"format": "diffprocam.calibration/1", "camera": camera}))
    np.testing.assert_array_equal(np.asarray(load(path).camera.dist), np.zeros(5))


@settings(max_examples=25, deadline=None)
@given(
    M=st.lists(finite, min_size=12, max_size=12).filter(lambda m: any(m)),
    inliers=st.integers(0, 50),
    extra=st.integers(0, 50),
    k=st.lists(small, min_size=1, max_size=4),
)
def test_direct_round_trip(tmp_path_factory, M, inliers, extra, k):
    path = tmp_path_factory.mktemp("direct") / "direct.json"
    distortion = {"center": [640.5, 801.0], "scale": 700.0, "k": k}
    direct = DirectCalibration(
        np.reshape(M, (3, 4)), 1280, 800, 0.4, inliers, inliers + extra, "direct+distortion", distortion
    )
    save(direct, path)
    loaded = load(path)
    np.testing.assert_array_equal(loaded.M, direct.M)
    assert (loaded.projector_width, loaded.projector_height) == (1280, 800)
    assert (loaded.rms_px, loaded.inliers, loaded.n, loaded.model) == (
        0.4,
        inliers,
        inliers + extra,
        direct.model,
    )
    assert loaded.distortion == distortion


def test_direct_defaults_and_model_rules(tmp_path):
    path = tmp_path / "direct.json"
    M = np.arange(12.0).reshape(3, 4) / 10
    save(DirectCalibration(M, 640, 480, model="affine"), path)
    loaded = load(path)
    assert loaded.model == "affine" and loaded.rms_px is None and loaded.distortion is None
    with pytest.raises(ValueError, match="distortion"):
        DirectCalibration(M, 640, 480, model="direct+distortion")
    with pytest.raises(ValueError, match="model"):
        DirectCalibration(M, 640, 480, model="cubic")


def test_fit_quality_fields_are_checked_where_records_are_made():
    """A value in the wrong field (a distortion dict passed where ``rms_px`` goes) is an error at once,
    not a file that fails to save or reads back wrong; numpy and JAX scalars are numbers."""
    import jax.numpy as jnp

    M = np.arange(12.0).reshape(3, 4) / 10
    radial = {"center": [320.0, 240.0], "scale": 500.0, "k": [0.01]}
    with pytest.raises(ValueError, match="rms_px"):
        DirectCalibration(M, 640, 480, radial)
    for bad in (-0.1, float("nan"), "0.4", True):
        with pytest.raises(ValueError, match="rms_px"):
            DirectCalibration(M, 640, 480, bad)
    with pytest.raises(ValueError, match="inliers"):
        DirectCalibration(M, 640, 480, 0.4, 2.5, 10)
    with pytest.raises(ValueError, match="at most n"):
        DirectCalibration(M, 640, 480, 0.4, 11, 10)
    with pytest.raises(ValueError, match="'center', 'scale' and 'k'"):
        DirectCalibration(M, 640, 480, model="direct+distortion", distortion={"k": [0.01]})
    with pytest.raises(ValueError, match="n:"):
        TrifocalCalibration(np.zeros((3, 3, 3)), np.zeros((3, 3, 4)), 0.1, 5, -1)
    ok = DirectCalibration(M, 640, 480, jnp.float32(0.4), np.int64(9), 10, "direct+distortion", radial)
    assert ok.rms_px == pytest.approx(0.4)


def test_trifocal_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    tri = TrifocalCalibration(
        rng.normal(size=(3, 3, 3)), rng.normal(size=(3, 3, 4)), 0.07, 20, 20, {"method": "gold"}
    )
    save(tri, tmp_path / "tri.json")
    loaded = load(tmp_path / "tri.json")
    np.testing.assert_array_equal(loaded.T, tri.T)
    np.testing.assert_array_equal(loaded.P, tri.P)
    assert (loaded.rms_px, loaded.inliers, loaded.n, loaded.extra) == (0.07, 20, 20, {"method": "gold"})


def graycode_manifest(width=1280, height=800) -> PatternManifest:
    images = [PatternImage("white.png", "white"), PatternImage("black.png", "black")]
    for axis, size in (("x", width), ("y", height)):
        for bit in reversed(range((size - 1).bit_length())):
            images.append(PatternImage(f"{axis}{bit:02d}.png", "gray", axis, bit))
            images.append(
                PatternImage(f"{axis}{bit:02d}i.png", "gray", axis, bit, inverted=True, extra={"gain": 1})
            )
    return PatternManifest("graycode", width, height, images, extra={"generator": "test"})


def test_patterns_round_trip(tmp_path):
    manifest = graycode_manifest()
    save(manifest, tmp_path)  # a folder means FOLDER/patterns.json
    assert (tmp_path / "patterns.json").is_file()
    for loaded in (load(tmp_path / "patterns.json"), load(tmp_path)):
        assert (loaded.kind, loaded.projector_width, loaded.projector_height) == ("graycode", 1280, 800)
        assert loaded.extra == {"generator": "test"}
        assert [vars(i) for i in loaded.images] == [vars(i) for i in manifest.images]


def test_capture_round_trip(tmp_path):
    capture = CaptureManifest(
        1280,
        800,
        {"kind": "chessboard", "inner_corners": [9, 6], "square_m": 0.03},
        graycode_manifest(),
        ["view_00", "view_01"],
        extra={"camera": "sim"},
    )
    save(capture, tmp_path)
    assert (tmp_path / "capture.json").is_file()
    loaded = load(tmp_path)
    assert loaded.board == capture.board and loaded.views == capture.views and loaded.extra == capture.extra
    assert len(loaded.patterns.images) == len(capture.patterns.images)
    image = loaded.patterns.images[0]
    assert loaded.image_path(tmp_path, "view_01", image) == tmp_path / "view_01" / "white.png"


def test_saving_nonfinite_values_writes_nothing(tmp_path):
    with pytest.raises(ValueError):
        DirectCalibration(np.full((3, 4), np.nan), 640, 480)
    with pytest.raises(ValueError, match="rms_px"):
        DirectCalibration(np.ones((3, 4)), 640, 480, rms_px=float("nan"))
    rig = rig_calibration()
    rig.rms_px["camera"] = float("nan")
    with pytest.raises(ValueError, match="non-finite"):
        save(rig, tmp_path / "rig.json")
    assert list(tmp_path.iterdir()) == []


def test_save_refuses_what_it_cannot_write(tmp_path):
    with pytest.raises(TypeError):
        save({"format": "diffprocam.calibration/1"}, tmp_path / "x.json")
    with pytest.raises(ValueError, match="extension"):
        save(rig_calibration(), tmp_path / "x.txt")
    with pytest.raises(TypeError):
        save(graycode_manifest(), tmp_path / "x.yml")
    with pytest.raises(FileFormatError, match="no such file"):
        load(tmp_path / "missing.json")


def test_the_examples_in_docs_formats_md_load(tmp_path):
    """The complete JSON examples users copy from docs/formats.md are valid files."""
    docs = pathlib.Path(__file__).resolve().parent.parent / "docs" / "formats.md"
    blocks = re.findall(r"```json\n(.*?)```", docs.read_text(), re.DOTALL)
    complete = [block for block in blocks if "..." not in block]
    assert len(complete) >= 3
    kinds = set()
    for i, block in enumerate(complete):
        path = tmp_path / f"example{i}.json"
        path.write_text(block)
        kinds.add(type(load(path)).__name__)
    assert {"Calibration", "DirectCalibration", "PatternManifest"} <= kinds
