"""Branch-free polynomial cos, sin-and-cos and exp(+-u) for the numba kernels.

libm's ``sin``/``cos``/``exp`` are out-of-line calls: they block LLVM's vectorisation of the wave
component sum (:mod:`auvlab.sim.sea.kernels`) and cost ~17 ns each in a scalar kernel (an angle
away from 0, on this 2-core machine). These inline polynomials are accurate to a few ulp after
range reduction.

Reduction (shared): ``x = 2 pi n + r`` with r in [-pi, pi] (2 pi split into a double and its
rounding error, Cody-Waite), then the half angle ``s = r / 2`` in [-pi/2, pi/2], where
near-minimax polynomials (Chebyshev fits in s^2, ``mpmath.chebyfit``, of degree 8: sin to degree
17, cos to degree 16) are within 3e-17 and 6e-17. Then ``cos r = 1 - 2 sin^2 s`` and
``sin r = 2 sin s cos s``. Absolute error ~2e-15 for |x| < 10 rad, growing like ulp(x) beyond
(9e-13 at |x| = 1e4 rad), which is the rounding a float64 angle of that size carries anyway.
Every polynomial is evaluated in Estrin's form (powers w, w^2, w^4 of w = s^2 and independent
pairs), so its dependency chain is ~5 multiply-adds deep instead of 12-23: in the wave sum,
where the loop is vectorised and latency-bound, this and :func:`exp_pm_poly` (no division)
made the water-velocity query ~1.5x faster than Horner's form with Taylor coefficients
(``auvlab bench sim``, same-run A/B, 2026-12-17).

Float32 versions (``half_angle_f32``, ``cos_from_half_f32``, ``exp_pm_f32``, since 2026-12-18)
serve the wave component sum, which runs in float32 after a float64 phase reduction
(:mod:`auvlab.sim.sea.kernels`): lower-degree polynomials, within 1e-6 of the float64 values.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["cos_poly", "sincos_poly", "exp_pm_poly", "fma", "half_angle_f32",
           "cos_from_half_f32", "exp_pm_f32"]

_INV_TWO_PI = 1.0 / (2.0 * math.pi)
_INV_PI = 1.0 / math.pi
_TWO_PI = 2.0 * math.pi
_TWO_PI_LO = 2.4492935982947064e-16  # 2*pi - float(2*pi)
_LOG2E = 1.4426950408889634
_LN2_HI = 0.6931471803691238  # ln 2 split (fdlibm): n * _LN2_HI is exact for |n| < 2^20
_LN2_LO = 1.9082149292705877e-10
_MAGIC = 6755399441055744.0  # 1.5 * 2^52: an integer below 2^31 added to it sits in the low bits
_MAGIC_BITS = 0x4338000000000000


@njit(cache=True, inline="always")
def _half_angle(x: float) -> float:
    """r / 2 where r = x reduced to [-pi, pi]."""
    n = np.floor(x * _INV_TWO_PI + 0.5)
    return 0.5 * ((x - n * _TWO_PI) - n * _TWO_PI_LO)


@njit(cache=True, inline="always")
def _estrin8(w: float, c0: float, c1: float, c2: float, c3: float, c4: float, c5: float,
             c6: float, c7: float, c8: float) -> float:
    """c0 + c1 w + ... + c8 w^8 in Estrin's form (dependency chain ~5 multiply-adds deep)."""
    w2 = w * w
    w4 = w2 * w2
    p = (c0 + c1 * w) + w2 * (c2 + c3 * w)
    p += w4 * ((c4 + c5 * w) + w2 * (c6 + c7 * w))
    p += (w4 * w4) * c8
    return p


@njit(cache=True, inline="always")
def _sin_small(s: float) -> float:
    """sin s for |s| <= pi/2: s P(s^2), P near-minimax of degree 8 (sin degree 17; < 3e-17)."""
    return s * _estrin8(s * s, 1.0, -0.16666666666666666, 0.008333333333333186,
                        -0.00019841269841208676, 2.7557319211229606e-06,
                        -2.505210689056952e-08, 1.605894087848656e-10, -7.643026557971632e-13,
                        2.7215749422983443e-15)


