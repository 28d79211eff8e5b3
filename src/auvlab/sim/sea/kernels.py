"""Numba kernels for the water velocity (waves + steady current) at points.

Other modules call :func:`water_velocity_point` inside their own fused ``@njit`` kernels (one
vehicle sub-step), so it takes only scalars, the packed float64 ``sea`` array and a float32
work array (:func:`wave_work`, allocated once per vehicle by the caller), allocates nothing
and is cached. :func:`water_velocity_batch` is the same sum over a batch of points
(``prange`` from ``SERIAL_BELOW`` points on).

**Precision.** The phases are formed and reduced to [-pi, pi] in float64 (a component's
omega t reaches ~2e3 rad in an episode); the depth factor, the cosine and the component sum
run in float32, which AVX2 evaluates eight lanes at a time instead of four (the vehicle
sub-step with waves at batch 1024: 1.35x, ``auvlab bench ab --workload in-sea --threads 2``
against the float64 sum, 2026-12-18). The result is within 1e-6 of the flow's largest speed
of the float64 numpy path :meth:`auvlab.sim.sea.waves.WaveField.velocity` plus
:meth:`auvlab.sim.sea.currents.SteadyCurrent.velocity`, at any t (measured 6e-7 m/s in ES,
1.2e-6 m/s in VES at up to 6 m/s, 7.5e-7 of the largest speed with the most components the
config allows, 200 x 72; tests/sim/test_waves.py): a millionth of the flow, far
below what linear wave theory or an ADCP resolves. Measured on this 2-core machine
(``auvlab bench sim``, ``water_velocity``): ~0.14 us per point query for the ES sea (100
components) on one thread, ~13M queries/s for a batch of 1024 on two.

Packed layout (``sea``, 1-D float64, built by :func:`pack_sea`; ``n`` wave components)::

    sea[0]  n          number of wave components (stored as a float)
    sea[1]  h          reference water depth h [m] (dispersion and attenuation, paper Eq. (5))
    sea[2]  cn0        steady current, north, at the surface [m/s]
    sea[3]  ce0        steady current, east, at the surface [m/s]
    sea[4]  dcn        north current change from surface to depth h [m/s]
    sea[5]  dce        east current change from surface to depth h [m/s]
    sea[6]  1/h        [1/m]
    sea[7]  LAYOUT_VERSION
    then N_ROWS float64 rows of n values each, row r at ``HEADER + r*n``, each half the
    phase's term (halving is exact; the kernel reduces the half phase, see half_angle_f32):
    ROW_KX  k cos(theta) / 2                   [rad/m]
    ROW_KY  k sin(theta) / 2                   [rad/m]
    ROW_W   omega / 2                          [rad/s]
    ROW_PH  phase phi / 2                      [rad]
    then, from ``HEADER + N_ROWS*n``, N_ROWS_F32 float32 rows of n values each, packed two to
    a float64 slot (read through a float32 view), row r at float32 offset ``r*n``:
    F32_K   k                                  [rad/m]
    F32_Q   e^{-2kh}                           [-]
    F32_AN  a omega cos(theta) / (1 - e^{-2kh}) [m/s]
    F32_AE  a omega sin(theta) / (1 - e^{-2kh}) [m/s]

The depth factor of paper Eq. (5) is rewritten without overflow as
``cosh(k(h-z))/sinh(kh) = (e^{-kz} + e^{-2kh} e^{kz}) / (1 - e^{-2kh})`` (z positive down,
clamped to [0, h]); ``exp_pm_f32`` gives e^{-kz} and e^{kz} from one polynomial, with no
division. The component loops are written so that LLVM vectorises them: cos and exp are
branch-free polynomials (:mod:`auvlab.sim.polytrig`), because libm calls block vectorisation,
and the float64 part (phases, reduction) is a loop of its own that writes its float32 results
to the work array, because a loop mixing float64 and float32 is vectorised four lanes wide.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from auvlab.sim.polytrig import cos_from_half_f32, exp_pm_f32, half_angle_f32
from auvlab.sim.vehicle.remus100 import SERIAL_BELOW

__all__ = [
    "HEADER",
    "N_ROWS",
    "ROW_KX",
    "ROW_KY",
    "ROW_W",
    "ROW_PH",
    "N_ROWS_F32",
    "F32_K",
    "F32_Q",
    "F32_AN",
    "F32_AE",
    "LAYOUT_VERSION",
    "pack_sea",
    "packed_size",
    "wave_work",
    "water_velocity_point",
    "water_velocity_batch",
    "water_velocity_batch_into",
]

HEADER = 8
N_ROWS = 4
ROW_KX, ROW_KY, ROW_W, ROW_PH = range(N_ROWS)
N_ROWS_F32 = 4
F32_K, F32_Q, F32_AN, F32_AE = range(N_ROWS_F32)
LAYOUT_VERSION = 2.0

# Fast-math flags that allow the component sum to be reordered (vectorised) and FMAs formed;
# no 'nnan'/'ninf', so NaN and inf still propagate honestly. The polynomials of
# :mod:`auvlab.sim.polytrig` are inlined at numba-IR level, so these flags apply to them here
# (under 'reassoc' LLVM may fold the reduction's low-order 2 pi correction, ~ulp(phase) either
# way, and exp_pm_f32's two-part ln 2 into one fused multiply-add, ~1e-7 relative).
_FM = {"reassoc", "contract", "nsz", "arcp"}

# exp(-u) is evaluated on u clamped to [0, _U_MAX32]. Beyond it the depth factor is below
# 2e-17 of its surface value, so clamping changes nothing measurable.
_U_MAX32 = np.float32(40.0)


def pack_sea(
    kx: np.ndarray,
    ky: np.ndarray,
    omega: np.ndarray,
    phase: np.ndarray,
    amp: np.ndarray,
    k: np.ndarray,
    cos_theta: np.ndarray,
    sin_theta: np.ndarray,
    h: float,
    current_surface: tuple[float, float] = (0.0, 0.0),
    current_bottom: tuple[float, float] | None = None,
) -> np.ndarray:
    """Pack wave components and a steady current into the float64 array the kernels read.

    Every component argument may carry leading axes (broadcast against ``k``'s): then each
    row is packed on its own, into a row of the result.

    Args:
        kx, ky: (n,) wavenumber components k cos(theta), k sin(theta) [rad/m].
        omega: (n,) angular frequencies [rad/s].
        phase: (n,) phases phi [rad].
        amp: (n,) elevation amplitudes a [m] (already scaled).
        k: (n,) wavenumbers [rad/m].
        cos_theta, sin_theta: (n,) direction cosines of propagation (north, east).
        h: reference water depth [m] used by the depth factor.
        current_surface: steady current (north, east) at the surface [m/s].
        current_bottom: steady current (north, east) at depth h [m/s]; None = uniform.

    Returns:
        (..., :func:`packed_size` (n)) float64 array in the layout of this module's docstring.
    """
    k = np.asarray(k, dtype=np.float64)
    n = int(k.shape[-1])
    cb = current_surface if current_bottom is None else current_bottom
    sea = np.zeros(k.shape[:-1] + (packed_size(n),), dtype=np.float64)
    sea[..., 0] = n
    sea[..., 1] = h
    sea[..., 2], sea[..., 3] = current_surface
    sea[..., 4] = cb[0] - current_surface[0]
    sea[..., 5] = cb[1] - current_surface[1]
    sea[..., 6] = 1.0 / h
    sea[..., 7] = LAYOUT_VERSION
    q = np.exp(-2.0 * k * h)
    inv = 1.0 / (1.0 - q)
    aw = np.asarray(amp, dtype=np.float64) * np.asarray(omega, dtype=np.float64)
    for r, vals in enumerate((kx, ky, omega, phase)):
        sea[..., HEADER + r * n : HEADER + (r + 1) * n] = 0.5 * np.asarray(vals,
                                                                           dtype=np.float64)
    f32 = sea[..., HEADER + N_ROWS * n :].view(np.float32)  # (the last axis is contiguous)
    for r, vals in enumerate((k, q, aw * cos_theta * inv, aw * sin_theta * inv)):
        f32[..., r * n : (r + 1) * n] = vals
    return sea


def packed_size(n: int) -> int:
    """Length of the packed array for ``n`` wave components (float64 slots)."""
    return HEADER + N_ROWS * n + (N_ROWS_F32 * n + 1) // 2  # float32 pairs, rounded up


@njit(cache=True)
def wave_work(sea: np.ndarray) -> np.ndarray:
    """The float32 work array :func:`water_velocity_point` needs for ``sea``.

    ``(1 + N_ROWS_F32) * n`` values: n of scratch, then a copy of the sea's float32 rows, so
    that the query reads them without a float32 view of ``sea`` (a view costs reference counts
    and a check, ~10% of a query). Make one per thread and ``sea``, once per kernel call.
    """
    work = np.empty(wave_work_size(sea), dtype=np.float32)
    wave_work_into(sea, work)
    return work


@njit(cache=True, inline="always")
def wave_work_size(sea: np.ndarray) -> int:
    """Length of :func:`wave_work`'s array for ``sea``."""
    return (1 + N_ROWS_F32) * int(sea[0])


@njit(cache=True, inline="always")
def wave_work_into(sea: np.ndarray, work: np.ndarray) -> None:
    """Fill ``work`` (float32, :func:`wave_work_size` long) as :func:`wave_work` would: for a
    kernel that must not allocate."""
    n = int(sea[0])
    rows = sea[HEADER + N_ROWS * n :].view(np.float32)
    for i in range(N_ROWS_F32 * n):  # a loop, not a slice assignment (which needs numba's NRT)
        work[n + i] = rows[i]


@njit(cache=True, fastmath=_FM, error_model="numpy")
def water_velocity_point(
    sea: np.ndarray, x: float, y: float, z: float, t: float, work: np.ndarray
) -> tuple[float, float, float]:
    """Water velocity (waves, paper Eq. (5), plus steady current) at one point.

    Args:
        sea: packed array from :func:`pack_sea`.
        x, y, z: NED position [m] (z positive down; clamped to [0, h] for the flow).
        t: time [s].
        work: ``wave_work(sea)`` for this ``sea`` (its scratch part is overwritten; one per
            thread).

    Returns:
        (vn, ve, vd) NED water velocity [m/s]; vd is 0 (no vertical flow, as in the paper).
    """
    n = int(sea[0])
    h = sea[1]
    zc = min(max(z, 0.0), h)
    # Row views (no copies): contiguous, non-negative indexing lets LLVM vectorise the loops.
    kx = sea[HEADER + ROW_KX * n : HEADER + (ROW_KX + 1) * n]
    ky = sea[HEADER + ROW_KY * n : HEADER + (ROW_KY + 1) * n]
    w = sea[HEADER + ROW_W * n : HEADER + (ROW_W + 1) * n]
    phi = sea[HEADER + ROW_PH * n : HEADER + (ROW_PH + 1) * n]
    s = work[:n]
    k = work[(1 + F32_K) * n : (2 + F32_K) * n]
    q = work[(1 + F32_Q) * n : (2 + F32_Q) * n]
    an = work[(1 + F32_AN) * n : (2 + F32_AN) * n]
    ae = work[(1 + F32_AE) * n : (2 + F32_AE) * n]
    for j in range(n):  # float64: the (half) phase and its reduction
        s[j] = half_angle_f32(kx[j] * x + ky[j] * y - w[j] * t + phi[j])
    z32 = np.float32(zc)
    vn = np.float32(0.0)
    ve = np.float32(0.0)
    for j in range(n):  # float32: depth factor, cosine, sum
        e_dn, e_up = exp_pm_f32(min(k[j] * z32, _U_MAX32))
        fc = (e_dn + q[j] * e_up) * cos_from_half_f32(s[j])
        vn += an[j] * fc
        ve += ae[j] * fc
    frac = zc * sea[6]
    return np.float64(vn) + sea[2] + sea[4] * frac, np.float64(ve) + sea[3] + sea[5] * frac, 0.0


# points per parallel task: one work array each, allocated once per task, not per point
# (below SERIAL_BELOW, 64, the batch runs on one thread; 64 points make four tasks)
_BLOCK = 16


@njit(cache=True, inline="always")
def _points_into(sea: np.ndarray, pos: np.ndarray, t: float, out: np.ndarray, lo: int,
                 hi: int) -> None:
    work = wave_work(sea)
    for b in range(lo, hi):
        vn, ve, vd = water_velocity_point(sea, pos[b, 0], pos[b, 1], pos[b, 2], t, work)
        out[b, 0] = vn
        out[b, 1] = ve
        out[b, 2] = vd


@njit(cache=True, parallel=True)
def _batch_into_parallel(sea: np.ndarray, pos: np.ndarray, t: float, out: np.ndarray) -> None:
    nb = pos.shape[0]
    for blk in prange((nb + _BLOCK - 1) // _BLOCK):
        _points_into(sea, pos, t, out, blk * _BLOCK, min((blk + 1) * _BLOCK, nb))


@njit(cache=True)
def water_velocity_batch_into(sea: np.ndarray, pos: np.ndarray, t: float, out: np.ndarray) -> None:
    """Water velocity at a batch of points, written into ``out``.

    On numba's threads from ``SERIAL_BELOW`` points on; fewer (an environment's AUVs at a reset)
    run on one thread, as the vehicle kernels do: a parallel launch costs more than their sum,
    and far more when other processes hold the cores. The bits are the same either way.

    Args:
        sea: packed array from :func:`pack_sea`.
        pos: (B, 3) NED positions [m].
        t: time [s].
        out: (B, 3) output, NED water velocity [m/s].
    """
    if pos.shape[0] >= SERIAL_BELOW:
        _batch_into_parallel(sea, pos, t, out)
        return
    _points_into(sea, pos, t, out, 0, pos.shape[0])


# Plain Python, not a cached njit: numba's disk cache segfaulted (a call through a null
# pointer) when a cached njit function calling the cached water_velocity_batch_into, which
# calls the cached parallel kernel, was loaded from the cache in a later process
# (tests/test_numba_cache.py replays it).
def water_velocity_batch(sea: np.ndarray, pos: np.ndarray, t: float) -> np.ndarray:
    """Water velocity at a batch of points (:func:`water_velocity_batch_into`, allocated).

    Args:
        sea: packed array from :func:`pack_sea`.
        pos: (B, 3) NED positions [m].
        t: time [s].

    Returns:
        (B, 3) NED water velocity [m/s].
    """
    out = np.empty((pos.shape[0], 3), dtype=np.float64)
    water_velocity_batch_into(sea, pos, t, out)
    return out
