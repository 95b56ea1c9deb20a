"""Test configuration: float64, strict promotion, single-threaded BLAS, the shared data folder."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# Idle OpenMP workers sleep instead of spinning, as in the runtime: torch, imported below, starts the
# OpenMP runtime before the runtime could say so, and spinning workers starve the warp's threads.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
# No persistent compilation cache in the tests or the processes they start (the CLI turns it on unless
# this says ""): every run compiles what it runs, so a test cannot pass on programs a stale cache holds.
os.environ["JAX_COMPILATION_CACHE_DIR"] = ""

import gc
import pathlib

import jax
import pytest
from hypothesis import settings

# CI runs the same examples every time (a failure there is reproducible); local runs explore new ones.
settings.register_profile("ci", derandomize=True, deadline=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # the [torch] extra is optional
    pass

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _memory_mappings() -> tuple[int, int] | None:
    """This process's memory mappings and the kernel's limit on them, where Linux says."""
    try:
        with open("/proc/self/maps") as maps:
            count = sum(1 for _ in maps)
        return count, int(pathlib.Path("/proc/sys/vm/max_map_count").read_text())
    except OSError:
        return None


@pytest.fixture(autouse=True, scope="module")
def _compiled_programs_stay_within_the_mapping_limit():
    """Drops JAX's compiled programs after a test module once they hold a quarter of the process's memory
    mappings. Each XLA CPU executable keeps about three mappings for as long as a cache holds it; the suite
    compiles some 20 000 programs in one process, which is past the kernel's default limit of 65 530, and
    XLA then dies of a failed ``mmap`` (a segmentation fault in whichever test compiles next). A program
    the library still needs is compiled again on its next call."""
    yield
    mappings = _memory_mappings()
    if mappings is not None and mappings[0] > mappings[1] // 4:
        jax.clear_caches()
        gc.collect()


def data_dir() -> pathlib.Path:
    return pathlib.Path(os.environ.get("DIFFPROCAM_DATA", ROOT.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> pathlib.Path:
    """The real-data folder (``DIFFPROCAM_DATA``, default ``../shared/data``); skips when absent."""
    path = data_dir().resolve()  # absolute: tests link to it from temporary folders
    if not path.is_dir():
        pytest.skip(f"shared data not found at {path} (set DIFFPROCAM_DATA to the shared/data folder)")
    return path


@pytest.fixture(scope="session")
def ros():
    """``rospy`` with a real ROS 1 master and this process's client node (one per session: rospy allows
    one node per process); skips with the reason where ROS 1 cannot be installed."""
    from runtime_fakes import ros_session

    yield from ros_session()