@njit(cache=True, inline="always")
def _cos_small(s: float) -> float:
    """cos s for |s| <= pi/2: near-minimax polynomial of degree 8 in s^2 (< 6e-17)."""
    return _estrin8(s * s, 1.0, -0.4999999999999997, 0.04166666666666388, -0.001388888888877299,
                    2.4801587277414926e-05, -2.755731639102575e-07, 2.0876561839933163e-09,
                    -1.1462901901757276e-11, 4.608977003001797e-14)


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


def _bitcast(src: types.Type, dst: types.Type):  # type: ignore[no-untyped-def]
    """An intrinsic reinterpreting the IEEE-754 bits of a ``src`` value as ``dst`` (an LLVM
    bitcast: free, vectorises). Only an argument of exactly type ``src`` is accepted: numba
    would otherwise convert it (an int64 cut to int32, a float64 rounded to float32) first."""

    @intrinsic
    def cast(typingctx, x):  # type: ignore[no-untyped-def]
        if x != src:
            return None

        def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
            return builder.bitcast(args[0], context.get_value_type(dst))

        return dst(src), codegen

    return cast


@intrinsic
def fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]
    """a * b + c rounded once (LLVM's ``llvm.fma.f64``; vectorises), for float64 arguments."""
    if not (a == b == c == types.float64):
        return None

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]),
                                            "llvm.fma.f64")
        return builder.call(fn, args)

    return types.float64(types.float64, types.float64, types.float64), codegen


_f64_from_bits = _bitcast(types.int64, types.float64)
_bits_from_f64 = _bitcast(types.float64, types.int64)
_f32_from_bits = _bitcast(types.int32, types.float32)
_bits_from_f32 = _bitcast(types.float32, types.int32)


@njit(cache=True, inline="always")
def exp_pm_poly(u: float) -> tuple[float, float]:
    """(exp(-u), exp(u)) for u in [0, 700] without libm or a division (outside it: garbage).

    ``u = n ln 2 + r``, |r| <= ln 2 / 2 (Cody-Waite, n found with ``floor``, which survives
    fast-math reassociation where the add-a-magic-number rounding would not); e^r = E(r^2) + r
    O(r^2) from a near-minimax polynomial of degree 11 (< 2e-17 relative), so e^-r = E - r O
    comes free; 2^n and 2^-n are built in the exponent bits. Relative error < ~1e-15; under
    fast-math 'reassoc' (the wave kernel's flags) LLVM merges the two-part ln 2 into one
    constant, which leaves ~2e-15 on [0, 40] and ~2.5e-14 at u = 700.
    """
    nf = np.floor(u * _LOG2E + 0.5)
    nb = _bits_from_f64(nf + _MAGIC) - _MAGIC_BITS  # n as an integer (nf + 1.5 2^52 is exact)
    r = (u - nf * _LN2_HI) - nf * _LN2_LO
    w = r * r
    w2 = w * w
    w4 = w2 * w2
    ev = ((1.0 + 0.5000000000000019 * w) + w2 * (0.0416666666664881 + 0.0013888888952314775 * w)
          + w4 * (2.4801485482328494e-05 + 2.763263963904103e-07 * w))
    od = ((1.0 + 0.1666666666666668 * w) + w2 * (0.008333333333319601
                                                 + 0.00019841269890047113 * w)
          + w4 * (2.755724091857897e-06 + 2.5110037605963777e-08 * w))
    ro = r * od
    return (_f64_from_bits((1023 - nb) << 52) * (ev - ro),
            _f64_from_bits((nb + 1023) << 52) * (ev + ro))


