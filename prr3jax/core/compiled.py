"""Compiled public entry points: the checks at the Python boundary, the computation jitted.

:func:`entry` wraps a public routine so that an eager call runs its argument checks in Python
(errors name the argument, as before) and then one module-level ``jax.jit`` of the unchanged
routine, with the non-array options (``method``, tolerances, iteration counts) static. The first
call of each argument shape and option set traces and compiles (about 0.3-1 s on a CPU for the
dynamics); later calls reuse the compiled program. Under a user's ``jit``, ``vmap`` or ``grad``
the nested ``jit`` is inlined, so wrapping costs nothing there. The unjitted routine stays
available as ``f.__wrapped__``.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable

import jax

__all__ = ["entry"]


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
