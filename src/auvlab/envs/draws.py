"""NumPy-exact Poisson draws for many environments' generators in one compiled call.

A batch of environments must draw exactly what each environment would draw alone (every env
owns a :class:`numpy.random.Generator`), so arrivals used to be one ``Generator.poisson`` call
per environment: ~16 us each, almost all of it NumPy checking its array argument, and ~25% of a
256-environment step. :func:`poisson_rows` makes the same draws in one numba call: it reads each
generator's bit generator through its C interface (``bit_generator.ctypes``: the
``next_double`` function pointer and the state address, the interface NumPy documents for
numba) and runs NumPy's own two algorithms (``random_poisson`` in
``numpy/random/src/distributions/distributions.c``, BSD): for ``lam < 10`` the multiplication
method (count the uniforms whose running product stays above ``exp(-lam)``), for ``lam >= 10``
Hormann's transformed rejection PTRS (W. Hormann, "The transformed rejection method for
generating Poisson random variables", Insurance: Mathematics and Economics 12, 39-45, 1993)
with NumPy's constants and its Stirling-series ``random_loggam``. Same uniforms, the same libm
``exp``/``log``, the same operation order and no fast-math, so the counts and the generators'
states afterwards are bit-identical to NumPy's (tests/envs/test_draws.py). Invalid ``lam``
(negative, NaN, beyond NumPy's limit) goes to NumPy itself, for its error message.

Unlike ``Generator.poisson`` this does not take the bit generators' locks: it must not run
while another thread draws from the same generators (each environment is single-threaded).
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from numpy.typing import NDArray

__all__ = ["poisson_rows"]

#: NumPy's switch from the multiplication method to PTRS.
_MULT_MAX = 10.0
#: NumPy's largest accepted ``lam`` (``POISSON_LAM_MAX``, about int64 max - 10 sigma); beyond
#: it :func:`poisson_rows` lets NumPy raise.
_LAM_MAX = float(np.iinfo(np.int64).max - np.sqrt(np.iinfo(np.int64).max) * 10)
#: Stirling-series coefficients of NumPy's ``random_loggam``.
_LOGGAM_A = np.array([8.333333333333333e-02, -2.777777777777778e-03, 7.936507936507937e-04,
                      -5.952380952380952e-04, 8.417508417508418e-04, -1.917526917526918e-03,
                      6.410256410256410e-03, -2.955065359477124e-02, 1.796443723688307e-01,
                      -1.39243221690590e+00])


@intrinsic
def _next_double(typingctx, fn, state):  # type: ignore[no-untyped-def]
    """Call the bit generator's ``double next_double(void *state)`` given both as addresses."""
    sig = types.float64(types.int64, types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        voidp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.DoubleType(), [voidp])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], voidp)])

    return sig, codegen


# error_model="numpy": a uniform of exactly 0.0 makes PTRS divide by zero, which NumPy's C
# code turns into -inf and a rejected k; numba's default model would raise instead.
@njit(cache=True, error_model="numpy")
def _loggam(x: float) -> float:
    """log Gamma(x) as NumPy's ``random_loggam`` computes it (Zhang & Jin's series)."""
    if x == 1.0 or x == 2.0:
        return 0.0
    n = int(7.0 - x) if x < 7.0 else 0
    x0 = x + n
    x2 = (1.0 / x0) * (1.0 / x0)
    gl0 = _LOGGAM_A[9]
    for k in range(8, -1, -1):
        gl0 *= x2
        gl0 += _LOGGAM_A[k]
    gl = gl0 / x0 + 0.5 * 1.8378770664093453 + (x0 - 0.5) * math.log(x0) - x0
    for _ in range(n):
        gl -= math.log(x0 - 1.0)
        x0 -= 1.0
    return gl


