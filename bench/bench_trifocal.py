"""Trifocal fits and transfer: ``fit_trifocal`` (linear, algebraic, Gold Standard, RANSAC) and ``transfer_point``.

Method: the cube scene (``experiments/trifocal_scene.cube_scene``: f = 2500 px, 1800×1200,
1.4 m from a 40 cm cube), 20 points with σ = 1 px for the three estimators; 60 points with 5 % gross
outliers for the robust Gold Standard (RANSAC + refit); 10 000 point transfers through a fixed tensor,
jitted. No OpenCV equivalent (OpenCV has no trifocal tensor). Median of 7 after one warm-up; the
warm-up (compile, or a cache load with ``JAX_COMPILATION_CACHE_DIR``) is reported in the note.
"""

import time

import jax

from diffprocam.fit import fit_trifocal  # noqa: E402
from diffprocam.models._trifocal import transfer_point, trifocal_from_cameras  # noqa: E402
from experiments.trifocal_scene import cube_scene  # noqa: E402

from .timing import median_ms  # noqa: E402


def _case(name, fn, note=""):
    start = time.perf_counter()
    fn()
    warmup_ms = (time.perf_counter() - start) * 1e3
    return {
        "case": name,
        "median_ms": median_ms(fn, warmup=0),
        "baseline": None,
        "baseline_ms": None,
        "note": f"{note}first call {warmup_ms:.0f} ms".strip(),
    }


def run() -> list[dict]:
    _, _, _, x = cube_scene(n=20, sigma=1.0, seed=0)
    rows = [
        _case(f"trifocal {method}, 20 points", lambda m=method: fit_trifocal(*x, method=m, robust=False))
        for method in ("linear", "algebraic", "gold")
    ]
    _, _, _, x60 = cube_scene(n=60, sigma=0.5, seed=1)
    x60 = x60.copy()
    x60[1, :3] += 40.0
    rows.append(
        _case("trifocal gold + RANSAC, 60 points, 5 % outliers", lambda: fit_trifocal(*x60, robust=True))
    )
    P, _, _, x_many = cube_scene(n=10_000, sigma=0.0, seed=2)
    T = trifocal_from_cameras(*P)
    transfer = jax.jit(transfer_point)
    rows.append(
        _case(
            "transfer_point, 10 000 points", lambda: transfer(T, x_many[0], x_many[1])[0].block_until_ready()
        )
    )
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
