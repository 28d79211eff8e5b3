"""NumPy-exact Poisson and standard-normal draws for many environments' generators in one call.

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
(negative, NaN, beyond NumPy's limit) goes to NumPy itself, for its error message. For NumPy's
default bit generator, PCG64, the uniforms are not fetched through its ``next_double`` pointer
but computed inline (:func:`_pcg64_next_double`: the 128-bit LCG step and the XSL-RR output
that define PCG64, on the generator's own state in place), which halves the draws' cost; other
bit generators go through the pointer.

:func:`standard_normal_rows` is the sensor-noise counterpart: row ``e`` gets what
``gens[e].standard_normal(out=row)`` would give. It does not port NumPy's ziggurat; it calls
NumPy's own ``random_standard_normal_fill`` (the C function ``Generator.standard_normal`` runs,
part of NumPy's documented C API for random, ``numpy/random/c_distributions.pxd``) through its
address in ``numpy.random._generator``, so the numbers are NumPy's by construction. One
``Generator.standard_normal`` call costs ~4 us of argument checking, and a 256-environment step
made two such calls per environment. Should a NumPy build not export the symbol, the draws fall
back to that per-environment loop (same numbers, slower; :data:`NORMAL_FILL_COMPILED` says which).

Both take the generators as a list or as a :class:`RowGenerators`, which keeps each row's C
addresses (looked up in Python, ~1.5 us a row) from one call to the next: a batch of
environments hands the same generators to three draws every step.

From :data:`PARALLEL_ROWS` active rows on, both run the rows on numba's threads: every row has
its own generator, so the threads never share a state and the draws do not depend on the thread
count. Unlike ``Generator.poisson`` neither takes the bit generators' locks: they must not run
while another thread draws from the same generators (each environment is single-threaded).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic
from numpy.typing import NDArray

__all__ = ["COMPILED_NORMAL_ROWS", "NORMAL_FILL_ADDRESS", "NORMAL_FILL_COMPILED", "PARALLEL_ROWS",
           "RowGenerators", "standard_normal_row",
           "poisson_rows", "standard_normal_rows", "poisson_row", "valid_means", "every_row"]

#: Active rows from which the draws run on numba's threads (below, one thread: a parallel
#: launch costs more than a few rows of draws).
PARALLEL_ROWS = 32
#: Active rows from which :func:`standard_normal_rows` calls NumPy's fill function from compiled
#: code (below, ``Generator.standard_normal`` row by row). Since the compiled kernels take the
#: output array itself (no ``ctypes`` address built in Python) the compiled call is the cheaper
#: one from a single row when the caller passes a :class:`RowGenerators`, as the environment
#: cores do: 6.5 us against 9.0 us for one row of 120 (2026-12-18). A plain list pays ~2 us more
#: for the RowGenerators built from it.
COMPILED_NORMAL_ROWS = 1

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


#: PCG64's 128-bit LCG multiplier (O'Neill's PCG_DEFAULT_MULTIPLIER_128, which NumPy's PCG64
#: uses: ``numpy/random/src/pcg64/pcg64.h``).
_PCG64_MULT = (2549297995355413924 << 64) + 4865540595714422341


@intrinsic
def _pcg64_next_double(typingctx, addr):  # type: ignore[no-untyped-def]
    """PCG64's ``next_double`` on the 128-bit state and increment at ``addr`` (four uint64:
    state low, high, increment low, high; :func:`_pcg64_address`), advancing it in place.

    The step is ``state = state * _PCG64_MULT + inc`` (mod 2^128), the output XSL-RR:
    ``rotr64(high ^ low, state >> 122)``, and the double its top 53 bits over 2^53, as in
    NumPy's ``pcg64_next_double``; inline, so that the state can stay in registers along a
    Poisson product instead of a call through a pointer per uniform (1.9x on the draws).
    """
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        i128, i64 = ir.IntType(128), ir.IntType(64)
        p = builder.inttoptr(args[0], i128.as_pointer())
        inc_p = builder.gep(p, [ir.Constant(ir.IntType(32), 1)])
        state = builder.add(builder.mul(builder.load(p, align=8), ir.Constant(i128, _PCG64_MULT)),
                            builder.load(inc_p, align=8))
        builder.store(state, p, align=8)
        x = builder.xor(builder.trunc(builder.lshr(state, ir.Constant(i128, 64)), i64),
                        builder.trunc(state, i64))
        rot = builder.trunc(builder.lshr(state, ir.Constant(i128, 122)), i64)
        left = builder.and_(builder.sub(ir.Constant(i64, 0), rot), ir.Constant(i64, 63))
        out = builder.or_(builder.lshr(x, rot), builder.shl(x, left))
        d = builder.uitofp(builder.lshr(out, ir.Constant(i64, 11)), ir.DoubleType())
        return builder.fmul(d, ir.Constant(ir.DoubleType(), 1.0 / 9007199254740992.0))

    return sig, codegen


def _pcg64_inner(bg: np.random.BitGenerator) -> int:
    """Address of a PCG64's 128-bit state and increment: NumPy's ``pcg64_state`` starts with
    a pointer to them."""
    return ctypes.cast(bg.ctypes.state_address, ctypes.POINTER(ctypes.c_void_p))[0] or 0


def _pcg64_layout_ok() -> bool:
    """Whether this NumPy keeps PCG64's state as :func:`_pcg64_next_double` reads it (native
    128-bit integers, state then increment): checked on a fresh generator against the state
    NumPy reports."""
    bg = np.random.PCG64(20261225)
    st = bg.state["state"]
    addr = _pcg64_inner(bg)
    if not addr:
        return False
    w = ctypes.cast(addr, ctypes.POINTER(ctypes.c_uint64))
    return w[0] | w[1] << 64 | w[2] << 128 | w[3] << 192 == st["state"] | st["inc"] << 128


_PCG64_INLINE = _pcg64_layout_ok()


def _pcg64_address(bg: np.random.BitGenerator) -> int:
    """The address :func:`_pcg64_next_double` takes for a PCG64 (exactly that class), else 0
    (the draws then call the bit generator's ``next_double``)."""
    if type(bg) is not np.random.PCG64 or not _PCG64_INLINE:
        return 0
    return _pcg64_inner(bg)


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


@njit(cache=True, inline="always")
def _uniform(fn: int, st: int, pcg: int) -> float:
    """The next double of a generator: inline PCG64 where ``pcg`` is its state's address,
    else its ``next_double`` ``fn`` on state ``st``."""
    return _pcg64_next_double(pcg) if pcg != 0 else _next_double(fn, st)


@njit(cache=True, error_model="numpy")
def _poisson(fn: int, st: int, pcg: int, lam: float) -> int:
    """One draw, NumPy's ``random_poisson`` step for step (uniforms by :func:`_uniform`)."""
    if lam == 0.0:  # no draw
        return 0
    if lam < _MULT_MAX:  # multiplication method
        enlam = math.exp(-lam)
        x = 0
        prod = 1.0
        while True:
            prod *= _uniform(fn, st, pcg)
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
        u = _uniform(fn, st, pcg) - 0.5
        v = _uniform(fn, st, pcg)
        us = 0.5 - abs(u)
        k = int(math.floor((2.0 * a / us + b) * u + lam + 0.43))
        if us >= 0.07 and v <= vr:
            return k
        if k < 0 or (us < 0.013 and v > us):
            continue
        if (math.log(v) + math.log(invalpha) - math.log(a / (us * us) + b)) <= (
                -lam + k * loglam - _loggam(k + 1.0)):
            return k


@njit(cache=True)
def valid_means(lam, active):  # type: ignore[no-untyped-def]
    """Whether every active row's means lie in NumPy's accepted [0, _LAM_MAX] (NaN does not)."""
    for e in range(lam.shape[0]):
        if active[e]:
            for i in range(lam.shape[1]):
                if not (lam[e, i] >= 0.0 and lam[e, i] <= _LAM_MAX):
                    return False
    return True


@njit(cache=True, error_model="numpy")
def poisson_row(fns, states, pcgs, lam, out, e):  # type: ignore[no-untyped-def]
    """Row ``e`` of ``out`` as ``Generator.poisson(lam[e])`` of the generator whose
    ``next_double``, state and PCG64 state addresses are ``fns[e]``, ``states[e]``, ``pcgs[e]``
    (:class:`RowGenerators`; compiled callers: the means must be :func:`valid_means`)."""
    for i in range(lam.shape[1]):
        out[e, i] = _poisson(fns[e], states[e], pcgs[e], lam[e, i])


# two functions, not one compiled twice: numba's disk cache does not key on parallel=True
# (see auvlab.envs.kernels._sonar_parallel)
@njit(cache=True, error_model="numpy")
def _poisson_rows_serial(fns, states, pcgs, lam, active, out):  # type: ignore[no-untyped-def]
    for e in range(lam.shape[0]):
        if active[e]:
            poisson_row(fns, states, pcgs, lam, out, e)


@njit(cache=True, error_model="numpy", parallel=True)
def _poisson_rows_parallel(fns, states, pcgs, lam, active, out):  # type: ignore[no-untyped-def]
    for e in prange(lam.shape[0]):
        if active[e]:
            poisson_row(fns, states, pcgs, lam, out, e)


def _pick(serial: Any, parallel: Any, gens: RowGenerators, rows: NDArray[np.int64]) -> Any:
    """The threaded kernel for :data:`PARALLEL_ROWS` or more rows with distinct generator states
    (two rows sharing a generator must draw one after the other, in row order, as NumPy's loop
    would), else the one-thread kernel."""
    if rows.size >= PARALLEL_ROWS:
        if gens.distinct():
            return parallel
        s = np.sort(gens.state[rows])  # (np.unique hashes: ~5x slower for a few hundred rows)
        if (s[1:] != s[:-1]).all():
            return parallel
    return serial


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


def every_row(rows: NDArray[np.int64], n: int) -> bool:
    """Whether ``rows`` is 0, 1, ..., n - 1 in order: every row of a batch of ``n``."""
    return rows.size == n and (n == 1 or np.array_equal(rows, np.arange(n)))


class RowGenerators(Sequence[np.random.Generator]):
    """One generator per row, with the C addresses the compiled draws read.

    Indexing, ``len`` and iteration behave as for the list of generators; assigning a row
    (``rows[e] = g``) looks up that generator's addresses once. Holding the generators keeps the
    addresses valid; a copy or an unpickled object looks them up again for its own generators.

    Args:
        gens: the generators, row order.
    """

    def __init__(self, gens: Sequence[np.random.Generator]) -> None:
        self._gens = list(gens)
        n = len(self._gens)
        #: ``next_double`` function, bit-generator state and ``bitgen_t`` addresses per row,
        #: and the PCG64 state's for an inline PCG64 (0 for other bit generators).
        self.next_double = np.zeros(n, dtype=np.int64)
        self.state = np.zeros(n, dtype=np.int64)
        self.bitgen = np.zeros(n, dtype=np.int64)
        self.pcg64 = np.zeros(n, dtype=np.int64)
        self._distinct: bool | None = None
        for e, g in enumerate(self._gens):
            self._look_up(e, g)

    def _look_up(self, e: int, g: np.random.Generator) -> None:
        bg = g.bit_generator
        self.next_double[e] = _next_double_address(bg)
        c = bg.ctypes  # NumPy caches the ctypes view per bit generator
        self.state[e] = c.state_address
        self.bitgen[e] = c.bit_generator.value
        self.pcg64[e] = _pcg64_address(bg)

    def __reduce__(self) -> tuple[type[RowGenerators], tuple[list[np.random.Generator]]]:
        # copy/pickle the generators, never the addresses (they would point at the originals')
        return RowGenerators, (self._gens,)

    def __len__(self) -> int:
        return len(self._gens)

    def __getitem__(self, e: Any) -> Any:
        return self._gens[e]

    def __iter__(self) -> Iterator[np.random.Generator]:
        return iter(self._gens)

    def __setitem__(self, e: int, g: np.random.Generator) -> None:
        if self._gens[e] is g:  # (an autoreset hands every row its own generator back)
            return
        self._gens[e] = g
        self._look_up(e, g)
        self._distinct = None

    def take(self, rows: NDArray[np.int64]) -> RowGenerators:
        """The rows ``rows``, in that order (``self`` when that is every row in order)."""
        if every_row(rows, len(self._gens)):
            return self
        out = RowGenerators.__new__(RowGenerators)
        out._gens = [self._gens[e] for e in rows]
        out.next_double, out.state, out.bitgen, out.pcg64 = (
            self.next_double[rows], self.state[rows], self.bitgen[rows], self.pcg64[rows])
        out._distinct = None
        return out

    def distinct(self) -> bool:
        """Whether no two rows share a bit generator (cached until a row is assigned)."""
        if self._distinct is None:
            s = np.sort(self.state)
            self._distinct = bool((s[1:] != s[:-1]).all())
        return self._distinct


def _rows_of(gens: Sequence[np.random.Generator]) -> RowGenerators:
    return gens if isinstance(gens, RowGenerators) else RowGenerators(gens)


def poisson_rows(gens: Sequence[np.random.Generator], lam: NDArray[np.float64],
                 active: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Row ``e`` of the result is ``gens[e].poisson(lam[e])`` for active rows, 0 elsewhere.

    Args:
        gens: one generator per row (each is advanced exactly as NumPy's draw would), a list
            or a :class:`RowGenerators`.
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
    rows = active.nonzero()[0]
    if not rows.size:
        return out
    flat = np.ascontiguousarray(lam.reshape(lam.shape[0], -1))
    if not valid_means(flat, active):
        for e in rows:  # invalid: NumPy's own draw raises its error message
            out[e] = gens[e].poisson(lam[e])
        return out
    g = _rows_of(gens)
    res = out.reshape(flat.shape)
    _pick(_poisson_rows_serial, _poisson_rows_parallel, g, rows)(
        g.next_double, g.state, g.pcg64, flat, active, res)
    return out


# -------------------------------------------------------------------------------------------
# standard normals: NumPy's own fill function, called per row
# -------------------------------------------------------------------------------------------
def _normal_fill_address() -> int:
    """Address of NumPy's ``void random_standard_normal_fill(bitgen_t *, npy_intp, double *)``,
    or 0 where this NumPy build does not export it."""
    import numpy.random._generator as gen_module

    try:
        fn = ctypes.CDLL(gen_module.__file__).random_standard_normal_fill
    except (OSError, AttributeError):
        return 0
    return int(ctypes.cast(fn, ctypes.c_void_p).value or 0)


_NORMAL_FILL = _normal_fill_address()
#: Whether :func:`standard_normal_rows` calls NumPy's fill function from compiled code (else it
#: loops over ``Generator.standard_normal``; the numbers are the same either way).
NORMAL_FILL_COMPILED = bool(_NORMAL_FILL)
#: The address of NumPy's fill function for compiled callers of :func:`standard_normal_row`
#: (0 where this NumPy build does not export it: they must then draw in Python).
NORMAL_FILL_ADDRESS = _NORMAL_FILL


@intrinsic
def _fill_normal(typingctx, fn, bitgen, n, ptr):  # type: ignore[no-untyped-def]
    """Call ``fn(bitgen, n, ptr)``, NumPy's ``random_standard_normal_fill``, all given as
    addresses (the bitgen_t of a bit generator, a float64 buffer of ``n`` values)."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        voidp = ir.IntType(8).as_pointer()
        dblp = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [voidp, ir.IntType(64), dblp])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], voidp), args[2],
                         builder.inttoptr(args[3], dblp)])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def standard_normal_row(fn, bitgens, out, e):  # type: ignore[no-untyped-def]
    """Row ``e`` of ``out`` (2-D float64) as ``Generator.standard_normal(out=out[e])`` of the
    generator whose ``bitgen_t`` address is ``bitgens[e]`` (:attr:`RowGenerators.bitgen`),
    ``fn`` being :data:`NORMAL_FILL_ADDRESS` (for compiled callers).

    Raises:
        ValueError: ``fn`` is 0, ``e`` is not a row, or the row is not contiguous (NumPy's
            fill writes ``out.shape[1]`` doubles from the row's first element). A read-only
            ``out`` does not compile (the row is written once by index first, for that).
    """
    n = out.shape[1]
    if fn == 0 or not 0 <= e < out.shape[0] or (n > 1 and out.strides[1] != 8):
        raise ValueError("standard_normal_row: no fill function, no such row, or a row that "
                         "is not contiguous")
    if n:
        out[e, 0] = 0.0  # numba refuses this for a read-only array: no write through a pointer
        _fill_normal(fn, bitgens[e], n, np.int64(out[e:e + 1].ctypes.data))


@njit(cache=True)
def _normal_rows_serial(fn, bitgens, out, active):  # type: ignore[no-untyped-def]
    for e in range(bitgens.shape[0]):
        if active[e]:
            standard_normal_row(fn, bitgens, out, e)


@njit(cache=True, parallel=True)
def _normal_rows_parallel(fn, bitgens, out, active):  # type: ignore[no-untyped-def]
    for e in prange(bitgens.shape[0]):
        if active[e]:
            standard_normal_row(fn, bitgens, out, e)


def standard_normal_rows(gens: Sequence[np.random.Generator], out: NDArray[np.float64],
                         active: NDArray[np.bool_]) -> None:
    """Fill row ``e`` of ``out`` as ``gens[e].standard_normal(out=out[e])`` for active rows.

    Args:
        gens: one generator per row (each is advanced exactly as NumPy's draw would), a list
            or a :class:`RowGenerators`.
        out: (n_rows, m) C-contiguous float64, written in place (inactive rows untouched).
        active: (n_rows,) rows that draw.
    """
    active = np.asarray(active, dtype=np.bool_)
    if (out.ndim != 2 or out.dtype != np.float64 or not out.flags.c_contiguous
            or active.shape != (out.shape[0],) or len(gens) != out.shape[0]):
        raise ValueError(f"standard_normal_rows: {len(gens)} generators, active {active.shape} "
                         f"and out {out.shape} ({out.dtype}, C-contiguous float64 expected) "
                         "must agree on the row axis")
    if not out.flags.writeable:  # the compiled fill writes through a pointer: check here
        raise ValueError("standard_normal_rows: output array is read-only")
    rows = active.nonzero()[0]
    if not rows.size or not out.shape[1]:
        return
    if not _NORMAL_FILL or rows.size < COMPILED_NORMAL_ROWS:
        for e in rows:
            gens[e].standard_normal(out=out[e])
        return
    g = _rows_of(gens)
    kern = _pick(_normal_rows_serial, _normal_rows_parallel, g, rows)
    kern(_NORMAL_FILL, g.bitgen, out, active)
