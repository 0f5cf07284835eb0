"""The ``prr3jax`` console script. A module of its own, outside the package, so that Ctrl-C is
caught from the first moment: importing :mod:`prr3jax` imports JAX, which takes seconds, and an
interrupt there would otherwise end in a traceback (or hang). :func:`prr3jax.cli.main` then
installs its own handler for the run (see :func:`prr3jax.cli.entry`)."""

import os
import signal
import sys


def _interrupted_at_start(signum, frame):
    os.write(2, b"prr3jax: interrupted; nothing written, earlier results left as they were\n")
    os._exit(130)


def main() -> None:
    try:
        signal.signal(signal.SIGINT, _interrupted_at_start)
    except ValueError:  # not the main thread
        pass
    from prr3jax.cli import entry

    entry()


if __name__ == "__main__":
    sys.exit(main())
