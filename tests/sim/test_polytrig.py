"""The inline polynomial cos / sincos / exp(+-u) against libm (auvlab.sim.polytrig)."""

import math

import numpy as np
import pytest

from auvlab.control.s_surface import s_surface
from auvlab.sim.polytrig import cos_poly, exp_pm_poly, sincos_poly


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


def test_exp_pm_relative_error() -> None:
    edges = (np.arange(1, 80) - 0.5) * math.log(2)  # where the reduction's n changes
    u = np.concatenate([np.linspace(0.0, 40.0, 4001), np.linspace(40.0, 700.0, 661),
                        edges * (1 - 1e-15), edges * (1 + 1e-15)])
    for v in u:
        dn, up = exp_pm_poly(v)
        assert abs(dn / math.exp(-v) - 1.0) < 2e-15 and abs(up / math.exp(v) - 1.0) < 2e-15
    assert exp_pm_poly(0.0) == (1.0, 1.0)
    assert all(math.isnan(x) for x in exp_pm_poly(math.nan))


def test_s_surface_is_paper_eq8() -> None:
    """2/(1+exp(-x)) - 1 as in Eq. (8): within 2 ulp of 1 of tanh(x/2), saturating at +-1."""
    for x in np.linspace(-40.0, 40.0, 4001):
        assert abs(s_surface(1.0, 0.0, x, 0.0) - math.tanh(x / 2)) < 4.5e-16
    assert s_surface(1.0, 0.0, -1e4, 0.0) == -1.0 and s_surface(1.0, 0.0, 1e4, 0.0) == 1.0
    assert math.isnan(s_surface(1.0, 1.0, math.nan, 0.0))


def _f32_eval(fastmath):  # type: ignore[no-untyped-def]
    from numba import njit

    from auvlab.sim.polytrig import cos_from_half_f32, exp_pm_f32, half_angle_f32

    @njit(fastmath=fastmath)
    def run(x, u):  # type: ignore[no-untyped-def]
        out = np.empty((3, x.shape[0]))
        for i in range(x.shape[0]):
            out[0, i] = cos_from_half_f32(half_angle_f32(0.5 * x[i]))
            out[1, i], out[2, i] = exp_pm_f32(np.float32(u[i]))
        return out

    return run


@pytest.mark.parametrize("fastmath", [False, True])  # True: the wave kernel's flags
def test_float32_cos_and_exp_bounds(fastmath: bool) -> None:
    from auvlab.sim.sea.kernels import _FM

    rng = np.random.default_rng(2)
    x = np.concatenate([rng.uniform(-3e3, 3e3, 20000), np.linspace(-2 * math.pi, 2 * math.pi,
                                                                    20001)])
    u = np.concatenate([rng.uniform(0.0, 80.0, 20000), np.linspace(0.0, 40.0, 20001)])
    out = _f32_eval(_FM if fastmath else False)(x, u)
    assert np.abs(out[0] - np.cos(x)).max() < 1e-6  # reduced in float64: no growth with |x|
    u32 = u.astype(np.float32).astype(np.float64)
    assert np.abs(out[1] / np.exp(-u32) - 1).max() < 1e-6  # measured 4.4e-7
    assert np.abs(out[2] / np.exp(u32) - 1).max() < 1e-6
    assert np.isnan(_f32_eval(False)(np.array([math.nan]), np.array([math.nan]))).all()