@njit(cache=True, error_model="numpy")
def _poisson(fn: int, st: int, lam: float) -> int:
    """One draw, NumPy's ``random_poisson`` step for step."""
    if lam == 0.0:  # no draw
        return 0
    if lam < _MULT_MAX:  # multiplication method
        enlam = math.exp(-lam)
        x = 0
        prod = 1.0
        while True:
            prod *= _next_double(fn, st)
            if prod > enlam:
                x += 1
            else:
                return x
    # PTRS (Hormann 1993) with NumPy's constants and operation order
    slam = math.sqrt(lam)
    loglam = math.log(lam)
    b = 0.931 + 2.53 * slam
    a = -0.059 + 0.02483 * b
    invalpha = 1.1239 + 1.1328 / (b - 3.4)
    vr = 0.9277 - 3.6224 / (b - 2.0)
    while True:
        u = _next_double(fn, st) - 0.5
        v = _next_double(fn, st)
        us = 0.5 - abs(u)
        k = int(math.floor((2.0 * a / us + b) * u + lam + 0.43))
        if us >= 0.07 and v <= vr:
            return k
        if k < 0 or (us < 0.013 and v > us):
            continue
        if (math.log(v) + math.log(invalpha) - math.log(a / (us * us) + b)) <= (
                -lam + k * loglam - _loggam(k + 1.0)):
            return k


@njit(cache=True, error_model="numpy")
def _poisson_rows(fns, states, lam, active, out):  # type: ignore[no-untyped-def]
    for e in range(lam.shape[0]):
        if active[e]:
            for i in range(lam.shape[1]):
                out[e, i] = _poisson(fns[e], states[e], lam[e, i])


#: NumPy's own bit generators have one static ``next_double`` per kind, so its address is cached
#: per kind; any other bit generator is asked every time.
_BUILTIN = (np.random.PCG64, np.random.PCG64DXSM, np.random.MT19937, np.random.Philox,
            np.random.SFC64)
_FN_BY_TYPE: dict[type, int] = {}


def _next_double_address(bg: np.random.BitGenerator) -> int:
    """Address of the bit generator's ``double next_double(void *state)``."""
    kind = type(bg)
    if kind in _FN_BY_TYPE:
        return _FN_BY_TYPE[kind]
    addr = ctypes.cast(bg.ctypes.next_double, ctypes.c_void_p).value
    if not addr:
        raise ValueError(f"{kind.__name__} has no next_double function pointer")
    if kind in _BUILTIN:
        _FN_BY_TYPE[kind] = addr
    return addr


def poisson_rows(gens: list[np.random.Generator], lam: NDArray[np.float64],
                 active: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Row ``e`` of the result is ``gens[e].poisson(lam[e])`` for active rows, 0 elsewhere.

    Args:
        gens: one generator per row (each is advanced exactly as NumPy's draw would).
        lam: (n_rows, ...) non-negative means.
        active: (n_rows,) rows that draw.

    Returns:
        (n_rows, ...) int64 counts, equal to NumPy's draws bit for bit.
    """
    lam = np.asarray(lam, dtype=np.float64)
    active = np.asarray(active, dtype=np.bool_)
    if lam.ndim < 1 or active.shape != (lam.shape[0],) or len(gens) != lam.shape[0]:
        raise ValueError(f"poisson_rows: {len(gens)} generators, active {active.shape} and lam "
                         f"{lam.shape} must agree on the row axis")
    out = np.zeros(lam.shape, dtype=np.int64)
    rows = np.flatnonzero(active)
    if not rows.size:
        return out
    drawn = lam[rows]
    if not ((drawn >= 0.0) & (drawn <= _LAM_MAX)).all():
        for e in rows:  # invalid: NumPy's own draw raises its error message
            out[e] = gens[e].poisson(lam[e])
        return out
    fns = np.zeros(len(gens), dtype=np.int64)
    states = np.zeros(len(gens), dtype=np.int64)
    for e in rows:
        bg = gens[e].bit_generator
        fns[e] = _next_double_address(bg)
        states[e] = bg.ctypes.state_address  # NumPy caches the ctypes view per bit generator
    flat = np.ascontiguousarray(lam.reshape(lam.shape[0], -1))
    res = out.reshape(flat.shape)
    _poisson_rows(fns, states, flat, active, res)
    return out
