"""Test configuration: float64, strict promotion, single-threaded BLAS, the shared data folder."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# Idle OpenMP workers sleep instead of spinning, as in the runtime: torch, imported below, starts the
# OpenMP runtime before the runtime could say so, and spinning workers starve the warp's threads.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
# No persistent compilation cache in the tests or the processes they start (the CLI turns it on unless
# this says ""): every run compiles what it runs, so a test cannot pass on programs a stale cache
# holds, and jaxlib 0.10.2 crashes (SIGSEGV or SIGABRT in the CPU executable's serialisation) when it
# writes cache entries in a process that has compiled a few thousand programs, as the suite's does.
os.environ["JAX_COMPILATION_CACHE_DIR"] = ""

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
