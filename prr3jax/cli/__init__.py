"""The command line: one module per command, the options they share, every file format (TOML
parameters, motion CSV, loads CSV/NPZ, run records), atomic output and the figures.

Imports from :mod:`prr3jax.core` and :mod:`prr3jax.analysis`; nothing below imports from here."""
