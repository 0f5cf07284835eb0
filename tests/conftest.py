"""Strict numerics for the test suite only (never at library import): float64 on."""

import os

import jax

# The commands (cli.main, in-process or in subprocesses, which inherit the environment) would
# otherwise fill the user's ~/.cache/prr3jax; a JAX_COMPILATION_CACHE_DIR set for the session
# still applies.
os.environ.setdefault("PRR3JAX_NO_CACHE", "1")

jax.config.update("jax_enable_x64", True)
