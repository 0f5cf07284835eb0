"""The timing rule every benchmark script shares: the median wall time of repeated calls."""

from __future__ import annotations

import statistics
import time

import jax


def median_time(fn, repeats: int) -> float:
    """Median over ``repeats`` calls of ``fn()`` of its wall time in seconds (warm ``fn`` first:
    the first call of a jitted function compiles)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def in_turn(fn, params, chunks, devices):
    """A call of ``fn(params, chunk)`` on every chunk, the chunks handed to ``devices`` in turn
    (each device with its own copy of ``params``); it returns the list of results."""
    placed = [jax.device_put(params, d) for d in devices]
    chunks = [jax.device_put(c, devices[k % len(devices)]) for k, c in enumerate(chunks)]
    return lambda: [fn(placed[k % len(devices)], c) for k, c in enumerate(chunks)]
