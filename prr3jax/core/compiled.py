"""Compiled public entry points: the checks at the Python boundary, the computation jitted.

:func:`entry` wraps a public routine so that an eager call runs its argument checks in Python
(errors name the argument, as before) and then one module-level ``jax.jit`` of the unchanged
routine, with the non-array options (``method``, tolerances, iteration counts) static. The first
call of each argument shape and option set traces and compiles (about 0.3-1 s on a CPU for the
dynamics); later calls reuse the compiled program. Under a user's ``jit``, ``vmap`` or ``grad``
the nested ``jit`` is inlined, so wrapping costs nothing there. The unjitted routine stays
available as ``f.__wrapped__``.

:func:`enable_compilation_cache` keeps the compiled programs on disk, so that a new Python
session skips XLA compilation of the programs an earlier one compiled; it is off until called.
"""

from __future__ import annotations

import functools
import inspect
import os
import sys
from collections.abc import Callable

import jax

__all__ = ["entry", "enable_compilation_cache", "default_cache_dir"]


def default_cache_dir() -> str:
    """The folder of prr3jax's persistent compilation cache: ``$XDG_CACHE_HOME/prr3jax/...``
    (default ``~/.cache/prr3jax/jax-compilation-cache``) on Linux, ``~/Library/Caches/prr3jax/...``
    on macOS, ``%LOCALAPPDATA%\\prr3jax\\...`` on Windows."""
    home = os.path.expanduser("~")
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or os.path.join(home, "AppData", "Local")
    elif sys.platform == "darwin":
        base = os.path.join(home, "Library", "Caches")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache")
    return os.path.join(base, "prr3jax", "jax-compilation-cache")


def enable_compilation_cache(path: str | os.PathLike | None = None) -> str | None:
    """Turn on JAX's persistent compilation cache for this process: every program compiled from
    now on is kept in ``path`` (default :func:`default_cache_dir`, the folder the commands use),
    and a later process that compiles the same program loads it instead (a first gradient in
    about 0.5 s instead of a few seconds). Off by default; the library never turns it on itself.

    Without ``path``, a folder already configured (``JAX_COMPILATION_CACHE_DIR`` or
    ``jax.config``) is kept. Every program is cached, however quick to compile (the library's are
    many and small). Returns the folder, or None when it cannot be made (then nothing changes).
    """
    if path is None:
        path = jax.config.jax_compilation_cache_dir or default_cache_dir()
    path = os.fspath(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


def _hashable(value) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


def entry(*, static_argnames: tuple[str, ...] = (), **checks: Callable):
    """Decorator: ``checks`` map an argument name to a function that validates its value and
    returns it converted (e.g. to an array); ``static_argnames`` are the non-array options.

    All arguments are bound with their defaults (one compiled program per set of options,
    whether given or defaulted). A static option given as an array or tracer (e.g. a tolerance
    traced by an outer ``jit``) cannot key a compiled program: the routine then runs unjitted,
    as it would inline into the caller's trace anyway. New keyword options only need their name
    in ``static_argnames`` (non-array) or nothing (arrays and pytrees are traced).
    """

    def wrap(fn):
        signature = inspect.signature(fn)
        unknown = set(static_argnames) | set(checks)
        unknown -= set(signature.parameters)
        if unknown:  # a programming error in the library, caught at import
            raise TypeError(f"entry({fn.__name__}): no parameters {sorted(unknown)}")
        jitted = jax.jit(fn, static_argnames=static_argnames)

        @functools.wraps(fn)
        def call(*args, **kwargs):
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            arguments = bound.arguments
            for name, check in checks.items():
                arguments[name] = check(arguments[name])
            if not all(_hashable(arguments[name]) for name in static_argnames):
                return fn(*bound.args, **bound.kwargs)
            return jitted(*bound.args, **bound.kwargs)

        call._jitted = jitted  # for tests: jitted._cache_size() counts compiled programs
        return call

    return wrap
