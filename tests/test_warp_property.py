"""Property tests of the warp over random rigs and walls: the lookup is the ray-cast camera pixel, with
no holes, through a full rig or through the direct matrix of the same rig."""

import cv2
import jax.numpy as jnp
import numpy as np
import warp_scenes as ws
from hypothesis import given, settings
from hypothesis import strategies as st

from diffprocam.io import DirectCalibration
from diffprocam.models import Camera, DirectMatrix, ProcamRig, Projector, RigidTransform, so3_exp
from diffprocam.render import Warper
from diffprocam.sim import Plane

CAMERA, PROJECTOR = (192, 159), (480, 300)  # a Kinect v2 and a 1280×800 projector at 3/8 resolution


def _small(bound: float):
    return st.floats(-bound, bound, allow_nan=False)


@st.composite
def rigs_and_walls(draw, camera_distortion: bool = True):
    """A camera, a projector beside it aimed roughly the same way (throw ratio, lens shift, radial
    distortion, pose drawn), and a tilted wall 1–3 m away."""
    w, h = CAMERA
    f = 0.714 * w * draw(st.floats(0.9, 1.1))
    dist = [draw(_small(0.15)), draw(_small(0.1)), draw(_small(0.002)), draw(_small(0.002)), 0.0]
    camera = Camera(f, f, (w - 1) / 2 + draw(_small(3.0)), (h - 1) / 2 + draw(_small(3.0)), w, h,
                    dist=dist if camera_distortion else None)  # fmt: skip
    projector = Projector.from_throw_ratio(
        *PROJECTOR, throw_ratio=draw(st.floats(0.9, 1.6)), lens_shift=(draw(_small(0.1)), draw(_small(0.6))),
        dist=[draw(_small(0.05)), 0.0, 0.0, 0.0, 0.0],
    )  # fmt: skip
    rotation = so3_exp(jnp.array([draw(_small(0.12)), draw(_small(0.12)), draw(_small(0.05))]))
    centre = jnp.array([draw(_small(0.35)), draw(_small(0.3)), draw(_small(0.05))])
    rig = ProcamRig(camera, projector, RigidTransform(rotation, centre).inverse())
    tilt = jnp.array([draw(_small(0.5)), draw(_small(0.5)), 0.0])
    wall = (Plane(RigidTransform(so3_exp(tilt), jnp.array([0.0, 0.0, draw(st.floats(1.0, 3.0))]))),)
    return rig, wall


def _interior(mask: np.ndarray) -> np.ndarray:
    """Pixels whose 3×3 neighbourhood is all in ``mask`` (away from the wall's and the images' edges)."""
    return cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)


@settings(max_examples=25, deadline=None)
@given(rigs_and_walls())
def test_lookup_is_the_ray_cast_camera_pixel_for_any_rig_and_wall(scene):
    rig, wall = scene
    uv, lit = Warper(rig).lookup(ws.render_depth(rig, wall))
    ideal, seen = ws.ideal_camera_uv(rig, wall)
    interior = _interior(seen)
    assert interior.sum() > 500  # the projector lights a good part of what the camera sees
    assert lit[interior].mean() >= 0.999  # hole-free
    # No light where the camera cannot see: outside its pixels' area (centres ± half a pixel), or off the wall.
    w, h = CAMERA
    half = np.array([w / 2, h / 2]) + 0.02  # a pixel's area reaches half a pixel past the outer centres
    with np.errstate(invalid="ignore"):  # NaN where a projector ray misses the wall
        in_view = (np.abs(ideal - [(w - 1) / 2, (h - 1) / 2]) <= half).all(-1)
    assert not np.any(lit & ~in_view), f"{np.sum(lit & ~in_view)} pixels lit outside the camera's view"
    error = np.abs(uv - ideal)[interior & lit].max()
    assert error < 0.01, f"max |Δuv| {error:.2e} px"


@settings(max_examples=15, deadline=None)
@given(rigs_and_walls(camera_distortion=False))
def test_direct_matrix_of_a_rig_looks_up_what_the_rig_does(scene):
    rig, wall = scene
    depth = ws.render_depth(rig, wall)
    uv, lit = Warper(rig).lookup(depth)
    uv_direct, lit_direct = Warper(
        DirectCalibration.from_matrix(DirectMatrix.from_rig(rig)), camera_size=CAMERA
    ).lookup(depth)
    both = _interior(lit & lit_direct)
    assert both.sum() > 500
    assert (lit != lit_direct).mean() <= 0.002  # only edge pixels may flip
    error = np.abs(uv - uv_direct)[both].max()
    assert error < 0.01, f"max |Δuv| {error:.2e} px"
