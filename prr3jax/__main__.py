"""``prr3jax`` and ``python -m prr3jax``: the command line of :mod:`prr3jax.cli`.

:func:`main` installs its Ctrl-C handler before anything imports JAX (``import prr3jax`` does
not), so an interrupt during start-up, which takes seconds, ends with one line and status 130
instead of a traceback. :func:`prr3jax.cli.main.entry` then installs the command's own handler.
The command layer is imported here, inside :func:`main`, for that reason only.
"""

import os
import signal


def _interrupted_at_start(signum, frame):
    os.write(2, b"prr3jax: interrupted; nothing written, earlier results left as they were\n")
    os._exit(130)


def main() -> None:
    try:
        signal.signal(signal.SIGINT, _interrupted_at_start)
    except ValueError:  # not the main thread
        pass
    from prr3jax.cli.main import entry  # after the handler: this imports JAX

    entry()


if __name__ == "__main__":
    main()
