"""The hard forward warp against a ray-cast ideal, its inputs, and its two calibration kinds."""

import pathlib

import cv2
import jax.numpy as jnp
import numpy as np
import pytest
import warp_scenes as ws

from diffprocam.io import DirectCalibration, load
from diffprocam.models import DirectMatrix, RigidTransform, so3_exp
from diffprocam.render import Warper, rasterize_depth_mesh
from diffprocam.sim import Plane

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
    _assert_matches_ideal(backend, image, ideal, seen, lit)


def test_real_roomalive_calibration_warps_like_its_ray_cast_ideal(shared_data):
    """RoomAlive's real Kinect v2 + 1280×720 projector calibration (depth lens distortion; the projector's
    principal point above its image, lens shift −0.57) on the scene with occlusions, its real 1920×1080
    colour frame as the content."""
    folder = shared_data / "RoomAliveToolkit/calibration1x1"
    calibration = load(folder / "officeTest.xml")
    scene = ws.make_scene()
    depth = ws.render_depth(calibration.rig, scene)
    content = cv2.cvtColor(cv2.imread(str(folder / "officeTest_0.jpg")), cv2.COLOR_BGR2RGB)
    warper = Warper(calibration)
    ideal, seen = ws.ideal_projector_image(calibration.rig, scene, content)
    image = warper(depth, content)
    assert image.shape == (720, 1280, 3)
    assert (~seen).mean() > 0.01  # shadows of the boxes and the ball
    _assert_matches_ideal("roomalive", image, ideal, seen, warper.lookup(depth)[1])


def _assert_matches_ideal(name: str, image, ideal, seen, lit) -> None:
    """The bar against the ray-cast ideal: ≥ 99.5 % of the pixels the camera sees lit, their mean
    colour error ≤ 3 levels, ≤ 0.5 % of the image lit where it cannot see; the pictures are saved."""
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
    for kind, picture in (
        ("projector", image),
        ("ideal", ideal.round().astype(np.uint8)),
        ("error", error_map),
    ):
        cv2.imwrite(str(ARTIFACTS / f"{kind}-{name}.png"), picture[..., ::-1])
    print(f"{name}: coverage {coverage:.4%}, colour error {colour_error:.3f}, leak {leak:.4%}")
    assert coverage >= 0.995
    assert colour_error <= 3.0
    assert leak <= 0.005


