"""``python -m prr3jax``: the command line of :mod:`prr3jax.cli`."""

import sys

from .cli import main

sys.exit(main())
