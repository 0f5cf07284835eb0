"""The command line: :mod:`~prr3jax.cli.main` (the parser, running a command, Ctrl-C), one module per
command (:mod:`~prr3jax.cli.simulate`, :mod:`~prr3jax.cli.loadmap`, :mod:`~prr3jax.cli.optimize`,
:mod:`~prr3jax.cli.identify`, :mod:`~prr3jax.cli.track`), the options they share
(:mod:`~prr3jax.cli.options`), every file format (:mod:`~prr3jax.cli.formats`: TOML parameters,
motion and measurement CSV, loads CSV/NPZ, run records), atomic output (:mod:`~prr3jax.cli.files`)
and the figures (:mod:`~prr3jax.cli.plots`).

Imports from :mod:`prr3jax.core` and :mod:`prr3jax.analysis`; nothing below imports from here."""
