"""Numba kernels for the water velocity (waves + steady current) at points.

Other modules call :func:`water_velocity_point` inside their own fused ``@njit`` kernels (one
vehicle sub-step), so it takes only scalars and one packed float64 array, allocates nothing and
is cached. :func:`water_velocity_batch` is the same sum over a batch of points (``prange``
from ``SERIAL_BELOW`` points on).
Both equal the numpy path :meth:`auvlab.sim.sea.waves.WaveField.velocity` plus
:meth:`auvlab.sim.sea.currents.SteadyCurrent.velocity` to 1e-12 m/s for t <= 100 s and to
1e-11 m/s at t = 1000 s (phases of ~2e3 rad carry ~2e-13 rad of float64 rounding in any path).
Measured on this 2-core machine: ~0.28 us per point query for the ES sea (100 components), i.e.
~3.6M queries/s on one thread, and ~5M/s for a batch of 1024 on 2 threads (numpy: 0.3M/s).

Packed layout (``sea``, 1-D float64, built by :func:`pack_sea`; ``n`` wave components)::

    sea[0]  n          number of wave components (stored as a float)
    sea[1]  h          reference water depth h [m] (dispersion and attenuation, paper Eq. (5))
    sea[2]  cn0        steady current, north, at the surface [m/s]
    sea[3]  ce0        steady current, east, at the surface [m/s]
    sea[4]  dcn        north current change from surface to depth h [m/s]
    sea[5]  dce        east current change from surface to depth h [m/s]
    sea[6]  1/h        [1/m]
    sea[7]  LAYOUT_VERSION
    then 8 rows of n values each, row r at ``HEADER + r*n``:
    ROW_KX  k cos(theta)                       [rad/m]
    ROW_KY  k sin(theta)                       [rad/m]
    ROW_W   omega                              [rad/s]
    ROW_PH  phase phi                          [rad]
    ROW_AN  a omega cos(theta) / (1 - e^{-2kh}) [m/s]
    ROW_AE  a omega sin(theta) / (1 - e^{-2kh}) [m/s]
    ROW_Q   e^{-2kh}                           [-]
    ROW_K   k                                  [rad/m]

The depth factor of paper Eq. (5) is rewritten without overflow as
``cosh(k(h-z))/sinh(kh) = (e^{-kz} + e^{-2kh} e^{kz}) / (1 - e^{-2kh})`` (z positive down,
clamped to [0, h]); ``exp_pm_poly`` gives e^{-kz} and e^{kz} from one polynomial, with no
division. The component loop is written so that LLVM vectorises it (AVX2/AVX-512): cos and exp
are branch-free polynomials (``cos_poly``, ``exp_pm_poly``) accurate to a few ulp after range
reduction, because libm calls block vectorisation (:mod:`auvlab.sim.polytrig`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from auvlab.sim.polytrig import cos_poly, exp_pm_poly
from auvlab.sim.vehicle.remus100 import SERIAL_BELOW

__all__ = [
    "HEADER",
    "N_ROWS",
    "ROW_KX",
    "ROW_KY",
    "ROW_W",
    "ROW_PH",
    "ROW_AN",
    "ROW_AE",
    "ROW_Q",
    "ROW_K",
    "LAYOUT_VERSION",
    "pack_sea",
    "water_velocity_point",
    "water_velocity_batch",
    "water_velocity_batch_into",
]

HEADER = 8
N_ROWS = 8
ROW_KX, ROW_KY, ROW_W, ROW_PH, ROW_AN, ROW_AE, ROW_Q, ROW_K = range(N_ROWS)
LAYOUT_VERSION = 1.0

# Fast-math flags that allow the component sum to be reordered (vectorised) and FMAs formed;
# no 'nnan'/'ninf', so NaN and inf still propagate honestly. The polynomials of
# :mod:`auvlab.sim.polytrig` are inlined at numba-IR level, so these flags apply to them here
# (under 'reassoc' LLVM may fold cos_poly's low-order 2 pi correction, ~ulp(phase) either way,
# and exp_pm_poly's two-part ln 2, ~2e-15 relative on the clamped [0, _U_MAX]).
_FM = {"reassoc", "contract", "nsz", "arcp"}

# exp(-u) is evaluated on u clamped to [0, _U_MAX]. Beyond _U_MAX the depth factor is below
# 2e-17 of its surface value, so clamping changes nothing measurable.
_U_MAX = 40.0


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
        (HEADER + N_ROWS * n,) float64 array in the layout of this module's docstring.
    """
    n = int(np.asarray(k).shape[0])
    cb = current_surface if current_bottom is None else current_bottom
    sea = np.zeros(HEADER + N_ROWS * n, dtype=np.float64)
    sea[0] = n
    sea[1] = h
    sea[2], sea[3] = current_surface
    sea[4] = cb[0] - current_surface[0]
    sea[5] = cb[1] - current_surface[1]
    sea[6] = 1.0 / h
    sea[7] = LAYOUT_VERSION
    k = np.asarray(k, dtype=np.float64)
    q = np.exp(-2.0 * k * h)
    inv = 1.0 / (1.0 - q)
    aw = np.asarray(amp, dtype=np.float64) * np.asarray(omega, dtype=np.float64)
    rows = (kx, ky, omega, phase, aw * cos_theta * inv, aw * sin_theta * inv, q, k)
    for r, vals in enumerate(rows):
        sea[HEADER + r * n : HEADER + (r + 1) * n] = vals
    return sea


