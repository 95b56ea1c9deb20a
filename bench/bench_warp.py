"""Forward warp: ``diffprocam.render.Warper`` (numba rasteriser on the CPU) against a numpy/OpenCV splat.

Method: a wall at 2 m with two boxes and a disc in front (depth discontinuities, shadows), a Kinect v2
depth camera (512×424, 70° field) or a 1920×1080 one, a lens-shifted projector 0.3 m to the side.
This depth is noise-free: almost every 2×2 block of the mesh is smooth enough to be drawn as one
quad. The noisy case adds the simulator's depth noise (``kinect_depth_sigma``, 6 mm at 2 m), as the
live source delivers: no block merges, so it measures the rasteriser quad by quad. The direct case
warps the same frame through the rig's ``diffprocam.direct/1`` matrix (report §4.3) and radial term.

Both warps run on the same frame, in turns (5 rounds of an untimed and 5 timed calls each: the
virtual machine's speed drifts), after a second of warm-up (compilation, then the machine under
load); the median of 25 calls each. Ours: JAX maps the depth pixels to the projector (camera and projector models with
distortion), the numba rasteriser z-buffers the depth mesh (two threads, one band of projector rows
each), ``cv2.remap`` samples the colour. The baseline is what one writes with numpy and OpenCV:
vectorised point transform (same model, distortion included), a 1-pixel z-buffered splat by
``np.minimum.at`` on packed ``(depth bits << 21) | index`` keys, then holes filled by a min filter
(``cv2.erode`` on the keys) the size of a projected depth pixel — a footprint splat, front-most wins —
and the point colours gathered.
"""

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from bench.timing import interleaved_median_ms
from diffprocam.io import DirectCalibration
from diffprocam.models import Camera, DirectMatrix, ProcamRig, Projector, RigidTransform, so3_exp
from diffprocam.render import Warper
from diffprocam.sim import kinect_depth_sigma


def rig_and_frame(camera_size, projector_size):
    """A procam rig and one depth frame + content image with occlusions, for the benchmarks."""
    w, h = camera_size
    f = 0.714 * w  # 70° horizontal field, like a Kinect v2
    camera = Camera(f, f, (w - 1) / 2, (h - 1) / 2, w, h, dist=[0.08, -0.12, 0.0, 0.0, 0.02])
    projector = Projector.from_throw_ratio(
        *projector_size, throw_ratio=1.1, lens_shift=(0.0, 0.5), dist=[0.03, 0, 0, 0, 0]
    )
    T_camera_projector = RigidTransform(so3_exp(jnp.array([0.06, -0.1, 0.0])), jnp.array([0.3, 0.24, 0.0]))
    rig = ProcamRig(camera, projector, T_camera_projector.inverse())
    u, v = np.meshgrid(np.arange(w) / w, np.arange(h) / h)
    depth = np.full((h, w), 2.0, np.float32)
    depth[(u > 0.15) & (u < 0.4) & (v > 0.3) & (v < 0.8)] = 1.4
    depth[(u > 0.6) & (u < 0.75) & (v > 0.2) & (v < 0.45)] = 1.7
    depth[(u - 0.5) ** 2 + ((v - 0.7) * h / w) ** 2 < 0.07**2] = 1.2
    depth[:3] = 0.0  # a few invalid rows, as real sensors have
    content = np.stack([255 * u, 255 * v, 128 + 100 * np.sin(20 * u)], -1).astype(np.uint8)
    return rig, depth, content


