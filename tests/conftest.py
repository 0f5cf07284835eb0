"""Strict numerics for the test suite only (never at library import): float64 on."""

import jax

jax.config.update("jax_enable_x64", True)