@pytest.mark.parametrize("projector_size", [PROJECTOR, (320, 200)])
@pytest.mark.parametrize("merge_tol", [0.01, -1.0])
def test_lookup_is_the_ray_cast_camera_pixel_on_a_tilted_wall(projector_size, merge_tol):
    """Each lit projector pixel looks up the camera pixel that sees its surface point (the mesh
    interpolates a plane to 10⁻³ px; distortion bends it a little), with merged blocks or quad by quad.
    At 320×200 a quad is smaller than a projector pixel: without merging, most pixels come from the
    one-centre path."""
    rig = ws.make_rig(CAMERA, projector_size)
    wall = (Plane(RigidTransform(so3_exp(jnp.array([0.3, -0.4, 0.0])), jnp.array([0.0, 0.0, 2.0]))),)
    uv, lit = Warper(rig, merge_tol=merge_tol).lookup(ws.render_depth(rig, wall))
    ideal, seen = ws.ideal_camera_uv(rig, wall)
    interior = cv2.erode((seen & lit).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    error = np.abs(uv - ideal)[interior].max(axis=-1)
    print(f"{projector_size}: |Δuv| median {np.median(error):.1e}, max {error.max():.1e} px")
    assert interior.mean() > 0.5
    assert error.max() < 0.01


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


def test_direct_matrix_warps_like_the_rig_it_came_from(setup):
    rig, scene, _, _ = setup
    pinhole = ws.make_rig(CAMERA, PROJECTOR)
    pinhole = type(pinhole)(
        type(pinhole.camera).from_opencv(pinhole.camera.K, None, *CAMERA),
        type(pinhole.projector).from_opencv(pinhole.projector.K, None, *PROJECTOR),
        pinhole.T_projector_camera,
    )
    depth = ws.render_depth(pinhole, scene)
    matrix = DirectMatrix.from_rig(pinhole)
    direct = Warper(DirectCalibration.from_matrix(matrix), camera_size=CAMERA)
    uv_a, lit_a = Warper(pinhole).lookup(depth)
    uv_b, lit_b = direct.lookup(depth)
    for got, want in zip(Warper(matrix, camera_size=CAMERA).lookup(depth), (uv_b, lit_b), strict=True):
        assert np.array_equal(got, want)  # the model itself warps as its file does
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
        Warper(DirectCalibration(np.eye(3, 4), *PROJECTOR))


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
    cpu = Warper(rig, projector_size=projector_size, merge_tol=-1.0)  # the mesh as measured, as JAX draws it
    jax_warper = Warper(rig, projector_size=projector_size, backend="jax")
    uv_cpu, lit_cpu = cpu.lookup(depth)
    uv_jax, lit_jax = jax_warper.lookup(depth)
    both = lit_cpu & lit_jax
    disagree = (lit_cpu != lit_jax).mean()
    moved = np.abs(uv_cpu[both] - uv_jax[both]).max(axis=-1)
    print(
        f"lit disagree {disagree:.4%}, |Δuv| median {np.median(moved):.2e}, p99 {np.quantile(moved, 0.99):.2e} px"
    )
    assert disagree < 5e-3
    assert np.median(moved) < 1e-3
    with pytest.raises(ValueError, match="backend"):
        Warper(rig, backend="gpu")


def test_the_rasteriser_is_deterministic_whatever_the_bands(setup, small_quads):
    """Bands split the projector rows between threads; each owns its pixels, so the maps are bit-equal
    (also for many thin bands, whose edges cut merged blocks of quads: a machine with many cores; and
    at 320×200, with merged 4×4 blocks)."""
    rig, _, depth, warper = setup
    for mesh in (warper, small_quads):
        args = _mesh_args(mesh, depth)
        one = rasterize_depth_mesh(*args, bands=1)
        for bands in (2, 7, 13, 50, 101):
            for a, b in zip(one, rasterize_depth_mesh(*args, bands=bands), strict=True):
                assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="one shape"):
        rasterize_depth_mesh(args[0], args[1][:-1], *args[2:])
    with pytest.raises(ValueError, match="out"):
        rasterize_depth_mesh(*args, out=tuple(np.empty((3, 3), np.float32) for _ in range(3)))


def test_reused_buffers_are_overwritten_everywhere(setup):
    """Each band initialises its rows as the mesh first reaches them, and the rest at its end: buffers
    handed back full of garbage give the maps of fresh ones, also for a mesh that reaches a few rows."""
    _, _, depth, warper = setup
    args = _mesh_args(warper, depth)
    W, H = warper.projector_size
    small = (
        np.array([[4.0, 8.0], [4.0, 8.0]], np.float32),
        np.array([[10.0, 10.0], [14.0, 14.0]], np.float32),
    )
    small = (*small, np.full((2, 2), 2.0, np.float32), np.full((2, 2), 2.0, np.float32), (32, 160), 0.05)
    for case, size in ((args, (W, H)), (small, (32, 160))):
        fresh = rasterize_depth_mesh(*case, bands=1)
        for bands in (1, 2, 7):
            garbage = tuple(np.full((size[1], size[0]), np.nan, np.float32) for _ in range(3))
            for a, b in zip(fresh, rasterize_depth_mesh(*case, bands=bands, out=garbage), strict=True):
                assert np.array_equal(a, b)
    # The small mesh: a quad over projector rows 10–14 and columns 4–8, and half a depth pixel (2 projector
    # pixels) beyond it on every side; rows more than max_extent (64) away are never reached.
    assert np.array_equal(np.argwhere(fresh[0] > -1e3), np.argwhere(np.ones((9, 9))) + [8, 2])


