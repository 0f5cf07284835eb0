"""Gradients of load objectives over batches of poses larger than the cache.

``jax.grad`` of an objective over ``N`` poses runs its reverse pass over all ``N`` poses at once,
and XLA:CPU materialises each intermediate of that pass as an ``N``-long array (its kernels move
about 15 kB per pose in float64 for ``sum(f10**2)``, against 4 kB for the forward pass). From
about 10^5 poses on those arrays fall out of cache, and memory grows with ``N``.
:func:`summed_value_and_grad` computes the same value and gradient chunk by chunk (gradient
accumulation): one compiled ``jax.value_and_grad`` per chunk shape, run on successive slices of
the batch, the values and gradients summed on the device. Memory is then bounded by the chunk,
and each chunk's reverse pass stays in cache: 1.6-1.8x faster than ``jax.grad`` at 10^5 and 10^6
poses (``benchmarks/gradient.py``).

Given several ``devices`` (for example ``jax.local_devices()`` after
``jax.config.update("jax_num_cpu_devices", 2)`` at the start of the program, so that each CPU
core runs its own chunks), the chunks go to them in turn, each keeps its own sum, and the sums
are added on the first device: XLA:CPU keeps both cores busier this way than by splitting each
kernel between them (``benchmarks/NOTES.md``). Each device compiles the step once per chunk
shape, and the sum differs from that of one device by rounding (the order of the additions).

It is a host-side driver (a Python loop over chunks, like :func:`~prr3jax.load_map`): call it
outside ``jax.jit``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..core.checks import check_devices, positive_count
from ..core.motion import PlatformMotion
from ..core.progress import progress as progress_bar

__all__ = ["summed_value_and_grad", "GRADIENT_CHUNK"]

#: Poses per chunk: 16 384 poses keep a chunk's reverse pass in cache (measured best of 4 096 -
#: 32 768 at 10^5 poses on the 2-core CI machine; benchmarks/NOTES.md).
GRADIENT_CHUNK = 16_384


def _scalar_objective(objective: Callable) -> Callable:
    """``objective``, checked once per trace to return a real scalar."""

    def checked(params, batch):
        out = objective(params, batch)
        if not hasattr(out, "shape") or out.shape != () or not jnp.issubdtype(out.dtype, jnp.floating):
            raise ValueError(
                "objective: must return a real scalar (a sum over the poses), got "
                + (f"shape {out.shape}, dtype {out.dtype}" if hasattr(out, "shape") else type(out).__name__)
            )
        return out

    return jax.jit(jax.value_and_grad(checked))


# compiled once per objective object (the cache holds the last 32 objectives and their closures)
_compiled = functools.lru_cache(maxsize=32)(_scalar_objective)


@jax.jit
def _add(total, value_and_grad):
    return jax.tree.map(jnp.add, total, value_and_grad)


def _check_batch(batch) -> int:
    """The number of poses ``N`` shared by the leaves of ``batch``, or an error naming the leaf."""
    leaves = jax.tree_util.tree_leaves_with_path(batch, is_leaf=lambda x: x is None)
    if not leaves:
        raise ValueError(f"batch: expected arrays with a leading pose axis, got {batch!r}")
    lengths = {}
    for path, leaf in leaves:
        name = "batch" + jax.tree_util.keystr(path)
        if leaf is None:
            raise ValueError(f"{name}: is None; expected an array with a leading pose axis")
        shape = tuple(jnp.shape(leaf))
        if isinstance(batch, PlatformMotion) and (len(shape) < 2 or shape[-1] != 3):
            raise ValueError(f"{name}: expected shape (N, ..., 3), one row per pose, got {shape}")
        if not shape:
            raise ValueError(f"{name}: expected a leading pose axis, got a scalar")
        lengths[name] = shape[0]
    if len(set(lengths.values())) != 1:
        raise ValueError(
            f"batch: every array must have the same number of poses (leading axis), got {lengths}"
        )
    (n,) = set(lengths.values())
    if n == 0:
        raise ValueError("batch: no poses (N = 0)")
    return n


def summed_value_and_grad(
    objective: Callable[[Any, Any], jax.Array],
    params,
    batch,
    *,
    chunk_size: int = GRADIENT_CHUNK,
    devices: Sequence[jax.Device] | None = None,
    progress: bool | None = None,
) -> tuple[jax.Array, Any]:
    """``jax.value_and_grad(objective)(params, batch)``, evaluated ``chunk_size`` poses at a time.

    ``objective(params, batch)`` returns a scalar that is a **sum over the poses** of ``batch``
    (e.g. ``jnp.sum(prr3jax.inverse_dynamics(params, motion).actuator ** 2)``), so that its value
    and gradient over the whole batch are the sums over the chunks; a mean is a sum divided by
    ``N``; a maximum is not a sum. ``batch`` is a :class:`~prr3jax.PlatformMotion` with ``(N, 3)``
    (or ``(N, ..., 3)``) arrays, or any pytree of arrays sharing the leading pose axis (e.g.
    ``(motion, wrench)``), sliced together. ``params`` is any pytree (usually a
    :class:`~prr3jax.RobotParams`); the gradient has its structure. At most two shapes are
    compiled (the chunk and the last, shorter one), once per ``objective`` object and device (an
    unhashable callable is compiled on every call). ``devices``, if given, take the chunks in
    turn and the result is on the first; by default the chunks run where the inputs are.
    ``progress`` shows a bar over the chunks (``None``: when there are several).
    """
    n = _check_batch(batch)
    size = positive_count(chunk_size)
    if size is None:
        raise ValueError(f"chunk_size: expected a positive integer, got {chunk_size!r}")
    chunk_size = size
    if not callable(objective):
        raise TypeError(f"objective: expected a function (params, batch) -> scalar, got {objective!r}")
    try:
        step = _compiled(objective)
    except TypeError:  # an unhashable callable: compiled for this call only
        step = _scalar_objective(objective)
    if devices is None:  # where the inputs are, as jax.value_and_grad would run
        targets, placed, source = [None], [params], batch
    else:
        targets = check_devices(devices)
        placed = [jax.device_put(params, d) for d in targets]
        # chunks are sliced on the host and copied to their device: a copy from device 0 would
        # wait behind the chunk running there and serialise the devices
        source = jax.tree.map(np.asarray, batch)
    totals = [None] * len(targets)
    starts = range(0, n, chunk_size)
    for k, start in enumerate(progress_bar(starts, total=len(starts), desc="gradient", enable=progress)):
        d = k % len(targets)
        chunk = jax.tree.map(lambda a, start=start: a[start : start + chunk_size], source)
        if targets[d] is not None:
            chunk = jax.device_put(chunk, targets[d])
        result = step(placed[d], chunk)  # dispatched asynchronously, summed on the device
        totals[d] = result if totals[d] is None else _add(totals[d], result)
    total = totals[0]
    for other in totals[1:]:
        if other is not None:
            total = _add(total, jax.device_put(other, targets[0]))
    return total
