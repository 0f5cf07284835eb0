"""Work split among the processes of ``jax.distributed`` (several hosts), and its assembly.

JAX runs on several hosts as one process per host (or per accelerator), each started with the
same program and joined by :func:`jax.distributed.initialize`; ``jax.process_count()`` is then
above 1, ``jax.local_devices()`` are a process's own devices and ``jax.devices()`` everyone's.
The host-side drivers of prr3jax (the chunked maps :func:`~prr3jax.load_map`,
:func:`~prr3jax.peak_map`, :func:`~prr3jax.dynamic_envelope` and the design
:func:`~prr3jax.sweep`) then split their work: the items (chunks of the grid, batches of
designs) are cut into ``jax.process_count()`` contiguous shares by :func:`process_share`, each
process evaluates its share on its own devices, and :func:`gather_shares` concatenates the shares
in process order on **every** process (one all-gather over the processes, so each returns the
whole result). Every process must make the same calls with the same arguments, in the same order,
as JAX's multi-controller model asks; a process whose share is empty still takes part in the
gather.

The shares are whole chunks (whole batches) of the one-process layout, so every point is
computed by the same compiled program on the same inputs as on one process: the assembled result
is bit-identical to the one-process result (``tests/analysis/test_distributed.py`` checks it on two
processes over loopback). The gather moves raw bytes, so no value is converted or rounded.
"""

from __future__ import annotations

import math

import jax
import numpy as np

__all__ = ["process_share", "gather_shares", "split_devices"]


def process_share(count: int, process: int | None = None, processes: int | None = None) -> range:
    """The items of ``range(count)`` that ``process`` (default: this one) evaluates, out of
    ``processes`` (default: ``jax.process_count()``): contiguous, in process order, as even as
    possible (the first ``count % processes`` processes take one item more; a share may be empty)."""
    processes = jax.process_count() if processes is None else processes
    process = jax.process_index() if process is None else process
    base, extra = divmod(count, processes)
    start = process * base + min(process, extra)
    return range(start, start + base + (process < extra))


def split_devices(devices) -> tuple[list, bool]:
    """``(this process's devices, whether the work is split among the processes)``.

    ``None`` stands for ``jax.devices()``: every process's devices, so the work is split when
    there are several processes. A list of this process's devices only (e.g.
    ``jax.local_devices()``) keeps the work on this process. A list with other processes'
    devices splits it and must name devices of every process (the assembly is a collective
    over all of them)."""
    if devices is None:
        return jax.local_devices(), jax.process_count() > 1
    devices = list(devices)
    if not all(isinstance(d, jax.Device) for d in devices):
        raise ValueError(f"devices: expected a sequence of jax devices, got {devices!r}")
    owners = {d.process_index for d in devices}
    if owners <= {jax.process_index()}:
        return devices, False
    missing = sorted(set(range(jax.process_count())) - owners)
    if missing:
        raise ValueError(
            f"devices: has devices of other processes but none of process(es) {missing}; pass "
            "jax.devices() to split the work among every process, or this process's own "
            "(jax.local_devices()) to compute it here alone"
        )
    return [d for d in devices if d.process_index == jax.process_index()], True


def gather_shares(tree, counts, axis: int = 0):
    """Concatenate, in process order, the shares held by the processes: ``tree`` is this
    process's pytree of NumPy arrays with ``counts[jax.process_index()]`` items along ``axis``,
    ``counts`` the item counts of every process (known to all of them, e.g. from
    :func:`process_share`). Returns the whole arrays (``sum(counts)`` items) on every process.

    A collective: every process calls it with the same structure, dtypes and trailing shapes.
    The leaves travel as raw bytes in one all-gather (any dtype, bits unchanged)."""
    from jax.experimental import multihost_utils

    leaves, treedef = jax.tree.flatten(tree)
    rows = [np.ascontiguousarray(np.moveaxis(np.asarray(a), axis, 0)) for a in leaves]
    n = counts[jax.process_index()]
    if any(r.shape[0] != n for r in rows):
        raise ValueError(f"gather_shares: expected {n} items along axis {axis} in every leaf")
    widths = [math.prod(r.shape[1:]) * r.dtype.itemsize for r in rows]
    packed = np.zeros((max(counts), sum(widths)), np.uint8)  # padded to the largest share
    if n:
        packed[:n] = np.concatenate([r.reshape(n, -1).view(np.uint8) for r in rows], axis=1)
    every = np.asarray(multihost_utils.process_allgather(packed, tiled=False))
    whole = np.concatenate([every[p, :c] for p, c in enumerate(counts)], axis=0)
    out, col = [], 0
    for r, w in zip(rows, widths, strict=True):
        piece = np.ascontiguousarray(whole[:, col : col + w]).view(r.dtype).reshape((-1,) + r.shape[1:])
        out.append(np.moveaxis(piece, 0, axis))
        col += w
    return jax.tree.unflatten(treedef, out)
