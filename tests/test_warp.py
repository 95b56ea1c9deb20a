"""The hard forward warp against a ray-cast ideal, its inputs, and its two calibration kinds."""

import pathlib

import cv2
import numpy as np
import pytest
import warp_scenes as ws

from diffprocam.io import DirectCalibration
from diffprocam.render import Warper, rasterize_depth_mesh

ARTIFACTS = pathlib.Path(__file__).resolve().parent.parent / "out" / "test-artifacts" / "warp"
CAMERA, PROJECTOR = (384, 318), (960, 600)  # Kinect v2 and a 1280×800 projector at 3/4 resolution


@pytest.fixture(scope="module")
def setup():
    rig = ws.make_rig(CAMERA, PROJECTOR)
    scene = ws.make_scene()
    depth = ws.render_depth(rig, scene)
    return rig, scene, depth, Warper(rig)


@pytest.mark.parametrize("backend", ["cpu", "jax"])
def test_matches_ray_cast_ideal_with_occlusions(setup, backend):
    """Boxes and a ball before a wall, lens-shifted projector: lit where the camera sees, right colour,
    dark where it cannot see (shadows of the boxes, outside its image) — with either rasteriser."""
    rig, scene, depth, warper = setup
    warper = warper if backend == "cpu" else Warper(rig, backend="jax")
    content = ws.content_image(*CAMERA)
    ideal, seen = ws.ideal_projector_image(rig, scene, content)
    image = warper(depth, content)
    _, lit = warper.lookup(depth)
    assert image.dtype == np.uint8 and image.shape == (PROJECTOR[1], PROJECTOR[0], 3)
    assert 0.03 < (~seen).mean() < 0.5  # the scene really has regions the camera cannot see
    coverage = lit[seen].mean()
    colour_error = np.abs(image.astype(float) - ideal)[seen & lit].mean()
    leak = (lit & ~seen).mean()
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    error_map = np.zeros_like(image)
    error_map[seen & lit] = np.clip(8 * np.abs(image.astype(float) - ideal)[seen & lit], 0, 255).astype(
        np.uint8
    )
    error_map[seen & ~lit] = (0, 0, 255)  # seen but dark: red (RGB)
    error_map[lit & ~seen] = (255, 0, 255)  # lit but unseen: magenta
    for name, picture in (
        ("projector", image),
        ("ideal", ideal.round().astype(np.uint8)),
        ("error", error_map),
    ):
        cv2.imwrite(str(ARTIFACTS / f"{name}-{backend}.png"), picture[..., ::-1])
    print(f"{backend}: coverage {coverage:.4%}, colour error {colour_error:.3f}, leak {leak:.4%}")
    assert coverage >= 0.995
    assert colour_error <= 3.0
    assert leak <= 0.005


