"""The inline polynomial cos / sincos / exp(-u) against libm (auvlab.sim.polytrig)."""

import math

import numpy as np
import pytest

from auvlab.control.s_surface import s_surface
from auvlab.sim.polytrig import cos_poly, exp_neg_poly, sincos_poly


@pytest.mark.parametrize("span", [math.pi, 10.0, 1e3])
def test_sincos_and_cos_match_libm(span: float) -> None:
    x = np.random.default_rng(0).uniform(-span, span, 4000)
    x[:4] = (0.0, math.pi, -math.pi / 2, 2 * math.pi)
    # absolute error bound: a few ulp of the angle (the reduction) plus the polynomial's ~1e-16
    tol = 8 * np.spacing(span) + 1e-15
    for v in x:
        s, c = sincos_poly(v)
        assert abs(s - math.sin(v)) < tol and abs(c - math.cos(v)) < tol
        assert abs(cos_poly(v) - math.cos(v)) < tol
    assert math.isnan(sincos_poly(math.nan)[0]) and math.isnan(cos_poly(math.inf))


def test_exp_neg_relative_error() -> None:
    for u in np.linspace(0.0, 40.0, 2001):
        assert abs(exp_neg_poly(u) / math.exp(-u) - 1.0) < 2e-14


def test_s_surface_is_paper_eq8() -> None:
    """2/(1+exp(-x)) - 1 as in Eq. (8): within 2 ulp of 1 of tanh(x/2), saturating at +-1."""
    for x in np.linspace(-40.0, 40.0, 4001):
        assert abs(s_surface(1.0, 0.0, x, 0.0) - math.tanh(x / 2)) < 4.5e-16
    assert s_surface(1.0, 0.0, -1e4, 0.0) == -1.0 and s_surface(1.0, 0.0, 1e4, 0.0) == 1.0
    assert math.isnan(s_surface(1.0, 1.0, math.nan, 0.0))
