"""Compiled task arithmetic: the data-collection step, AUV contact and the drag-fit power, each bit
for bit its numpy reference.

:func:`data_collection_step` is, for a whole batch in one pass,
:func:`auvlab.tasks.data_collection.step` (given the Poisson arrivals, drawn before the call),
:func:`~auvlab.tasks.data_collection.reward_terms`, :func:`~auvlab.tasks.data_collection.reward`,
:func:`~auvlab.tasks.data_collection.update_metrics` and the new state's
:func:`~auvlab.tasks.data_collection.task_features`. Those numpy functions stay the
reference and the definition of every rule; ``DataCollectionCore.task_backend = "numpy"`` runs
them. The numpy step makes ~150 small array calls (~250 µs for one environment); this makes one.

Why every operation is spelled out: the environments promise the same numbers on either path
(a trained policy replays the same episode), so each float operation follows the order numpy
uses, and ``tests/tasks/test_task_kernels.py`` holds the two equal byte for byte on finite inputs:

* distances are :func:`auvlab.tasks.rewards.distances` (``einsum``): ``√((x² + z²) + y²)``;
* every sum over an axis (the sub-steps' power and path, the AUVs' intrusions) is numpy's
  pairwise sum (in order below 8 items, eight accumulators up to 128, halves above) after the
  identity 0.0; path segments are :func:`auvlab.tasks.rewards.norm`'s ``(x² + y²) + z²``;
* ``np.maximum``/``np.minimum`` propagate NaN and return their second operand on a tie (the
  sign of a zero); ``np.argmax`` takes the first maximum (or NaN);
* the link rate calls libm's ``log10``, ``pow`` and ``log2`` in numpy's order, and the drag-fit
  power libm's ``pow(V, 3)`` (``V·V·V`` differs in the last bit). NumPy calls the same libm
  functions on x86-64 without AVX-512; with AVX-512 it may use its own SIMD versions, which can
  differ in the last bit, and the tests then allow one ulp there.

NaN inputs (a diverged vehicle, which the environment resets to finite values before the task
sees it) give NaN where numpy gives NaN, possibly with another sign bit.

:func:`~auvlab.envs.kernels.data_collection_step_drawing` compiles :func:`data_collection_step`
into itself, and numba's disk cache checks only each function's own file: after editing this
module, clear the caches (``find src -name '*.nb[ic]' -delete``, see the README).

Two smaller kernels serve both tasks' environments, each step: :func:`auv_contact`
(:func:`auvlab.tasks.metrics.auv_contact`) and :func:`drag_fit_power`
(:func:`auvlab.tasks.energy.drag_fit_power` and the step's mean power), ~40 µs of numpy calls each
for one environment.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from auvlab.tasks.acoustics import noise_level, source_level, thorp_absorption
from auvlab.tasks.data_collection import (
    DataCollectionConfig,
    DataCollectionEvents,
    DataCollectionMetrics,
    DataCollectionState,
    NodeField,
    RewardWeights,
)
from auvlab.tasks.energy import EnergyParams
from auvlab.tasks.metrics import CommonMetrics

__all__ = ["TERM_NAMES", "step_constants", "data_collection_step",
           "data_collection_step_parallel", "unpack_step", "auv_contact",
           "drag_fit_constants", "drag_fit_power", "drag_fit_power_parallel"]

TERM_NAMES: tuple[str, ...] = tuple(k for k in RewardWeights.model_fields if k != "scale")
"""The reward terms in :func:`~auvlab.tasks.data_collection.reward_terms`'s order (that of
:class:`~auvlab.tasks.data_collection.RewardWeights`), the order the weighted sum adds them in."""

_NJ = {"cache": True, "error_model": "numpy"}

# Rows of data_collection_step's float block ``f`` (E, N each) and int block ``ii``; the kernel
# writes them, :func:`unpack_step` reads them: nothing else indexes the blocks.
F_HOVER, F_RATE, F_HOVER_ASSIGNED = 0, 1, 2
F_TERMS = 3  # the 7 terms, TERM_NAMES order
F_REWARD = 10
F_ENERGY, F_DANGER, F_DISTANCE = 11, 12, 13
F_WEIGHTED = 14  # the 7 weighted terms
N_F = 21
I_TARGETS, I_SERVED_NODE, I_HELD, I_COLLISIONS, I_SERVED = 0, 1, 2, 3, 4
B_SERVED, B_RETARGETED = 0, 1


def step_constants(cfg: DataCollectionConfig, n_sub: int) -> tuple[NDArray[np.float64],
                                                                    NDArray[np.float64]]:
    """The task constants the kernel reads, computed as the numpy path computes them.

    Returns:
        ``c`` (21,): RL step [s], buffer capacity, service radius [m], Q [bit], bandwidth [Hz],
        link minimum distance [m], SL [dB], 10 k, Thorp α [dB/km], NL [dB], target distance
        weight [1/m], waypoint distance scale [m], area x, y [m], border margin [m], seabed and
        surface bands [m], safe distance [m], sub-step dt [s], danger altitude [m], K · dt [s];
        ``w`` (15,): the weights in :data:`TERM_NAMES` order, ``scale``, then each term's
        ``scale · λ_i`` (the factor of ``info["reward_weighted"]``).
    """
    link = cfg.link
    dt = cfg.rl_step_s / n_sub
    c = [cfg.rl_step_s, cfg.buffer_capacity, cfg.service_radius_m, cfg.node_data_mbit * 1e6,
         link.bandwidth_hz, link.min_distance_m,
         float(source_level(link.source_power_w, link.source_level_offset_db)),
         10.0 * link.spreading_factor, float(thorp_absorption(link.frequency_khz)),
         noise_level(link), cfg.target_distance_weight, cfg.distance_scale_m, cfg.area_x_m,
         cfg.area_y_m, cfg.border_margin_m, cfg.seabed_band_m, cfg.surface_band_m,
         cfg.safe_distance_m, dt, cfg.danger_altitude_m, n_sub * dt]
    w = cfg.weights
    lam = [getattr(w, k) for k in TERM_NAMES]
    return (np.array(c, dtype=np.float64),
            np.array(lam + [w.scale] + [w.scale * x for x in lam], dtype=np.float64))


@njit(inline="always", **_NJ)
def _max(a, b):  # type: ignore[no-untyped-def]
    """np.maximum: NaN propagates; on a tie (0.0, -0.0) the second operand, as numpy's."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a > b else b


