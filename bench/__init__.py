"""Benchmarks (``make bench``). Importing the package sets the measurement environment once, before any
benchmark module imports jax or numpy: single-threaded BLAS (multi-threaded LAPACK on busy cores makes
timings swing widely), passive OpenMP workers, float64 for the fitting paths, and the persistent
compilation cache so compile time is paid once."""

import os
import pathlib

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# As the runtime does (runtime/__init__.py): OpenMP workers sleep when idle instead of spinning on
# the cores that OpenCV's and XLA's threads need next.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR", str(pathlib.Path(__file__).resolve().parent.parent / ".cache" / "jax")
)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # the [torch] extra is optional
    pass
