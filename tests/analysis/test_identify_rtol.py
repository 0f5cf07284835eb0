"""identify refuses an rtol outside (0, 1) by name and warns when the problem it is given is
numerically rank-deficient (issue 31 item 6)."""

from __future__ import annotations

import warnings

import jax
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.analysis import identification as ident
from prr3jax.analysis import regressor as reg

T, DURATION = 60, 3.0
COEF = np.random.default_rng(11).normal(0, 1, (3, 4, 2)) / 2.0


@pytest.fixture(scope="module")
def data():
    params = pj.paper_params()
    t = np.linspace(0, DURATION, T, endpoint=False)
    motion = pj.PlatformMotion(*(np.asarray(a) for a in ident.fourier_motion(COEF, t, DURATION)))
    loads = np.asarray(jax.jit(lambda p, m: pj.inverse_dynamics(p, m).actuator)(params, motion))
    return params, motion, loads


@pytest.mark.parametrize("rtol", [0.0, -1.0, 1.0, 2.0, float("nan"), "1e-8", None, True])
def test_rtol_outside_zero_one_is_refused_by_name(data, rtol):
    params, motion, loads = data
    with pytest.raises(ValueError, match=r"rtol: expected .* in \(0, 1\)"):
        pj.identify(params, motion, loads, rtol=rtol)
    with pytest.raises(ValueError, match="rtol"):
        reg.base_parameters(params, motion, rtol=rtol)


def test_a_condition_number_near_one_over_eps_warns_and_the_default_does_not(data):
    params, motion, loads = data
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        good = pj.identify(params, motion, loads)
    assert good.basis.rank == 13 and good.condition < 1e6
    with pytest.warns(UserWarning, match="condition number .* near 1/eps") as caught:
        bad = pj.identify(params, motion, loads, rtol=1e-30)  # keeps every dependent direction
    assert bad.basis.rank > 13 and bad.condition * np.finfo(float).eps > ident.CONDITION_WARN_EPS
    assert "rtol" in str(caught[0].message)
