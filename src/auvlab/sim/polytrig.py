"""Branch-free polynomial cos, sin-and-cos and exp(-u) for the numba kernels.

libm's ``sin``/``cos``/``exp`` are out-of-line calls: they block LLVM's vectorisation of the wave
component sum (:mod:`auvlab.sim.sea.kernels`) and cost ~17 ns each in a scalar control law (an
angle away from 0, on this 2-core machine), where the whole law should cost well under a vehicle
sub-step. These inline polynomials are accurate to a few ulp after range reduction.

Reduction (shared): ``x = 2 pi n + r`` with r in [-pi, pi] (2 pi split into a double and its
rounding error, Cody-Waite), then the half angle ``s = r / 2`` in [-pi/2, pi/2], where the Taylor
series of sin to degree 23 and of cos to degree 22 truncate below 2e-18 and 5e-20. Then
``cos r = 1 - 2 sin^2 s`` and ``sin r = 2 sin s cos s``. Absolute error ~1e-15 for |x| < 10 rad,
growing like ulp(x) beyond (9e-13 at |x| = 1e4 rad), which is the rounding a float64 angle of
that size carries anyway.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["cos_poly", "sincos_poly", "exp_neg_poly"]

_INV_TWO_PI = 1.0 / (2.0 * math.pi)
_TWO_PI = 2.0 * math.pi
_TWO_PI_LO = 2.4492935982947064e-16  # 2*pi - float(2*pi)
_EXP_SHIFT = 1.0 / 64.0


@njit(cache=True, inline="always")
def _half_angle(x: float) -> float:
    """r / 2 where r = x reduced to [-pi, pi]."""
    n = np.floor(x * _INV_TWO_PI + 0.5)
    return 0.5 * ((x - n * _TWO_PI) - n * _TWO_PI_LO)


@njit(cache=True, inline="always")
def _sin_small(s: float) -> float:
    """sin s for |s| <= pi/2: Taylor series to degree 23 (truncation < 2e-18)."""
    s2 = s * s
    p = -3.868170170630684e-23  # -1/23!
    p = p * s2 + 1.9572941063391263e-20  # 1/21!
    p = p * s2 - 8.22063524662433e-18  # -1/19!
    p = p * s2 + 2.8114572543455206e-15  # 1/17!
    p = p * s2 - 7.647163731819816e-13  # -1/15!
    p = p * s2 + 1.6059043836821613e-10  # 1/13!
    p = p * s2 - 2.505210838544172e-08  # -1/11!
    p = p * s2 + 2.7557319223985893e-06  # 1/9!
    p = p * s2 - 0.0001984126984126984  # -1/7!
    p = p * s2 + 0.008333333333333333  # 1/5!
    p = p * s2 - 0.16666666666666666  # -1/3!
    return s + s * s2 * p


@njit(cache=True, inline="always")
def _cos_small(s: float) -> float:
    """cos s for |s| <= pi/2: Taylor series to degree 22 (truncation < 5e-20)."""
    s2 = s * s
    p = 8.896791392450574e-22  # 1/22!
    p = -p * s2 + 4.110317623312165e-19  # 1/20!
    p = -p * s2 + 1.5619206968586225e-16  # 1/18!
    p = -p * s2 + 4.779477332387385e-14  # 1/16!
    p = -p * s2 + 1.1470745597729725e-11  # 1/14!
    p = -p * s2 + 2.08767569878681e-09  # 1/12!
    p = -p * s2 + 2.755731922398589e-07  # 1/10!
    p = -p * s2 + 2.48015873015873e-05  # 1/8!
    p = -p * s2 + 0.001388888888888889  # 1/6!
    p = -p * s2 + 0.041666666666666664  # 1/4!
    p = -p * s2 + 0.5  # 1/2!
    return 1.0 - s2 * p


@njit(cache=True, inline="always")
def cos_poly(x: float) -> float:
    """cos x [-] for x [rad], without libm (see the module docstring for the error)."""
    sn = _sin_small(_half_angle(x))
    return 1.0 - 2.0 * sn * sn


@njit(cache=True, inline="always")
def sincos_poly(x: float) -> tuple[float, float]:
    """(sin x, cos x) [-] for x [rad], one reduction for both, without libm."""
    s = _half_angle(x)
    sn = _sin_small(s)
    return 2.0 * sn * _cos_small(s), 1.0 - 2.0 * sn * sn


@njit(cache=True, inline="always")
def exp_neg_poly(u: float) -> float:
    """exp(-u) for u in [0, 40] without libm: Taylor of exp(-u/64) (degree 16), squared 6 times.

    Relative error < ~1e-14 (64 x the error of the inner series).
    """
    v = u * _EXP_SHIFT
    p = 4.779477332387385e-14  # 1/16!
    p = -p * v + 7.647163731819816e-13  # 1/15!
    p = -p * v + 1.1470745597729725e-11  # 1/14!
    p = -p * v + 1.6059043836821613e-10  # 1/13!
    p = -p * v + 2.08767569878681e-09  # 1/12!
    p = -p * v + 2.505210838544172e-08  # 1/11!
    p = -p * v + 2.755731922398589e-07  # 1/10!
    p = -p * v + 2.7557319223985893e-06  # 1/9!
    p = -p * v + 2.48015873015873e-05  # 1/8!
    p = -p * v + 0.0001984126984126984  # 1/7!
    p = -p * v + 0.001388888888888889  # 1/6!
    p = -p * v + 0.008333333333333333  # 1/5!
    p = -p * v + 0.041666666666666664  # 1/4!
    p = -p * v + 0.16666666666666666  # 1/3!
    p = -p * v + 0.5  # 1/2!
    p = -p * v + 1.0
    e = -p * v + 1.0
    e = e * e
    e = e * e
    e = e * e
    e = e * e
    e = e * e
    e = e * e
    return e
