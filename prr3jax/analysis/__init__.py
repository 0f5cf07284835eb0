"""What is computed from the core: workspace maps and the usable region, capability and
dexterity, the regressor and identification, forward dynamics and control, design sizing,
gradient accumulation, the multi-process split.

Imports from :mod:`prr3jax.core` only, never from :mod:`prr3jax.cli`."""
