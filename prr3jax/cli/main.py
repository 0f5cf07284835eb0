"""The ``prr3jax`` command line: ``prr3jax simulate`` reproduces the paper's Figs. 2-13.

Each command is a module of :mod:`prr3jax.cli` with an ``add_<name>_parser(subparsers)`` that sets
``func(args) -> int`` (its ``run_<name>``); :func:`build_parser` puts them together, add another
the same way. This module runs them: float64, the persistent compilation cache, warnings as one
line, errors as exit statuses, and Ctrl-C. Exit status: 0 success, 1 internal error, 2 user error
(bad option, parameters file, unreachable motion, unwritable output), 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback
import warnings

import jax

from ..core.compiled import default_cache_dir, enable_compilation_cache
from ..core.errors import UserError
from .files import discard_staging, installed_outputs
from .identify import add_identify_parser
from .loadmap import add_loadmap_parser
from .optimize import add_optimize_parser
from .options import EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_USAGE
from .simulate import add_simulate_parser
from .track import add_track_parser

__all__ = [
    "build_parser",
    "main",
    "entry",
    "exit_process",
    "NO_CACHE_ENV",
    "compilation_cache_dir",
    "use_compilation_cache",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="prr3jax",
        description="Joint forces of the 3-PRR planar parallel robot (Staicu), in JAX.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_simulate_parser(subparsers)
    add_loadmap_parser(subparsers)
    add_optimize_parser(subparsers)
    add_identify_parser(subparsers)
    add_track_parser(subparsers)
    return parser


#: Set (to anything but "" or "0") to run the commands without the persistent compilation cache.
NO_CACHE_ENV = "PRR3JAX_NO_CACHE"


def compilation_cache_dir() -> str | None:
    """The commands' folder for JAX's persistent compilation cache (``default_cache_dir`` of
    :mod:`prr3jax.core.compiled`); None when ``PRR3JAX_NO_CACHE`` is set."""
    if os.environ.get(NO_CACHE_ENV, "") not in ("", "0"):
        return None
    return default_cache_dir()


def use_compilation_cache() -> None:
    """Compiled programs persist between runs of a command (a repeated run skips XLA compilation),
    by :func:`~prr3jax.enable_compilation_cache`. Only the commands do this, never the library at
    import; a cache folder already configured (``JAX_COMPILATION_CACHE_DIR``, e.g. by a test
    session) is kept, and a folder that cannot be made just means no cache."""
    if compilation_cache_dir() is not None:
        enable_compilation_cache()


def main(argv=None) -> int:
    """Entry point of ``prr3jax`` and ``python -m prr3jax``; returns the exit status.

    While a command runs, SIGINT (Ctrl-C) ends the process at once with status 130 and one line
    on stderr that says whether the output was already in place (:func:`_interrupted`); a
    ``KeyboardInterrupt`` raised otherwise gets the same line and status. The SIGINT handler
    that was there before is put back on return."""
    return _main(argv, restore_handler=True)


def _main(argv, restore_handler: bool) -> int:
    """:func:`main`; with ``restore_handler=False`` (:func:`entry`, which exits right after) the
    command's SIGINT handler stays, so a Ctrl-C after the output is in place still says so."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed by argparse
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for run.json
    jax.config.update("jax_enable_x64", True)
    use_compilation_cache()
    prefix = f"prr3jax {args.command}"
    start = len(installed_outputs())
    previous = _catch_interrupts(prefix, start)
    try:
        with warnings.catch_warnings():
            if not args.debug:  # one line per warning, without the source location
                warnings.showwarning = lambda message, *_, **__: print(
                    f"{prefix}: warning: {message}", file=sys.stderr
                )
            return args.func(args)
    except UserError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"{prefix}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(_interrupted(prefix, start), file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        if args.debug:
            raise
        print(f"{prefix}: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        print(f"{prefix}: rerun with --debug for the traceback", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        if restore_handler and previous is not None:
            signal.signal(signal.SIGINT, previous)


def _interrupted(prefix: str, start: int) -> str:
    """The one line for an interrupt: what is on disk now (outputs are put in place whole)."""
    written = installed_outputs()[start:]
    if written:
        where = ", ".join(f"{_relpath(p)}/" for p in written)
        return (
            f"{prefix}: interrupted after the output was written: {where} holds this run's complete results"
        )
    return f"{prefix}: interrupted; nothing written, earlier results left as they were"


def _relpath(path) -> str:
    try:
        return os.path.relpath(path)
    except (OSError, ValueError):
        return str(path)


def _catch_interrupts(prefix: str, start: int):
    """Make SIGINT end the process with :func:`_interrupted`'s line and status 130 right away
    (staging folders removed, no ``KeyboardInterrupt`` unwinding through JAX, no interpreter
    shutdown, which could crash or print tracebacks while XLA threads run). Returns the previous
    handler, or None where handlers cannot be set (not the main thread)."""

    def handler(signum, frame):
        discard_staging()
        exit_process(EXIT_INTERRUPTED, _interrupted(prefix, start))

    try:
        return signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread
        return None


def exit_process(code: int, line: str | None = None) -> None:
    """Flush, write ``line`` to stderr, and end the process without the interpreter's shutdown."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BaseException:  # a write interrupted by this very signal; its text may be cut
            pass
    if line is not None:
        os.write(2, (line + "\n").encode(errors="replace"))
    os._exit(code)


def entry() -> None:
    """The console script ``prr3jax`` and ``python -m prr3jax``: :func:`main`, then exit at once
    (JAX's exit handlers are skipped, so a late Ctrl-C cannot print a traceback from them). The
    command's SIGINT handler stays until the exit: put back, the start-up one would report
    "nothing written" for a Ctrl-C that comes after the output was put in place."""
    try:
        code = _main(None, restore_handler=False)
    except KeyboardInterrupt:  # before main's handler was set
        exit_process(
            EXIT_INTERRUPTED, "prr3jax: interrupted; nothing written, earlier results left as they were"
        )
    exit_process(code)
