"""``prr3jax`` and ``python -m prr3jax``: the command line of :mod:`prr3jax.cli`.

:func:`main` installs its Ctrl-C handler before anything imports JAX (``import prr3jax`` does
not), so an interrupt during start-up, which takes seconds, ends with one line and status 130
instead of a traceback. :func:`prr3jax.cli.main.entry` then installs the command's own handler.
The command layer is imported here, inside :func:`main`, for that reason only.

Before JAX starts, :func:`main` also turns on XLA:CPU's multi-output fusion
(:data:`XLA_CPU_OPTIONS`) unless ``XLA_FLAGS`` already sets ``--xla_backend_extra_options``: the
gradient of the loads then compiles in about half the time and runs about 1.4x faster
(benchmarks/NOTES.md, issue 33). It is process-wide and read once, so only this entry sets it;
``track`` runs without it, because XLA aborts while compiling a vmapped forward simulation with
it (NOTES.md). The library never sets it: API users set ``XLA_FLAGS`` themselves
(docs/guide.md, "Compiled programs and the cache").
"""

import os
import signal
import sys


def _interrupted_at_start(signum, frame):
    os.write(2, b"prr3jax: interrupted; nothing written, earlier results left as they were\n")
    os._exit(130)


#: What the commands add to ``XLA_FLAGS`` (XLA:CPU's multi-output fusion).
XLA_CPU_OPTIONS = "--xla_backend_extra_options=xla_cpu_use_multi_output_fusion"
#: Commands that run without it.
WITHOUT_MULTI_OUTPUT_FUSION = ("track",)


def _set_xla_flags(argv: list[str]) -> None:
    """Add :data:`XLA_CPU_OPTIONS` to ``XLA_FLAGS`` for the command in ``argv`` (before JAX starts)."""
    flags = os.environ.get("XLA_FLAGS", "")
    command = next((a for a in argv if not a.startswith("-")), None)
    if "xla_backend_extra_options" in flags or command in WITHOUT_MULTI_OUTPUT_FUSION:
        return
    os.environ["XLA_FLAGS"] = f"{flags} {XLA_CPU_OPTIONS}".strip()


def main() -> None:
    try:
        signal.signal(signal.SIGINT, _interrupted_at_start)
    except ValueError:  # not the main thread
        pass
    _set_xla_flags(sys.argv[1:])
    from prr3jax.cli.main import entry  # after the handler: this imports JAX

    entry()


if __name__ == "__main__":
    main()
