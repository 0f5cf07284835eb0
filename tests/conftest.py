"""Test-session settings (never at library import): float64 on, XLA's quick compilation, and one
persistent compilation cache per test session.

Quick compilation (``JAX_DISABLE_MOST_OPTIMIZATIONS=1``: LLVM at optimisation level 0, no
expensive passes): the suite compiles several hundred programs and runs most of them on a few
hundred poses, so compiling is most of its time. The setting cuts a dynamics gradient's compile
by a quarter or more and runs it two to three times slower, which small shapes don't notice; it
holds for the processes the tests start too (they inherit the environment), so results compared
across processes come from the same compiler settings. ``JAX_DISABLE_MOST_OPTIMIZATIONS=0 python
-m pytest ...`` runs the suite with the compiler settings users get.

The cache is a temporary folder created by the session's first process (the controller under
pytest-xdist) and removed when that process's session ends. Its xdist workers, and the processes
the tests start (the benchmark scripts, ``python -m prr3jax``, the notebooks' kernels), inherit it
through the environment, so a program compiled by any of them is loaded, not compiled again, by
the others. Nothing is written to the user's home.
"""

import os
import shutil
import tempfile

os.environ.setdefault("JAX_DISABLE_MOST_OPTIMIZATIONS", "1")  # read when JAX is imported, just below

import jax  # noqa: E402
import pytest  # noqa: E402

# The commands (cli.main, in-process or in subprocesses, which inherit the environment) would
# otherwise fill the user's ~/.cache/prr3jax; a JAX_COMPILATION_CACHE_DIR set for the session
# still applies.
os.environ.setdefault("PRR3JAX_NO_CACHE", "1")

jax.config.update("jax_enable_x64", True)
# the same again, should a plugin have imported JAX before this file
_QUICK = os.environ["JAX_DISABLE_MOST_OPTIMIZATIONS"].strip().lower() in ("1", "y", "yes", "t", "true", "on")
jax.config.update("jax_disable_most_optimizations", _QUICK)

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
