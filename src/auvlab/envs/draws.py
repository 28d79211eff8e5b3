"""NumPy-exact Poisson draws for many environments' generators in one compiled call.

A batch of environments must draw exactly what each environment would draw alone (every env
owns a :class:`numpy.random.Generator`), so arrivals used to be one ``Generator.poisson`` call
per environment: ~16 us each, almost all of it NumPy checking its array argument, and ~25% of a
256-environment step. :func:`poisson_rows` makes the same draws in one numba call: it reads each
generator's bit generator through its C interface (``bit_generator.ctypes``: the
``next_double`` function pointer and the state address, the interface NumPy documents for
numba) and runs NumPy's own algorithm for ``lam < 10``, the multiplication method of
``random_poisson_mult`` (``numpy/random/src/distributions/distributions.c``): count the uniforms
whose running product stays above ``exp(-lam)``. Same uniforms, same libm ``exp``, same
comparisons, so the counts and the generators' states afterwards are bit-identical to NumPy's
(tests/envs/test_draws.py). ``lam >= 10`` (NumPy switches to PTRS) and invalid ``lam`` fall back
to NumPy itself.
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

#: NumPy draws ``lam >= 10`` with PTRS (Hormann 1993); :func:`poisson_rows` hands those to NumPy.
_MULT_MAX = 10.0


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


@njit(cache=True)
def _poisson_rows(fns, states, lam, active, out):  # type: ignore[no-untyped-def]
    for e in range(lam.shape[0]):
        if not active[e]:
            continue
        fn, st = fns[e], states[e]
        for i in range(lam.shape[1]):
            x = 0
            if lam[e, i] != 0.0:  # NumPy returns 0 for lam == 0 without drawing
                enlam = math.exp(-lam[e, i])
                prod = 1.0
                while True:
                    prod *= _next_double(fn, st)
                    if prod > enlam:
                        x += 1
                    else:
                        break
            out[e, i] = x


_FN_BY_TYPE: dict[type, int] = {}


def _next_double_address(bg: np.random.BitGenerator) -> int:
    """Address of ``next_double`` for this kind of bit generator (one function per kind)."""
    kind = type(bg)
    if kind not in _FN_BY_TYPE:
        _FN_BY_TYPE[kind] = int(ctypes.cast(bg.ctypes.next_double, ctypes.c_void_p).value or 0)
    return _FN_BY_TYPE[kind]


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
    out = np.zeros(lam.shape, dtype=np.int64)
    rows = np.flatnonzero(active)
    if not rows.size:
        return out
    if not (lam[rows] < _MULT_MAX).all() or not (lam[rows] >= 0.0).all():
        for e in rows:  # PTRS range or invalid: NumPy's own draw (and its error message)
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
    _poisson_rows(fns, states, flat, np.asarray(active, dtype=np.bool_), res)
    return out
