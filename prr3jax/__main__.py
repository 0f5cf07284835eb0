"""``python -m prr3jax``: the command line of :mod:`prr3jax.cli`."""

from .cli import entry

entry()