@njit(inline="always", **_NJ)
def _min(a, b):  # type: ignore[no-untyped-def]
    """np.minimum: NaN propagates; on a tie the second operand, as numpy's."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a < b else b


@njit(inline="always", **_NJ)
def _neg(a):  # type: ignore[no-untyped-def]
    """np.negative: flips the sign bit, of a NaN too (LLVM's ``-a`` on a NaN need not)."""
    return math.copysign(a, -math.copysign(1.0, a))


@njit(inline="always", **_NJ)
def _dist3(ax, ay, az, bx, by, bz):  # type: ignore[no-untyped-def]
    """:func:`auvlab.tasks.rewards.distances` of two points: einsum's two-lane order."""
    x = ax - bx
    y = ay - by
    z = az - bz
    return math.sqrt((x * x + z * z) + y * y)


@njit(inline="always", **_NJ)
def _block(a, lo, n):  # type: ignore[no-untyped-def]
    """numpy's ``pairwise_sum`` of ``a[lo:lo + n]``, n <= 128: in order below 8 items, else eight
    accumulators."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    m = n - n % 8
    while i < m:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(**_NJ)
def _pairwise(a):  # type: ignore[no-untyped-def]
    """numpy's ``pairwise_sum`` of a 1-D array: above 128 items, the sum of its two halves (the
    first rounded down to a multiple of 8), each summed so. numpy recurses; this walks the same
    tree with an explicit stack (a recursive function does not survive numba's disk cache)."""
    n = a.shape[0]
    if n <= 128:
        return _block(a, 0, n)
    lo = np.empty(64, np.int64)  # frames: block start, length, phase, the halves' sums
    size = np.empty(64, np.int64)
    phase = np.zeros(64, np.int64)
    left = np.empty(64)
    sp = 0
    lo[0], size[0] = 0, n
    v = 0.0
    while True:
        if size[sp] <= 128 or phase[sp] == 2:
            if size[sp] <= 128:
                v = _block(a, lo[sp], size[sp])
            else:
                v = left[sp] + v  # v: the right half's sum, just returned
            sp -= 1
            if sp < 0:
                return v
            if phase[sp] == 1:  # the left half returned: go right
                left[sp] = v
                half = size[sp] // 2
                half -= half % 8
                phase[sp] = 2
                sp += 1
                lo[sp], size[sp], phase[sp] = lo[sp - 1] + half, size[sp - 1] - half, 0
            continue
        half = size[sp] // 2  # phase 0: go left
        half -= half % 8
        phase[sp] = 1
        sp += 1
        lo[sp], size[sp], phase[sp] = lo[sp - 1], half, 0


@njit(**_NJ)
def _sum(a):  # type: ignore[no-untyped-def]
    """``np.add.reduce`` of a 1-D float array: the identity 0.0 plus numpy's pairwise sum."""
    return 0.0 + _pairwise(a)


@njit(inline="always", **_NJ)
def _argmax(s):  # type: ignore[no-untyped-def]  # np.argmax: the first maximum, or first NaN
    best = s[0]
    if best != best:
        return 0
    bi = 0
    for i in range(1, s.shape[0]):
        v = s[i]
        if v != v:
            return i
        if v > best:
            best = v
            bi = i
    return bi


@njit(inline="always", **_NJ)
def _serve(e, node_pos, buffers, targets_in, hover_in, end, c, f, ii, b, fill):  # type: ignore[no-untyped-def]
    """Steps (2)-(3) of :func:`~auvlab.tasks.data_collection.step` for environment ``e``:
    hover timers, services (the link budget from the fill before emptying), and which AUVs
    retarget. Returns whether any does."""
    rl, cap, r_srv, q_bits, bw, d_min, sl, k10, alpha, nl = (c[0], c[1], c[2], c[3], c[4], c[5],
                                                            c[6], c[7], c[8], c[9])
    any_retarget = False
    for i in range(targets_in.shape[1]):
        t = targets_in[e, i]
        ii[I_TARGETS, e, i] = t
        ii[I_HELD, e, i] = t
        ii[I_SERVED_NODE, e, i] = -1
        was = hover_in[e, i] > 0.0
        h = _max(hover_in[e, i] - rl, 0.0)
        d = _dist3(end[e, i, 0], end[e, i, 1], end[e, i, 2],
                   node_pos[e, t, 0], node_pos[e, t, 1], node_pos[e, t, 2])
        served = (not was) and d < r_srv
        fill[i] = buffers[e, t] / cap
        if served:  # hover_duration and link_rate
            dd = _max(d, d_min)
            tl = k10 * math.log10(dd) + alpha * dd / 1000.0
            rate = bw * math.log2(1.0 + 10.0 ** (((sl - tl) - nl) / 10.0))
            h = np.ceil(q_bits * fill[i] / rate)
            f[F_RATE, e, i] = rate
            f[F_HOVER_ASSIGNED, e, i] = h
            ii[I_SERVED_NODE, e, i] = t
            b[B_SERVED, e, i] = True
        f[F_HOVER, e, i] = h
        retarget = (was and h <= 0.0) or (served and h <= 0.0)
        b[B_RETARGETED, e, i] = retarget
        any_retarget = any_retarget or retarget
    return any_retarget


@njit(inline="always", **_NJ)
def _retarget(e, node_pos, rates, buffers, end, c, ii, b, score):  # type: ignore[no-untyped-def]
    """:func:`~auvlab.tasks.data_collection.select_targets` for environment ``e``: AUVs in
    order, the best urgency − w · distance among the nodes no AUV targets."""
    cap, tdw = c[1], c[10]
    N = end.shape[1]
    for i in range(N):
        if not b[B_RETARGETED, e, i]:
            continue
        for j in range(rates.shape[1]):
            dn = _dist3(end[e, i, 0], end[e, i, 1], end[e, i, 2],
                        node_pos[e, j, 0], node_pos[e, j, 1], node_pos[e, j, 2])
            score[j] = rates[e, j] * buffers[e, j] / cap - tdw * dn
        for q in range(N):
            score[ii[I_TARGETS, e, q]] = -np.inf
        ii[I_TARGETS, e, i] = _argmax(score)


@njit(inline="always", **_NJ)
def _terms(e, i, node_pos, targets_in, start, end, seabed_end, power_w, culprits, c, w, f, b,  # type: ignore[no-untyped-def]
           row):
    """:func:`~auvlab.tasks.data_collection.reward_terms` and ``reward`` of AUV ``i`` of
    environment ``e``, into ``f``'s term rows, reward row and weighted-term rows."""
    dscale, ax, ay, margin, s_band, f_band, safe = c[11], c[12], c[13], c[14], c[15], c[16], c[17]
    t = targets_in[e, i]
    nx, ny, nz = node_pos[e, t, 0], node_pos[e, t, 1], node_pos[e, t, 2]
    px, py, pz = end[e, i, 0], end[e, i, 1], end[e, i, 2]
    d_prev = _dist3(start[e, i, 0], start[e, i, 1], start[e, i, 2], nx, ny, nz)
    f[F_TERMS + 0, e, i] = (d_prev - _dist3(px, py, pz, nx, ny, nz)) / dscale
    f[F_TERMS + 1, e, i] = 1.0 if b[B_SERVED, e, i] else 0.0
    p = power_w[e, i]
    f[F_TERMS + 2, e, i] = _neg(p) if p != p else 0.0 - p  # −P + 0.0; LLVM folds that to 0.0 − P
    # bounded border: the margin penalty at the nearest inside point, −1 outside
    ix = _min(ax, _max(0.0, px))
    iy = _min(ay, _max(0.0, py))
    bx = _min(ix - 0.0, ax - ix)
    by = _min(iy - 0.0, ay - iy)
    s = (0.0 + _max(margin - bx, 0.0)) + _max(margin - by, 0.0)
    out_in = 1.0 if (bx < 0.0 or by < 0.0) else 0.0
    out = 1.0 if (px < 0.0 or px > ax or py < 0.0 or py > ay) else 0.0
    f[F_TERMS + 3, e, i] = (_neg(s) - out_in) - out
    alt = seabed_end[e, i] - pz
    near = alt < pz
    f[F_TERMS + 4, e, i] = _neg(_max((s_band if near else f_band) - (alt if near else pz), 0.0))
    for j in range(end.shape[1]):  # summed as numpy sums the row (pairwise from 8 AUVs on)
        dij = _dist3(px, py, pz, end[e, j, 0], end[e, j, 1], end[e, j, 2])
        row[j] = _max(safe - dij, 0.0) * (0.0 if i == j else 1.0)
    f[F_TERMS + 5, e, i] = _neg(_sum(row))
    f[F_TERMS + 6, e, i] = -1.0 if culprits[e, i] else 0.0
    tot = 0.0
    for k in range(7):
        tot = tot + w[k] * f[F_TERMS + k, e, i]
        f[F_WEIGHTED + k, e, i] = w[8 + k] * f[F_TERMS + k, e, i]
    f[F_REWARD, e, i] = w[7] * tot


@njit(inline="always", **_NJ)
def _metrics(e, i, power, altitude, positions, contact, m_energy, m_danger, m_dist, m_coll,  # type: ignore[no-untyped-def]
             m_served, c, f, ii, b, seg):
    """:func:`~auvlab.tasks.data_collection.update_metrics` of AUV ``i`` of environment ``e``."""
    dt, d_danger = c[18], c[19]
    K = power.shape[2]
    f[F_ENERGY, e, i] = m_energy[e, i] + _sum(power[e, i]) * dt
    n_danger = 0
    for k in range(K):
        if altitude[e, i, k] < d_danger:
            n_danger += 1
    f[F_DANGER, e, i] = m_danger[e, i] + dt * np.float64(n_danger)
    for k in range(K):
        sx = positions[e, i, k + 1, 0] - positions[e, i, k, 0]
        sy = positions[e, i, k + 1, 1] - positions[e, i, k, 1]
        sz = positions[e, i, k + 1, 2] - positions[e, i, k, 2]
        seg[k] = math.sqrt((sx * sx + sy * sy) + sz * sz)
    f[F_DISTANCE, e, i] = m_dist[e, i] + _sum(seg)
    ii[I_COLLISIONS, e, i] = m_coll[e, i] + (1 if contact[e, i] else 0)
    ii[I_SERVED, e, i] = m_served[e, i] + (1 if b[B_SERVED, e, i] else 0)


@njit(**_NJ)
def _step_blocks(E, M, N):  # type: ignore[no-untyped-def]
    """:func:`data_collection_step`'s output blocks for E environments, M nodes, N AUVs."""
    return (np.empty((E, M)), np.zeros((N_F, E, N)), np.empty((5, E, N), np.int64),
            np.zeros((2, E, N), np.bool_), np.empty((2, E)), np.empty((2, E), np.int64),
            np.empty((E, N, 3)))


@njit(**_NJ)
def _step_env(e, node_pos, rates, buffers_in, arrivals, targets_in, hover_in, time_in, start,  # type: ignore[no-untyped-def]
              end, seabed_end, power_w, power, altitude, positions, culprits, contact, m_time,
              m_energy, m_danger, m_dist, m_coll, m_served, m_over, c, w, out, fill, row, score,
              seg):
    """Environment e of :func:`data_collection_step` into its blocks ``out`` (fill, row,
    score, seg: scratch of N, N, M and K items)."""
    buffers, f, ii, b, fe, ie, feat = out
    cap = c[1]
    M, N = rates.shape[1], targets_in.shape[1]
    n_over = 0  # (1) arrivals, clamped at capacity
    for j in range(M):
        v = buffers_in[e, j] + np.float64(arrivals[e, j])
        if v > cap:
            n_over += 1
        buffers[e, j] = _min(v, cap)
    any_retarget = _serve(e, node_pos, buffers, targets_in, hover_in, end, c, f, ii, b, fill)
    for i in range(N):  # served buffers empty after every fill was read
        if b[B_SERVED, e, i]:
            buffers[e, targets_in[e, i]] = 0.0
    if any_retarget:  # (4)
        _retarget(e, node_pos, rates, buffers, end, c, ii, b, score)
    fe[0, e] = time_in[e] + c[0]
    for i in range(N):
        _terms(e, i, node_pos, targets_in, start, end, seabed_end, power_w, culprits, c, w,
               f, b, row)
        _metrics(e, i, power, altitude, positions, contact, m_energy, m_danger, m_dist,
                 m_coll, m_served, c, f, ii, b, seg)
        feat[e, i, 0] = 2.0 * (buffers[e, ii[I_TARGETS, e, i]] / cap) - 1.0
        feat[e, i, 1] = 1.0 if f[F_HOVER, e, i] > 0.0 else -1.0
        feat[e, i, 2] = 2.0 * np.float64(n_over) / M - 1.0
    fe[1, e] = m_time[e] + c[20]
    ie[0, e] = n_over
    ie[1, e] = m_over[e] + n_over


@njit(**_NJ)
def data_collection_step(node_pos, rates, buffers_in, arrivals, targets_in, hover_in, time_in,  # type: ignore[no-untyped-def]
                         start, end, seabed_end, power_w, power, altitude, positions, culprits,
                         contact, m_time, m_energy, m_danger, m_dist, m_coll, m_served, m_over,
                         c, w):
    """One RL step of the data-collection task for ``E`` environments of ``N`` AUVs, ``M`` nodes.

    Args:
        node_pos, rates, buffers_in: the nodes, (E, M, 3) [m], (E, M) [1/s], (E, M) [packets].
        arrivals: (E, M) int64 Poisson arrivals of this step (drawn by the caller).
        targets_in, hover_in, time_in: the task state, (E, N) int64, (E, N) [s], (E,) [s].
        start, end: (E, N, 3) positions at the step's start and end [m].
        seabed_end: (E, N) seabed depth under ``end`` [m].
        power_w, power: (E, N) mean and (E, N, K) sub-step electrical power [W].
        altitude: (E, N, K) sub-step altitude [m]; positions: (E, N, K + 1, 3) [m].
        culprits, contact: (E, N) bool, caused a termination / touched another AUV.
        m_*: the episode accumulators (``CommonMetrics`` fields, then ``served``, ``overflows``).
        c, w: :func:`step_constants`.

    Returns:
        ``buffers`` (E, M); ``f`` (N_F, E, N) float (rows ``F_*``: hover_s, link rate, hover
        assigned, the 7 terms in :data:`TERM_NAMES` order, reward, energy_j, danger_time_s,
        distance_m, the 7 weighted terms ``scale · λ_i · R_i``); ``ii`` (5, E, N) int64 (rows
        ``I_*``: targets, served_node, held_targets, collisions, served); ``b`` (2, E, N) bool
        (rows ``B_*``: served, retargeted); ``fe`` (2, E): time_s and the metrics' time_s;
        ``ie`` (2, E) int64: overflows and the metrics' overflows; ``feat`` (E, N, 3): the new
        state's :func:`~auvlab.tasks.data_collection.task_features`. :func:`unpack_step` turns
        them into the numpy functions' dataclasses.
    """
    out = _step_blocks(rates.shape[0], rates.shape[1], targets_in.shape[1])
    N, M, K = targets_in.shape[1], rates.shape[1], power.shape[2]
    fill, row, score, seg = np.empty(N), np.empty(N), np.empty(M), np.empty(K)
    for e in range(rates.shape[0]):
        _step_env(e, node_pos, rates, buffers_in, arrivals, targets_in, hover_in, time_in,
                  start, end, seabed_end, power_w, power, altitude, positions, culprits,
                  contact, m_time, m_energy, m_danger, m_dist, m_coll, m_served, m_over, c, w,
                  out, fill, row, score, seg)
    return out


# a twin, not one body compiled twice: numba's disk cache does not key on parallel=True
@njit(cache=True, error_model="numpy", parallel=True)
def data_collection_step_parallel(node_pos, rates, buffers_in, arrivals, targets_in, hover_in,  # type: ignore[no-untyped-def]
                                  time_in, start, end, seabed_end, power_w, power, altitude,
                                  positions, culprits, contact, m_time, m_energy, m_danger,
                                  m_dist, m_coll, m_served, m_over, c, w):
    """:func:`data_collection_step` with the environments on numba's threads (each its own
    scratch; every environment's arithmetic is its own, so the same bits)."""
    out = _step_blocks(rates.shape[0], rates.shape[1], targets_in.shape[1])
    N, M, K = targets_in.shape[1], rates.shape[1], power.shape[2]
    for e in prange(rates.shape[0]):
        _step_env(e, node_pos, rates, buffers_in, arrivals, targets_in, hover_in, time_in,
                  start, end, seabed_end, power_w, power, altitude, positions, culprits,
                  contact, m_time, m_energy, m_danger, m_dist, m_coll, m_served, m_over, c, w,
                  out, np.empty(N), np.empty(N), np.empty(M), np.empty(K))
    return out


@njit(cache=True)
def auv_contact(positions, crash_distance_m):  # type: ignore[no-untyped-def]
    """:func:`auvlab.tasks.metrics.auv_contact`: (E, N, K, 3) positions [m] -> (E, N) bool, the
    AUVs within ``crash_distance_m`` of another at any sub-step (the same distances' bits)."""
    E, N, K = positions.shape[0], positions.shape[1], positions.shape[2]
    hit = np.zeros((E, N), np.bool_)
    for e in range(E):
        for a in range(N - 1):
            for q in range(a + 1, N):
                if hit[e, a] and hit[e, q]:
                    continue
                for k in range(K):
                    if _dist3(positions[e, a, k, 0], positions[e, a, k, 1], positions[e, a, k, 2],
                              positions[e, q, k, 0], positions[e, q, k, 1],
                              positions[e, q, k, 2]) < crash_distance_m:
                        hit[e, a] = True
                        hit[e, q] = True
                        break
    return hit


def drag_fit_constants(params: EnergyParams) -> NDArray[np.float64]:
    """The constants :func:`drag_fit_power` reads, as the numpy model computes them: ½ C S, the
    four η coefficients (cubic first), η's floor, P_hotel and the hover power."""
    c3, c2, c1, c0 = params.efficiency_coeffs
    return np.array([0.5 * params.drag_coefficient * params.drag_area, c3, c2, c1, c0,
                     params.efficiency_floor, params.hotel_power_w, params.hover_power_w],
                    dtype=np.float64)


@njit(**_NJ)
def _drag_fit_row(b, speed, hovering, c, p, mean):  # type: ignore[no-untyped-def]
    K = speed.shape[1]
    for k in range(K):
        if hovering[b]:
            p[b, k] = c[7]
            continue
        v = abs(speed[b, k])
        eta = _max(((c[1] * v + c[2]) * v + c[3]) * v + c[4], c[5])
        p[b, k] = c[0] * math.pow(v, 3.0) / eta + c[6]
    mean[b] = _sum(p[b]) / K


@njit(**_NJ)
def drag_fit_power(speed, hovering, c):  # type: ignore[no-untyped-def]
    """:func:`auvlab.tasks.energy.drag_fit_power` of (B, K) sub-step speeds [m/s] with (B,) hover
    flags, and its mean over the sub-steps (``ndarray.mean(axis=-1)``): (B, K), (B,) [W].
    ``V³`` is libm's ``pow`` as numpy's (``V·V·V`` differs in the last bit on ~26% of speeds)."""
    B, K = speed.shape
    p = np.empty((B, K))
    mean = np.empty(B)
    for b in range(B):
        _drag_fit_row(b, speed, hovering, c, p, mean)
    return p, mean


# a twin, not one body compiled twice: numba's disk cache does not key on parallel=True
@njit(cache=True, error_model="numpy", parallel=True)
def drag_fit_power_parallel(speed, hovering, c):  # type: ignore[no-untyped-def]
    """:func:`drag_fit_power` with the rows on numba's threads (the same bits)."""
    B, K = speed.shape
    p = np.empty((B, K))
    mean = np.empty(B)
    for b in prange(B):
        _drag_fit_row(b, speed, hovering, c, p, mean)
    return p, mean


def unpack_step(nodes: NodeField, out: tuple[NDArray[Any], ...]) -> tuple[Any, ...]:
    """:func:`data_collection_step`'s outputs as the numpy path's values.

    Args:
        nodes: the node field the step started from (positions and rates are unchanged).
        out: the kernel's return value.

    Returns:
        ``(state, events, terms, reward, metrics, weighted, features)``: the
        :class:`~auvlab.tasks.data_collection.DataCollectionState` and ``Events`` of
        :func:`~auvlab.tasks.data_collection.step`, the ``reward_terms`` dict, the reward, the
        updated ``DataCollectionMetrics``, the weighted terms by name (``info["reward_weighted"]``)
        and the new state's task features, all views of the kernel's blocks.
    """
    buffers, f, ii, b, fe, ie, feat = out
    state = DataCollectionState(NodeField(nodes.positions, nodes.rates, buffers),
                                ii[I_TARGETS], f[F_HOVER], fe[0])
    events = DataCollectionEvents(b[B_SERVED], ii[I_SERVED_NODE], f[F_RATE], f[F_HOVER_ASSIGNED],
                                  b[B_RETARGETED], ie[0], ii[I_HELD])
    terms = dict(zip(TERM_NAMES, f[F_TERMS:F_TERMS + 7], strict=True))
    metrics = DataCollectionMetrics(
        CommonMetrics(fe[1], f[F_ENERGY], f[F_DANGER], f[F_DISTANCE], ii[I_COLLISIONS]),
        ii[I_SERVED], ie[1])
    weighted = dict(zip(TERM_NAMES, f[F_WEIGHTED:F_WEIGHTED + 7], strict=True))
    return state, events, terms, f[F_REWARD], metrics, weighted, feat