# ---- float32 versions, for the wave component sum (auvlab.sim.sea.kernels) ----
# Near-minimax (Chebyshev fits on 4,000 Chebyshev nodes, numpy's Chebyshev.fit, rounded to
# float32): sin s / s on s^2 in [0, (pi/2)^2] of degree 4 (sin to degree 9), cosh r and
# sinh r / r on r^2 in [0, (ln 2 / 2)^2] of degree 3 (e^r to degree 7). Each is below float32's
# own rounding (~6e-8 relative); with float32's rounding of the evaluation the results are within
# 1e-6 absolute (cos) and 1e-6 relative (exp) of libm's float64 values at the same float32
# arguments (tests/sim/test_polytrig.py; measured 6.8e-7 and 4.4e-7).
_F = np.float32
_S1, _S3, _S5, _S7, _S9 = (_F(1.0), _F(-0.16666658222675323), _F(0.008333050645887852),
                           _F(-0.00019809046352747828), _F(2.6051661734527443e-06))
_E2, _E4, _E6 = _F(0.5), _F(0.041666217148303986), _F(0.001394858118146658)
_O2, _O4, _O6 = _F(0.1666666716337204), _F(0.008333283476531506), _F(0.00019907571549993008)
_ONE32, _TWO32, _HALF32 = _F(1.0), _F(2.0), _F(0.5)
_LOG2E32 = _F(_LOG2E)
_LN2_HI32, _LN2_LO32 = _F(0.693145751953125), _F(1.428606765330187e-06)  # n * hi exact, |n| < 2^9
_MAGIC32 = _F(12582912.0)  # 1.5 * 2^23, as _MAGIC for float32
_MAGIC32_BITS = np.int32(0x4B400000)
_BIAS32, _MANT32 = np.int32(127), np.int32(23)


@njit(cache=True, inline="always")
def half_angle_f32(hx: float) -> float:
    """s = hx - n pi in [-pi/2, pi/2] for a float64 half angle hx = x / 2 [rad], as float32.

    The argument of :func:`cos_from_half_f32` (cos(2 s) = cos x): the reduction of a large
    phase (a wave's omega t reaches ~2e3 rad in an episode) needs float64, the polynomial after
    it does not. It is :func:`_half_angle`'s reduction done on the half angle (the wave kernel
    packs halved rows; halving is exact), without its low-order term: pi's float64 rounding,
    n * 1.2e-16 rad, is far below float32's.
    """
    n = np.floor(hx * _INV_PI + 0.5)
    return np.float32(hx - n * math.pi)


@njit(cache=True, inline="always")
def cos_from_half_f32(s: float) -> float:
    """cos(2 s) [-] in float32 for a float32 half angle s [rad], |s| <= pi/2.

    s comes from :func:`half_angle_f32` (a float64 reduction), so only this polynomial runs in
    float32; absolute error < 1e-6.
    """
    w = s * s
    w2 = w * w
    sn = s * ((_S1 + _S3 * w) + w2 * ((_S5 + _S7 * w) + w2 * _S9))
    return _ONE32 - _TWO32 * sn * sn


@njit(cache=True, inline="always")
def exp_pm_f32(u: float) -> tuple[float, float]:
    """(exp(-u), exp(u)) in float32 for a float32 u in [0, 80] (outside it: garbage).

    :func:`exp_pm_poly`'s method in float32: ``u = n ln 2 + r`` (Cody-Waite, ln 2 in two
    parts), e^r = E(r^2) + r O(r^2), 2^n and 2^-n built in the exponent bits. Relative error
    < 1e-6 (measured 4.4e-7).
    """
    nf = np.floor(u * _LOG2E32 + _HALF32)
    nb = np.int32(_bits_from_f32(nf + _MAGIC32) - _MAGIC32_BITS)  # numba widens int32 ops
    r = (u - nf * _LN2_HI32) - nf * _LN2_LO32
    w = r * r
    w2 = w * w
    ev = (_ONE32 + _E2 * w) + w2 * (_E4 + _E6 * w)
    ro = r * ((_ONE32 + _O2 * w) + w2 * (_O4 + _O6 * w))
    return (_f32_from_bits(np.int32((_BIAS32 - nb) << _MANT32)) * (ev - ro),
            _f32_from_bits(np.int32((nb + _BIAS32) << _MANT32)) * (ev + ro))
