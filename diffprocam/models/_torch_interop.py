"""Torch tensors in and out of JAX without copies, through DLPack.

A CPU torch tensor and a JAX array on the CPU can share one buffer: DLPack hands over the pointer,
shape, strides and dtype, and the receiver wraps the same memory (no copy; the JAX array keeps the
tensor alive). So a segmentation model's masks, or a depth image that a torch pipeline produced, enter
the warp and the models at no cost. A tensor that requires grad is detached first (JAX does not take
part in torch's autograd); tensors on another device than the CPU are refused, because the JAX
arrays here live on the CPU. torch itself is never imported unless :func:`to_torch` is called.
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array


def is_torch_tensor(x) -> bool:
    """Whether ``x`` is a torch tensor (without importing torch)."""
    return type(x).__module__.startswith("torch") and hasattr(x, "__dlpack__")


def from_torch(x) -> Array:
    """A JAX array on the same buffer as the CPU torch tensor ``x`` (zero-copy, DLPack).

    **Raises:** ``ValueError`` for a tensor on another device than the CPU.
    """
    if x.device.type != "cpu":
        raise ValueError(f"tensor: expected a CPU torch tensor, got one on {x.device}; call .cpu() first")
    if x.requires_grad:
        x = x.detach()
    return jax.dlpack.from_dlpack(x)


def to_torch(x: Array):
    """A torch tensor on the same buffer as the JAX array ``x`` (zero-copy, DLPack)."""
    import torch

    return torch.from_dlpack(x)


def as_jax_array(x, dtype=None) -> Array:
    """``x`` as a JAX array: a CPU torch tensor without a copy (:func:`from_torch`), anything else through
    ``jnp.asarray``. A ``dtype`` other than the tensor's converts (which copies)."""
    array = from_torch(x) if is_torch_tensor(x) else jnp.asarray(x)
    return array if dtype is None or array.dtype == dtype else array.astype(dtype)


def as_numpy_array(x):
    """``x`` as a numpy array: a CPU torch tensor through DLPack without a copy (detached first), anything
    else through ``np.asarray`` — for the numpy paths (the warp's rasteriser, OpenCV)."""
    import numpy as np

    if is_torch_tensor(x):
        if x.device.type != "cpu":
            raise ValueError(f"tensor: expected a CPU torch tensor, got one on {x.device}; call .cpu() first")
        return np.from_dlpack(x.detach())
    return np.asarray(x)
