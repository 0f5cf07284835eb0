"""A line before a long compilation, and the seconds it has taken while it runs.

A command's first run compiles its programs (a minute or two for ``track``'s forward dynamics on a
2-core CPU) and later runs load them from the persistent compilation cache. :func:`compiling`
says so a second into the first run's wait, with an estimate, and counts the seconds in a
terminal; on a later run it says nothing unless the wait outlasts :data:`QUIET_S` (options that
change the shapes compile again). A marker in the cache folder (``prr3jax-runs/``; JAX's cache ignores
it) records that a command's stage has compiled with this cache, this JAX and this prr3jax.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time

import jax

from .. import __version__

__all__ = ["QUIET_S", "compiling", "first_run"]

#: A later run's compilation (new shapes) is announced only once it has taken this long (s).
QUIET_S = 5.0
#: A first run's, once it has taken this long: an error found before the compilation (a bad
#: option or file) stays the one line it is.
FIRST_S = 1.0


def _cache_folder() -> str | None:
    """The persistent compilation cache's folder JAX uses now (None: no cache)."""
    return jax.config.jax_compilation_cache_dir or None


def _marker(command: str, stage: str) -> str | None:
    """The marker file of ``command``'s ``stage`` in the active cache folder; None without a cache."""
    folder = _cache_folder()
    if not folder:
        return None
    name = f"{command}.{stage.replace(' ', '-')}.prr3jax-{__version__}.jax-{jax.__version__}"
    return os.path.join(folder, "prr3jax-runs", name)


def first_run(command: str, stage: str) -> bool:
    """Whether ``command``'s ``stage`` has not yet compiled with the active cache (always True
    without one)."""
    marker = _marker(command, stage)
    return marker is None or not os.path.exists(marker)


def _estimate(seconds: float) -> str:
    return f"about {seconds:.0f} s" if seconds < 90 else f"about {seconds / 60:.0f} min"


@contextlib.contextmanager
def compiling(command: str, stage: str, seconds: float, *, enable: bool | None = None, stream=None):
    """While the block compiles ``stage`` (e.g. "the forward dynamics") of ``command``: on a first
    run print ``prr3jax COMMAND: compiling STAGE (first run only, about N s on a 2-core CPU; later
    runs use the cache)`` once the block outlasts :data:`FIRST_S`, on a later run a line saying it
    compiles again for new shapes (or loads from the cache) once it outlasts :data:`QUIET_S`; in
    a terminal the line then counts the seconds. A block that ends without an error marks the
    stage compiled. ``enable=False`` prints nothing."""
    stream = sys.stderr if stream is None else stream
    first = first_run(command, stage)
    cache = _cache_folder()
    if cache is None:
        note = f"{_estimate(seconds)} on a 2-core CPU; the compilation cache is off"
    elif first:
        note = f"first run only, {_estimate(seconds)} on a 2-core CPU; later runs use the cache"
    else:
        note = None
    line = f"prr3jax {command}: compiling {stage} ({note})"
    if note is None:
        line = (
            f"prr3jax {command}: {stage}: compiling for new shapes or options, or loading from the "
            f"cache ({_estimate(seconds)} at most)"
        )
    terminal = bool(getattr(stream, "isatty", None) and stream.isatty())
    start, done, shown = time.monotonic(), threading.Event(), threading.Event()

    def show():
        if enable is False or done.wait(FIRST_S if first or cache is None else QUIET_S):
            return
        shown.set()
        if not terminal:
            print(line, file=stream, flush=True)
            return
        while True:
            print(f"\r{line} {time.monotonic() - start:.0f} s", end="", file=stream, flush=True)
            if done.wait(1.0):
                break
        print(f"\r{line} {time.monotonic() - start:.0f} s, done", file=stream, flush=True)

    ticker = threading.Thread(target=show, daemon=True)
    ticker.start()
    try:
        yield
    finally:
        done.set()
        ticker.join()
    marker = _marker(command, stage)
    if marker is not None and first:
        with contextlib.suppress(OSError):
            os.makedirs(os.path.dirname(marker), exist_ok=True)
            with open(marker, "w") as f:
                f.write(f"{time.monotonic() - start:.1f} s\n")