def test_frames_finished_with_reused_images_are_independent(setup):
    """``finish`` reuses its four-channel images from frame to frame: a returned frame is the caller's
    own (the next frame does not write into it), content of another size gets buffers of its size, and
    two frames prepared before either is finished come out as each would alone."""
    rig, _, depth, warper = setup
    fresh = Warper(rig)
    a = ws.content_image(*CAMERA)
    b = np.ascontiguousarray(a[::-1])
    big = cv2.resize(a, (2 * CAMERA[0], 2 * CAMERA[1]), interpolation=cv2.INTER_LINEAR)
    expected = [fresh(depth, image) for image in (a, b, big)]
    first = warper(depth, a)
    kept = first.copy()
    outputs = [first, warper(depth, b), warper(depth, big)]
    assert np.array_equal(first, kept)
    for got, want in zip(outputs, expected, strict=True):
        assert np.array_equal(got, want)
    pending = [warper.prepare(depth, image) for image in (b, a)]
    for prepared, want in zip(pending, expected[1::-1], strict=True):
        assert np.array_equal(warper.finish(prepared), want)


def test_depth_in_any_memory_layout_warps_alike(setup):
    """Depth that XLA cannot read in place (misaligned, strided, float64) is copied into the warper's
    buffer: the same image as aligned depth, and the caller's array is left as it was."""
    rig, _, depth, warper = setup
    content = ws.content_image(*CAMERA)
    nbytes = depth.nbytes
    raw = np.empty(nbytes + 128, np.uint8)
    start = -raw.ctypes.data % 64
    aligned = raw[start : start + nbytes].view(np.float32).reshape(depth.shape)
    misaligned = raw[start + 4 : start + 4 + nbytes].view(np.float32).reshape(depth.shape)
    strided = np.zeros((depth.shape[0], 2 * depth.shape[1]), np.float32)[:, ::2]
    layouts = {"misaligned": misaligned, "strided": strided, "float64": depth.astype(np.float64)}
    aligned[...] = depth
    want = Warper(rig)(aligned, content)
    for name, layout in layouts.items():
        layout[...] = depth
        kept = layout.copy()
        assert np.array_equal(warper(layout, content), want), name
        assert np.array_equal(layout, kept, equal_nan=True), name


def test_a_quad_stretched_far_past_the_image_edge_lights_nothing():
    """One quad of a 2×2 mesh reaches 1000 projector pixels beyond the left edge (a surface seen almost
    edge-on by the projector): only three pixel columns of it fall in the image, few enough to be
    box-tested, but it is stretched beyond ``max_extent`` and must be dropped, as inside the image."""
    x = np.array([[-1000.0, 2.0], [-1000.0, 2.0]], np.float32)
    y = np.array([[10.0, 10.0], [12.0, 12.0]], np.float32)
    z = np.full((2, 2), 2.0, np.float32)
    u, _, _ = rasterize_depth_mesh(x, y, z, z, (32, 32), 0.05)
    assert not (u > -1e3).any()
    x[:, 0] = -2.0  # the same quad 4 pixels wide, and the half pixel beyond the mesh's border: 5 × 5 lit
    u, _, _ = rasterize_depth_mesh(x, y, z, z, (32, 32), 0.05)
    assert np.array_equal(np.argwhere(u > -1e3), np.argwhere(np.ones((5, 5))) + [9, 0])


def _mesh_args(warper, depth):
    """The positional arguments of ``rasterize_depth_mesh`` for a warper's mapping of a depth image."""
    planes = warper.mapping(np.where(np.isfinite(depth) & (depth > 0), depth, 1.0).astype(np.float32))
    return (
        *(np.asarray(p) for p in planes),
        depth,
        warper.projector_size,
        warper.max_depth_jump,
        warper.orientation,
    )


def _mesh_maps(warper, depth, **kwargs):
    u, v, _ = rasterize_depth_mesh(*_mesh_args(warper, depth), **kwargs)
    return u, v, u > -1e3


