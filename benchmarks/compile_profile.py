"""A pytest plugin for ``benchmarks/suite.py --compile-profile``: the seconds JAX spends tracing,
lowering and compiling (XLA) in each test process, in total and per test.

Loaded with ``-p compile_profile`` (``benchmarks/`` on ``PYTHONPATH``), it listens to JAX's
compile events (``jax.monitoring``) and, at the end of the session, writes one JSON file per
pytest process (each xdist worker) into ``$PRR3JAX_COMPILE_PROFILE``. Processes the tests start
themselves (command-line runs, notebooks, benchmark scripts) are not counted.
"""

from __future__ import annotations

import collections
import json
import os
import time

import jax.monitoring
import pytest

EVENTS = {
    "/jax/core/compile/backend_compile_duration": "compile",
    "/jax/core/compile/jaxpr_trace_duration": "trace",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
    "/jax/compilation_cache/cache_retrieval_time_sec": "cache_read",
}
#: Upper edges (s) of the histogram of XLA compile times.
EDGES = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, float("inf"))

_totals: collections.Counter = collections.Counter()
_counts: collections.Counter = collections.Counter()
_histogram = [0] * len(EDGES)
_current = {"compile": 0.0, "programs": 0}
_per_test: dict[str, tuple[float, float, int]] = {}
_start = time.perf_counter()


def _listen(event: str, duration: float, **_) -> None:
    name = EVENTS.get(event)
    if name is None:
        return
    _totals[name] += duration
    _counts[name] += 1
    if name == "compile":
        _histogram[next(k for k, edge in enumerate(EDGES) if duration < edge)] += 1
        _current["compile"] += duration
        _current["programs"] += 1


jax.monitoring.register_event_duration_secs_listener(_listen)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _current.update(compile=0.0, programs=0)
    t0 = time.perf_counter()
    yield
    _per_test[item.nodeid] = (time.perf_counter() - t0, _current["compile"], _current["programs"])


def pytest_sessionfinish(session):
    folder = os.environ.get("PRR3JAX_COMPILE_PROFILE")
    if not folder or not _per_test:  # not asked, or the xdist controller (it runs no test)
        return
    os.makedirs(folder, exist_ok=True)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    record = {
        "wall": time.perf_counter() - _start,
        "seconds": dict(_totals),
        "counts": dict(_counts),
        "histogram": dict(zip(map(str, EDGES), _histogram, strict=True)),
        "tests": _per_test,
    }
    with open(os.path.join(folder, f"{worker}.json"), "w") as f:
        json.dump(record, f)