@njit(cache=True, fastmath=_FM, error_model="numpy")
def water_velocity_point(
    sea: np.ndarray, x: float, y: float, z: float, t: float
) -> tuple[float, float, float]:
    """Water velocity (waves, paper Eq. (5), plus steady current) at one point.

    Args:
        sea: packed array from :func:`pack_sea`.
        x, y, z: NED position [m] (z positive down; clamped to [0, h] for the flow).
        t: time [s].

    Returns:
        (vn, ve, vd) NED water velocity [m/s]; vd is 0 (no vertical flow, as in the paper).
    """
    n = int(sea[0])
    h = sea[1]
    zc = min(max(z, 0.0), h)
    # Row views (no copies): contiguous, non-negative indexing lets LLVM vectorise the loop.
    kx = sea[HEADER + ROW_KX * n : HEADER + (ROW_KX + 1) * n]
    ky = sea[HEADER + ROW_KY * n : HEADER + (ROW_KY + 1) * n]
    w = sea[HEADER + ROW_W * n : HEADER + (ROW_W + 1) * n]
    phi = sea[HEADER + ROW_PH * n : HEADER + (ROW_PH + 1) * n]
    an = sea[HEADER + ROW_AN * n : HEADER + (ROW_AN + 1) * n]
    ae = sea[HEADER + ROW_AE * n : HEADER + (ROW_AE + 1) * n]
    q = sea[HEADER + ROW_Q * n : HEADER + (ROW_Q + 1) * n]
    k = sea[HEADER + ROW_K * n : HEADER + (ROW_K + 1) * n]
    vn = 0.0
    ve = 0.0
    for j in range(n):
        e_dn, e_up = exp_pm_poly(min(k[j] * zc, _U_MAX))
        fc = (e_dn + q[j] * e_up) * cos_poly(kx[j] * x + ky[j] * y - w[j] * t + phi[j])
        vn += an[j] * fc
        ve += ae[j] * fc
    frac = zc * sea[6]
    return vn + sea[2] + sea[4] * frac, ve + sea[3] + sea[5] * frac, 0.0


@njit(cache=True, inline="always")
def _point_into(sea: np.ndarray, pos: np.ndarray, t: float, out: np.ndarray, b: int) -> None:
    vn, ve, vd = water_velocity_point(sea, pos[b, 0], pos[b, 1], pos[b, 2], t)
    out[b, 0] = vn
    out[b, 1] = ve
    out[b, 2] = vd


@njit(cache=True, parallel=True)
def _batch_into_parallel(sea: np.ndarray, pos: np.ndarray, t: float, out: np.ndarray) -> None:
    for b in prange(pos.shape[0]):
        _point_into(sea, pos, t, out, b)


@njit(cache=True)
def water_velocity_batch_into(sea: np.ndarray, pos: np.ndarray, t: float, out: np.ndarray) -> None:
    """Water velocity at a batch of points, written into ``out`` (no allocation).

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
    for b in range(pos.shape[0]):
        _point_into(sea, pos, t, out, b)


@njit(cache=True)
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