def _curved_wall(shape, ripples: bool = False, noisy_patches: bool = False):
    """A wall bulging 10 cm towards the camera; with 2 cm ripples (too curved to merge at the default
    tolerance); with patches of 3 mm sensor noise in a checkerboard of 10-pixel squares (so that merged
    blocks meet quads that are not merged all over the image, and 4×4 blocks meet 2×2 ones)."""
    h, w = shape
    v, u = np.mgrid[0:h, 0:w] / np.array([h, w]).reshape(2, 1, 1)
    depth = 2.0 - 0.1 * np.sin(np.pi * u) * np.sin(np.pi * v) - ripples * 0.02 * np.sin(32 * np.pi * u)
    if noisy_patches:
        patches = ((np.arange(h)[:, None] // 10 + np.arange(w)[None, :] // 10) % 2).astype(bool)
        depth = np.where(patches, depth + np.random.default_rng(0).normal(0.0, 0.003, depth.shape), depth)
    return depth.astype(np.float32)


@pytest.fixture(scope="module")
def small_quads(setup):
    """The rig with a 320×200 projector, where a depth quad is under a projector pixel across: smooth
    4×4 blocks of quads merge too (at 960×600 they are too large)."""
    rig = setup[0]
    return Warper(rig, projector_size=(320, 200))


@pytest.mark.parametrize("projector", ["960x600", "320x200"])
def test_merged_blocks_move_no_content_further_than_the_tolerance(setup, small_quads, projector):
    """Smooth blocks of quads are drawn as one quad: on the bulge they merge (the maps change, a little)
    and stay within the merge tolerance of the full mesh's (0.01 projector pixels by default: ~0.004
    camera pixels at 960×600, ~0.012 at 320×200, where 4×4 blocks merge) and light the same pixels. The
    ripples are too curved for the default; a huge tolerance merges them anyway and their curvature
    shows."""
    warper = setup[3] if projector == "960x600" else small_quads
    high = 0.005 if projector == "960x600" else 0.015
    for ripples, tol, low, top in (
        (False, None, 0.0, high),
        (True, None, -1.0, high),
        (True, 1e3, 0.015, 1.0),
    ):
        depth = _curved_wall(CAMERA[::-1], ripples=ripples)
        u0, v0, lit0 = _mesh_maps(warper, depth, merge_tol=-1.0)
        u1, v1, lit1 = _mesh_maps(warper, depth, **({} if tol is None else {"merge_tol": tol}))
        moved = np.hypot(u1 - u0, v1 - v0)[lit0 & lit1].max()
        print(
            f"ripples {ripples}, merge_tol {tol}: max |Δuv| {moved:.2e} camera px, lit differs on {(lit0 != lit1).sum()} px"
        )
        assert (lit0 != lit1).mean() < 1e-5
        assert low < moved < top
    # Pixel by pixel: the content moves by at most the tolerance times the local scale of the map (camera
    # pixels per projector pixel), here where the ripples merge up to the limit of 0.05 projector pixels.
    depth = _curved_wall(CAMERA[::-1], ripples=True)
    u0, v0, lit0 = _mesh_maps(warper, depth, merge_tol=-1.0)
    u1, v1, lit1 = _mesh_maps(warper, depth, merge_tol=0.05)
    scale = np.sqrt(sum(g**2 for g in (*np.gradient(u0), *np.gradient(v0))))
    inner = cv2.erode(lit0.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    ratio = (np.hypot(u1 - u0, v1 - v0) / (0.05 * scale))[inner & lit1]
    print(f"merge_tol 0.05: moved / (tol · scale) at most {ratio.max():.3f}")
    assert 0.3 < ratio.max() <= 1.0


@pytest.mark.parametrize("projector", ["960x600", "320x200"])
def test_no_cracks_where_merged_blocks_meet_unmerged_quads(setup, small_quads, projector):
    """Where a merged block meets quads or smaller blocks that are not merged, the vertex between them is
    moved onto the block's edge: no T-junction, so no pixel centre falls between them — even at a
    tolerance of half a projector pixel, where an unsnapped T-junction would open gaps of up to that
    width. At 320×200, 4×4 blocks meet 2×2 blocks and quads, and 2×2 blocks' corners lie on 4×4 blocks'
    edges."""
    warper = setup[3] if projector == "960x600" else small_quads
    depth = _curved_wall(CAMERA[::-1], noisy_patches=True)
    for tol in (0.01, 0.5):
        _, _, lit = _mesh_maps(warper, depth, merge_tol=tol)
        neighbours_lit = lit[:-2, 1:-1] & lit[2:, 1:-1] & lit[1:-1, :-2] & lit[1:-1, 2:]
        holes = (~lit[1:-1, 1:-1] & neighbours_lit).sum()
        print(f"merge_tol {tol}: {lit.mean():.2%} lit, {holes} isolated holes")
        assert holes == 0
