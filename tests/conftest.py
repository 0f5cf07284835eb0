"""Test-session settings (never at library import): float64 on, and one persistent compilation
cache per test session.

The suite compiles with the settings users get (issue 34): XLA's default optimisation, so that
the agreement of the two methods, the power balance, chunked against unchunked maps, the
gradients against finite differences and the float32 bounds are checked on the programs users
run. Comparisons between two different programs hold to the rounding of each quantity, so they
pass under either setting: ``JAX_DISABLE_MOST_OPTIMIZATIONS=1 python -m pytest -q -n 2 --dist
loadfile`` runs XLA's quick compilation (LLVM at level 0) instead; the whole suite takes about as
long either way (benchmarks/NOTES.md, 2026-12-21), a single module compiling longer programs may
gain. The processes the tests start inherit the setting through the environment.

The cache is a temporary folder created by the session's first process (the controller under
pytest-xdist) and removed when that process's session ends. Its xdist workers, and the processes
the tests start (the benchmark scripts, ``python -m prr3jax``, the notebooks' kernels), inherit it
through the environment, so a program compiled by any of them is loaded, not compiled again, by
the others. Nothing is written to the user's home.
"""

import os
import shutil
import tempfile

import jax
import pytest

# The commands (cli.main, in-process or in subprocesses, which inherit the environment) would
# otherwise fill the user's ~/.cache/prr3jax; a JAX_COMPILATION_CACHE_DIR set for the session
# still applies.
os.environ.setdefault("PRR3JAX_NO_CACHE", "1")

jax.config.update("jax_enable_x64", True)

#: The session's cache folder, for its xdist workers (set by the process that created it).
SESSION_CACHE_ENV = "PRR3JAX_TEST_SESSION_CACHE"
if os.environ.get("PYTEST_XDIST_WORKER") and os.environ.get(SESSION_CACHE_ENV):
    _CACHE_DIR, _OWNS_CACHE = os.environ[SESSION_CACHE_ENV], False  # the controller's; it removes it
else:
    _CACHE_DIR, _OWNS_CACHE = tempfile.mkdtemp(prefix="prr3jax-test-jax-cache-"), True
_CACHE_ENV = {
    "JAX_COMPILATION_CACHE_DIR": _CACHE_DIR,
    # cache every program, however small or quick to compile: most of the suite's programs are
    # small, and start-up of a subprocess is where they add up
    "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
    "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0",
    SESSION_CACHE_ENV: _CACHE_DIR,
}
_SAVED_ENV = {name: os.environ.get(name) for name in _CACHE_ENV}
os.environ.update(_CACHE_ENV)
jax.config.update("jax_compilation_cache_dir", _CACHE_DIR)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def pytest_sessionfinish(session, exitstatus):
    for name, value in _SAVED_ENV.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    if _OWNS_CACHE:  # after the workers' sessions: xdist ends them before the controller's
        shutil.rmtree(_CACHE_DIR, ignore_errors=True)


# The longest files first (they start other processes: the notebooks' kernels, the benchmark
# scripts): under ``pytest -n 2 --dist loadfile`` one worker takes them while the other works
# through the rest, and the run ends on short files instead of one worker left with the notebooks.
# The session's compilation cache is shared either way, whichever process compiles a program first.
_FIRST = ("test_notebooks.py", "test_benchmarks.py")


def pytest_collection_modifyitems(session, config, items):
    # stable: the order within each group stays
    items.sort(key=lambda item: _FIRST.index(item.path.name) if item.path.name in _FIRST else len(_FIRST))


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Release the compiled programs of each test file when it ends (they stay in the persistent
    cache): a process holding every program of the suite segfaulted in a late XLA compile."""
    yield
    jax.clear_caches()