class SplatBaseline:
    """A careful numpy/OpenCV forward warp: z-buffered point splat with a min-filter footprint."""

    def __init__(self, rig: ProcamRig, footprint: int):
        cam, proj = rig.camera, rig.projector
        xy = np.asarray(cam.normalized_from_pixel(cam.pixel_grid()), np.float32)
        self.rx, self.ry = xy[..., 0].ravel(), xy[..., 1].ravel()
        self.R = np.asarray(rig.T_projector_camera.R, np.float32)
        self.t = np.asarray(rig.T_projector_camera.t, np.float32)
        self.K = [np.float32(v) for v in (proj.fx, proj.fy, proj.cx, proj.cy)]
        self.dist = [np.float32(v) for v in np.asarray(proj.dist)[:5]]
        self.size = proj.size
        self.kernel = np.ones((footprint, footprint), np.uint8)

    def __call__(self, depth, image):
        W, H = self.size
        d = depth.ravel()
        X, Y = self.rx * d, self.ry * d
        R, t = self.R, self.t
        Xp = R[0, 0] * X + R[0, 1] * Y + R[0, 2] * d + t[0]
        Yp = R[1, 0] * X + R[1, 1] * Y + R[1, 2] * d + t[1]
        Zp = R[2, 0] * X + R[2, 1] * Y + R[2, 2] * d + t[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x, y = Xp / Zp, Yp / Zp
        k1, k2, p1, p2, k3 = self.dist
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        fx, fy, cx, cy = self.K
        u = np.rint(fx * xd + cx)
        v = np.rint(fy * yd + cy)
        ok = (d > 0) & np.isfinite(d) & (Zp > 0) & (u >= 0) & (u < W) & (v >= 0) & (v < H)
        index = np.flatnonzero(ok)
        flat = v[ok].astype(np.int64) * W + u[ok].astype(np.int64)
        key = (Zp[ok].view(np.int32).astype(np.int64) << 21) | index
        empty = np.int64(1) << 52
        zbuffer = np.full(W * H, empty, np.int64)
        np.minimum.at(zbuffer, flat, key)
        keys = cv2.erode(
            zbuffer.astype(np.float64).reshape(H, W), self.kernel
        )  # keys < 2⁵³: exact in float64
        filled = keys < empty
        source = keys[filled].astype(np.int64) & ((1 << 21) - 1)
        out = np.zeros((H, W, 3), np.uint8)
        out[filled] = image.reshape(-1, 3)[source]
        return out


def direct_calibration(rig: ProcamRig) -> DirectCalibration:
    """The rig as a ``diffprocam.direct/1`` file holds it (:meth:`DirectMatrix.from_rig`: the report's
    ``M = K_p [R K_c⁻¹ | t]`` and the projector's radial distortion), its depth camera's distortion left
    out: the direct model takes undistorted depth."""
    camera = rig.camera
    pinhole = Camera(camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height)
    return DirectCalibration.from_matrix(
        DirectMatrix.from_rig(ProcamRig(pinhole, rig.projector, rig.T_projector_camera))
    )


def _case(camera_size, projector_size, name, noisy=False, direct=False) -> dict:
    rig, depth, content = rig_and_frame(camera_size, projector_size)
    if noisy:  # the simulator's sensor noise (what a live Kinect-like source delivers): no block merges
        sigma = np.asarray(kinect_depth_sigma(jnp.asarray(depth)))
        depth = np.where(depth > 0, depth + sigma * np.random.default_rng(0).normal(size=depth.shape), 0)
        depth = depth.astype(np.float32)
    warper = Warper(direct_calibration(rig), camera_size=camera_size) if direct else Warper(rig)
    baseline = SplatBaseline(rig, footprint=warper.cell)
    timed = interleaved_median_ms(
        {"ours": lambda: warper(depth, content), "base": lambda: baseline(depth, content)}
    )
    ours, base = timed["ours"], timed["base"]
    lit = warper.lookup(depth)[1].mean()
    return {
        "case": f"warp {name}",
        "median_ms": ours,
        "baseline": f"numpy/OpenCV z-buffer splat, {warper.cell}x{warper.cell} min-filter footprint",
        "baseline_ms": base,
        "note": f"{jax.devices()[0].platform}; {lit:.1%} of projector lit; cell {warper.cell}",
    }


def run() -> list[dict]:
    return [
        _case((512, 424), (1280, 800), "Kinect v2 depth 512x424 -> projector 1280x800"),
        _case((512, 424), (1280, 800), "same, with the simulator's sensor noise (6 mm at 2 m)", noisy=True),
        _case((512, 424), (1280, 800), "same, through a direct/1 matrix with a radial term", direct=True),
        _case((1920, 1080), (1920, 1080), "depth 1920x1080 -> projector 1920x1080"),
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
