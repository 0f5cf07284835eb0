"""The robot and the paper: parameters and defaults, motions, the leg, kinematics (eqs. 1-9), the
loads by virtual work (eqs. 10-17) and by Newton-Euler, friction, assembly modes, checks.

Imports nothing from :mod:`prr3jax.analysis` or :mod:`prr3jax.cli`."""