def test_high_resolution_content_is_sampled_in_the_same_field_of_view(setup):
    rig, scene, depth, warper = setup
    content = ws.content_image(CAMERA[0] * 15 // 4, CAMERA[1] * 5 // 2)  # another size and aspect
    ideal, seen = ws.ideal_projector_image(rig, scene, content)
    image = warper(depth, content)
    _, lit = warper.lookup(depth)
    assert np.abs(image.astype(float) - ideal)[seen & lit].mean() <= 3.0


def test_invalid_depth_projects_nothing_and_never_crashes(setup):
    rig, _, depth, warper = setup
    content = ws.content_image(*CAMERA)
    bad = depth.copy()
    bad[:, : CAMERA[0] // 2] = np.nan
    bad[: CAMERA[1] // 3] = 0.0
    bad[-10:] = np.inf
    bad[50:60, 200:210] = -1.0
    _, lit_all = warper.lookup(depth)
    uv, lit = warper.lookup(bad)
    assert lit.sum() > 0.1 * lit_all.sum()
    # Only measured pixels are used, each for the surface within half a pixel of its centre.
    assert np.all(uv[lit, 0] >= CAMERA[0] // 2 - 0.5 - 1e-3)
    assert np.all(uv[lit, 1] >= CAMERA[1] // 3 - 0.5 - 1e-3) and np.all(uv[lit, 1] <= CAMERA[1] - 10.5 + 1e-3)
    near_hole = (np.abs(uv[..., 0] - 205) < 5.5) & (np.abs(uv[..., 1] - 55) < 5.5)
    assert not np.any(near_hole & lit)
    for hopeless in (np.zeros_like(depth), np.full_like(depth, np.nan), np.full_like(depth, -2.0)):
        assert not np.any(warper(hopeless, content))


_H, _W = CAMERA[1], CAMERA[0]


@pytest.mark.parametrize(
    "depth_shape, depth_dtype, image_shape, image_dtype, match",
    [
        (
            (_H, _W - 1),
            np.float32,
            (_H, _W, 3),
            np.uint8,
            rf"depth: expected shape \(h, w\) = \({_H}, {_W}\)",
        ),
        ((_H, _W), np.uint16, (_H, _W, 3), np.uint8, "depth: expected float32 metres"),
        ((_H, _W), np.float32, (_H, _W), np.uint8, r"image: expected uint8 \(h, w, 3\)"),
        ((_H, _W), np.float32, (_H, _W, 3), np.float32, "image: expected uint8"),
        ((_H, _W), np.float32, (_H, _W, 4), np.uint8, "image: expected uint8"),
    ],
)
def test_wrong_shape_or_dtype_names_what_was_expected(
    setup, depth_shape, depth_dtype, image_shape, image_dtype, match
):
    warper = setup[3]
    with pytest.raises(ValueError, match=match):
        warper(np.ones(depth_shape, depth_dtype), np.zeros(image_shape, image_dtype))


def _direct_calibration(rig) -> DirectCalibration:
    """The report's ``M = K_p [R K_c⁻¹ | t]`` of a distortion-free rig."""
    K_c, K_p = np.asarray(rig.camera.K), np.asarray(rig.projector.K)
    R, t = np.asarray(rig.T_projector_camera.R), np.asarray(rig.T_projector_camera.t)
    M = K_p @ np.hstack([R @ np.linalg.inv(K_c), t[:, None]])
    return DirectCalibration(M / np.linalg.norm(M), rig.projector.width, rig.projector.height)


def test_direct_matrix_warps_like_the_rig_it_came_from(setup):
    rig, scene, _, _ = setup
    pinhole = ws.make_rig(CAMERA, PROJECTOR)
    pinhole = type(pinhole)(
        type(pinhole.camera).from_opencv(pinhole.camera.K, None, *CAMERA),
        type(pinhole.projector).from_opencv(pinhole.projector.K, None, *PROJECTOR),
        pinhole.T_projector_camera,
    )
    depth = ws.render_depth(pinhole, scene)
    direct = Warper(_direct_calibration(pinhole), camera_size=CAMERA)
    uv_a, lit_a = Warper(pinhole).lookup(depth)
    uv_b, lit_b = direct.lookup(depth)
    assert direct.projector_size == PROJECTOR
    assert (lit_a != lit_b).mean() < 1e-3
    both = lit_a & lit_b
    assert np.median(np.abs(uv_a[both] - uv_b[both])) < 1e-3


def test_projector_size_rescales_the_output(setup):
    rig, _, depth, warper = setup
    small = Warper(rig, projector_size=(320, 200))
    _, lit_small = small.lookup(depth)
    _, lit = warper.lookup(depth)
    assert lit_small.shape == (200, 320)
    assert abs(lit_small.mean() - lit.mean()) < 0.01


def test_direct_matrix_needs_the_camera_size(setup):
    with pytest.raises(ValueError, match="camera_size"):
        Warper(_direct_calibration(setup[0]))


def test_rejects_a_camera_only_calibration(setup):
    from diffprocam.io import Calibration

    with pytest.raises(ValueError, match="camera only"):
        Warper(Calibration(setup[0].camera))


def test_front_surface_wins_where_two_overlap(setup):
    """A small near card in front of a far wall: the card's content, never the wall's, where it is."""
    rig, warper = setup[0], setup[3]
    w, h = CAMERA
    depth = np.full((h, w), 2.0, np.float32)
    card_pixels = np.s_[h // 2 - 25 : h // 2 + 25, w // 2 - 30 : w // 2 + 30]
    depth[card_pixels] = 1.0
    content = np.zeros((h, w, 3), np.uint8)
    content[card_pixels] = 255
    image = warper(depth, content)
    card = image[..., 0] > 250
    # Inside the card's outline in the projector every pixel shows the card: no holes, no wall through it.
    hull = cv2.convexHull(np.stack(np.nonzero(card)[::-1], -1).astype(np.int32))
    outline = cv2.fillConvexPoly(np.zeros(card.shape, np.uint8), hull, 1)
    inner = cv2.erode(outline, np.ones((5, 5), np.uint8)) > 0
    assert np.all(card[inner])
    expected = 50 * 60 * float(rig.projector.fx / rig.camera.fx) ** 2
    assert 0.8 * expected < card.sum() < 1.2 * expected


@pytest.mark.parametrize("projector_size", [None, (320, 200)])
def test_cpu_and_jax_rasterisers_agree(setup, projector_size):
    """The numba scanline rasteriser and the JAX mesh walk light the same pixels from the same places
    (they differ only in how far a surface reaches into a dropped quad at a corner: half a pixel each way).
    At 320×200 a depth quad is smaller than a projector pixel: the one-pixel-centre path."""
    rig, _, depth, _ = setup
    cpu = Warper(rig, projector_size=projector_size)
    jax_warper = Warper(rig, projector_size=projector_size, backend="jax")
    uv_cpu, lit_cpu = cpu.lookup(depth)
    uv_jax, lit_jax = jax_warper.lookup(depth)
    both = lit_cpu & lit_jax
    disagree = (lit_cpu != lit_jax).mean()
    print(
        f"lit disagree {disagree:.4%}, median |Δuv| {np.median(np.abs(uv_cpu[both] - uv_jax[both])):.2e} px"
    )
    assert disagree < 5e-3
    assert np.median(np.abs(uv_cpu[both] - uv_jax[both])) < 1e-3
    with pytest.raises(ValueError, match="backend"):
        Warper(rig, backend="gpu")


def test_the_rasteriser_is_deterministic_whatever_the_bands(setup):
    """Bands split the projector rows between threads; each owns its pixels, so the maps are bit-equal."""
    rig, _, depth, warper = setup
    planes = warper.mapping(np.where(np.isfinite(depth) & (depth > 0), depth, 1.0).astype(np.float32))
    args = (
        *(np.asarray(p) for p in planes),
        depth,
        warper.projector_size,
        warper.max_depth_jump,
        warper.orientation,
    )
    one = rasterize_depth_mesh(*args, bands=1)
    for bands in (2, 7):
        for a, b in zip(one, rasterize_depth_mesh(*args, bands=bands), strict=True):
            assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="one shape"):
        rasterize_depth_mesh(args[0], args[1][:-1], *args[2:])
    with pytest.raises(ValueError, match="out"):
        rasterize_depth_mesh(*args, out=tuple(np.empty((3, 3), np.float32) for _ in range(3)))
