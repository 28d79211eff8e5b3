"""Compiled kernels of the environments: one RL step's sub-steps for a whole batch, and the sonar.

:func:`env_kernels` are :func:`auvlab.control.closed_loop.closed_loop_kernels` generalised to a
batch of *environments*: vehicle ``b`` belongs to environment ``b // n_auvs`` and sees that
environment's own sea (row ``b // n_auvs`` of a stacked ``(n_envs, L)`` packed-sea array, every
row from :func:`auvlab.sim.sea.kernels.pack_sea` with the same number of components) at that
environment's own clock ``t0[env]``. Per sub-step and vehicle: water velocity at the vehicle
(:func:`~auvlab.sim.sea.kernels.water_velocity_point`), plus the pre-drawn ADCP noise, into the
controller's law, then one vehicle sub-step (:func:`~auvlab.sim.vehicle.kernels.substep_trig`). The
law is bound in, as in ``closed_loop``. :func:`ideal_env_substeps`
is the same loop for the kinematic Ideal mode (:func:`auvlab.control.ideal.ideal_substep`).
Both log the state after every sub-step (what the metrics need: positions, altitude, power).

:func:`sonar_ranges` is :meth:`auvlab.sim.sensors.sonar.Sonar.ranges` compiled (same ray march,
same 24 bisection steps, same bilinear seabed and cylinder intersection); the numpy version
costs ~0.5 ms per vehicle, which alone would cap an environment at a few hundred steps per
second. The compiled march also skips the samples it can prove clear of the seabed (from the
grid's shallowest node and a bound on its slope, :func:`seabed_bounds`), which leaves every
range unchanged and cuts the lookups of a beam in open water from one per sample to a few;
:func:`halve_echo` decides most halvings from the seabed cell's quadratic instead of a lookup,
with the lookups' signs, so the same ranges.

:func:`assemble_observation` is paper Eq. (5) from the sensor readings in one pass (body-frame
rotations, quaternion with IMU noise, scaling, other AUVs); its numpy reference is
``BatchedCore._assemble_numpy``. It replaces about 30 small numpy calls per step (``auvlab
bench env``: the single environment 1.38x faster together with the sonar change).
:func:`observe_few` is the whole observation of a few vehicles without USBL in one call: each
environment's standard normals drawn, the measured depth and IMU noise made from them, the
sonar and the assembly (``auvlab bench ab``, 2026-12-18: the single environment 1.24x faster
together with the env kernel's last measured water velocity and divergence flags).

:func:`action_references` (paper Eq. (6) and station keeping), :func:`limit_checks` (the
termination limits) and :func:`usv_follow` (the USV's move) are small NumPy pieces of every step
compiled; :func:`data_collection_step_drawing` draws a
few environments' Poisson arrivals and runs :func:`auvlab.tasks.kernels.data_collection_step` on
them in the same call.

``tests/envs/test_kernels.py`` holds each kernel equal to its numpy reference (the task step's:
``tests/tasks/test_task_kernels.py``).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit, prange

from auvlab.control.base import (
    N_REF,
    REF_DEPTH_MODE,
    REF_HEADING_MODE,
    REF_N,
    REF_PSI,
    REF_PSI_DOT,
    REF_THETA,
    REF_Z,
)
from auvlab.control.closed_loop import log_state
from auvlab.control.ideal import ideal_substep
from auvlab.control.s_surface import (
    LANES,
    LX_ETA,
    LX_NU,
    LX_REF,
    LX_UA,
    LX_VW,
    N_LANE_ROW,
    N_LX,
)
from auvlab.control.s_surface import N_CS as N_CS_LANES
from auvlab.envs.draws import poisson_row, standard_normal_row, valid_means
from auvlab.sim.sea.kernels import (
    water_velocity_point,
    wave_work,
    wave_work_into,
    wave_work_size,
)
from auvlab.sim.vehicle.kernels import attitude_trig, body_to_ned_trig, substep_trig
from auvlab.tasks.kernels import data_collection_step

__all__ = [
    "env_kernels",
    "lane_scratch",
    "lanes_in",
    "lane_vehicle_in",
    "lanes_state_out",
    "ideal_env_substeps",
    "sonar_ranges",
    "bilinear_depth",
    "seabed_bounds",
    "seabed_depths",
    "halve_echo",
    "assemble_observation",
    "assemble_observation_parallel",
    "observe_few",
    "OBSERVE_FEW_BELOW",
    "action_references",
    "usv_follow",
    "data_collection_step_drawing",
    "limit_checks",
    "LIMITS",
]


@njit(cache=True, inline="always")
def _speed_through_water(cph, sph, cth, sth, cps, sps, v, vw):  # type: ignore[no-untyped-def]
    """‖ν_r[0:3]‖ = ‖ν[0:3] − R(Θ)ᵀ v_w‖ [m/s] (Fossen 2021 Eq. 10.1 with Eq. 2.18), given
    cos/sin of the attitude (phi, theta, psi)."""
    uc = cps * cth * vw[0] + sps * cth * vw[1] - sth * vw[2]
    vc = ((-sps * cph + cps * sth * sph) * vw[0] + (cps * cph + sph * sth * sps) * vw[1]
          + cth * sph * vw[2])
    wc = ((sps * sph + cps * cph * sth) * vw[0] + (-cps * sph + sth * sps * cph) * vw[1]
          + cth * cph * vw[2])
    du, dv, dw = v[0] - uc, v[1] - vc, v[2] - wc
    return math.sqrt(du * du + dv * dv + dw * dw)


@njit(cache=True, inline="always")
def _flow_knot(sea, e, v, c1, s1, c2, s2, c3, s3, t, h, work):  # type: ignore[no-untyped-def]
    """Water velocity [m/s] where the vehicle will be after ``h`` seconds, at time t + h.

    The position is predicted with the velocity over ground held: p + h J_1(Theta) nu[0:3]
    (Fossen 2021 Eq. 2.18), given cos/sin of the attitude (phi, theta, psi). With the flow at
    the previous knot, this brackets the ``m`` sub-steps of ``EnvOptions.flow_every``.
    """
    xd, yd, zd = body_to_ned_trig(c1, s1, c2, s2, c3, s3, v[0], v[1], v[2])
    return water_velocity_point(sea, e[0] + h * xd, e[1] + h * yd, e[2] + h * zd, t + h, work)


@njit(cache=True, inline="always")
def _substep_water(sea, e, v, c1, s1, c2, s2, c3, s3, t, k, m, n_sub, dt, work, kn, o):  # type: ignore[no-untyped-def]
    """The NED water velocity sub-step k uses [m/s]: the field at the vehicle (m = 1), or, for
    ``flow_every`` m > 1, linear in time between knots every m sub-steps (:func:`_flow_knot`).
    ``kn[o:o + 7]`` holds the two knots' flows and the segment's length in sub-steps; before
    sub-step 0 set ``kn[o + 3:o + 6]`` to the field at the call's start."""
    if m == 1:
        return water_velocity_point(sea, e[0], e[1], e[2], t, work)
    j = k % m  # sub-step within the segment
    if j == 0:
        kn[o], kn[o + 1], kn[o + 2] = kn[o + 3], kn[o + 4], kn[o + 5]
        kn[o + 6] = min(m, n_sub - k)
        kn[o + 3], kn[o + 4], kn[o + 5] = _flow_knot(sea, e, v, c1, s1, c2, s2, c3, s3, t,
                                                     kn[o + 6] * dt, work)
    f = j / kn[o + 6]
    return (kn[o] + (kn[o + 3] - kn[o]) * f, kn[o + 1] + (kn[o + 4] - kn[o + 1]) * f,
            kn[o + 2] + (kn[o + 5] - kn[o + 2]) * f)


@njit(cache=True, inline="always")
def _log_substep(b, k, e, v, a, vw, c1, s1, c2, s2, c3, s3, depth, grid, idx, idy,  # type: ignore[no-untyped-def]
                 le, ln, la, lv, ls, lh):
    """Vehicle b's logs of sub-step k (the kernels' ``log_*`` arrays, indexed, not viewed): the
    state after it, the flow it used, the speed through the water and the altitude (given
    cos/sin of the new attitude)."""
    log_state(b, k, e, v, a, vw, le, ln, la, lv)
    ls[b, k] = _speed_through_water(c1, s1, c2, s2, c3, s3, v, vw)
    lh[b, k] = bilinear_depth(depth, grid[0], grid[1], grid[2], grid[3], e[0], e[1], idx,
                           idy) - e[2]


@njit(cache=True, inline="always")
def _finite_pose(e):  # type: ignore[no-untyped-def]
    finite = True
    for i in range(6):
        finite = finite and math.isfinite(e[i])
    return finite


# Not cached: numba's on-disk index for kernels keyed on a dispatcher-typed argument (the law)
# raised "ReferenceError: underlying object has vanished" on save after the laws' code changed
# (seen twice while developing). Compiling per process costs seconds and is always correct.
@njit(inline="always")
def _one_vehicle(law, cp, c, p, sea, e, v, a, r, noise_b, t0, dt, n_sub, method, m, b,  # type: ignore[no-untyped-def]
                 le, ln, la, lv, vw, vm, uc, depth, grid, ls, lh):
    # libm cos/sin of the attitude, computed once per sub-step: after a sub-step they serve its
    # speed log and the next sub-step's dynamics (the law between them does not move the
    # vehicle), where each needed its own six before
    c1, s1, c2, s2, c3, s3 = attitude_trig(e)
    idx, idy = _exact_inverse(grid[2]), _exact_inverse(grid[3])
    work = wave_work(sea)
    kn = np.empty(7)
    if m > 1:
        kn[3], kn[4], kn[5] = water_velocity_point(sea, e[0], e[1], e[2], t0, work)
    for k in range(n_sub):
        vn, ve, vd = _substep_water(sea, e, v, c1, s1, c2, s2, c3, s3, t0 + k * dt, k, m,
                                    n_sub, dt, work, kn, 0)
        vw[0], vw[1], vw[2] = vn, ve, vd
        vm[0] = vn + noise_b[k, 0]
        vm[1] = ve + noise_b[k, 1]
        vm[2] = vd + noise_b[k, 2]
        law(cp, c, e, v, a, r, vm, dt, uc)
        substep_trig(p, e, v, a, uc, vw, dt, method, c1, s1, c2, s2, c3, s3)
        c1, s1, c2, s2, c3, s3 = attitude_trig(e)  # the new attitude
        _log_substep(b, k, e, v, a, vw, c1, s1, c2, s2, c3, s3, depth, grid, idx, idy, le, ln,
                     la, lv, ls, lh)
    return not _finite_pose(e)


# A lane chunk's float64 scratch: X, S, U of the lanes law, each lane's attitude cos/sin (T),
# flow knots (kn), true flow (vw) and commands (uc)
_SC_X = 0
_SC_S = _SC_X + N_LX * LANES
_SC_U = _SC_S + N_CS_LANES * LANES
_SC_T = _SC_U + 3 * LANES
_SC_KN = _SC_T + 6 * LANES
_SC_VW = _SC_KN + 7 * LANES
_SC_UC = _SC_VW + 3 * LANES
_SC_LEN = _SC_UC + 3 * LANES


def lane_scratch(n_vehicles: int, seas: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scratch a lanes kernel of :func:`env_kernels` takes for ``n_vehicles`` in ``seas``
    (allocated here: that kernel is compiled without numba's reference counting, and so must
    not allocate). Any kernel call may overwrite it."""
    chunks = max(1, -(-n_vehicles // LANES))
    return (np.empty((chunks, _SC_LEN)),
            np.empty((chunks, LANES, wave_work_size(seas[0]) if seas.size else 0),
                     dtype=np.float32),
            np.empty((chunks, LANES, N_LANE_ROW)))


@njit(cache=True, inline="always")
def lanes_in(cs, eta, nu, ua, ref, lo, n, X, S):  # type: ignore[no-untyped-def]
    """Vehicles lo .. lo + n - 1 into the lanes (X, S of the lanes law), before a run of
    sub-steps; lanes beyond n repeat vehicle lo (finite inputs; their results are not used)."""
    L = LANES
    for j in range(L):
        b = lo + (j if j < n else 0)
        for i in range(N_CS_LANES):
            S[i * L + j] = cs[b, i]
        for i in range(N_REF):
            X[(LX_REF + i) * L + j] = ref[b, i]
        lane_vehicle_in(X, j, eta[b], nu[b], ua[b], 0.0, 0.0, 0.0)


@njit(cache=True, inline="always")
def lane_vehicle_in(X, j, e, v, a, vn, ve, vd):  # type: ignore[no-untyped-def]
    """Lane j's sub-step inputs: pose e, velocity v, actuators a and the ADCP reading (vn, ve,
    vd) [m/s]."""
    L = LANES
    for i in range(6):
        X[(LX_ETA + i) * L + j] = e[i]
        X[(LX_NU + i) * L + j] = v[i]
    for i in range(3):
        X[(LX_UA + i) * L + j] = a[i]
    X[LX_VW * L + j] = vn
    X[(LX_VW + 1) * L + j] = ve
    X[(LX_VW + 2) * L + j] = vd


@njit(cache=True, inline="always")
def lanes_state_out(S, cs, lo, n):  # type: ignore[no-untyped-def]
    """The lanes' controller state back into rows lo .. lo + n - 1 of ``cs``."""
    L = LANES
    for j in range(n):
        for i in range(N_CS_LANES):
            cs[lo + j, i] = S[i * L + j]


@njit(inline="always")
def _lane_chunk(lanes, cp, cs, p, seas, n_auvs, eta, nu, ua, ref, noise, t0, dt, n_sub,  # type: ignore[no-untyped-def]
                method, m, log_eta, log_nu, log_ua, log_vw, depth, grid, log_speed, log_alt,
                vw_meas, diverged, c, scratch):
    """:func:`_one_vehicle` for chunk c, vehicles lo = c LANES .. lo + n - 1 (n <= LANES), at
    once, sub-step by sub-step, the law over lanes (``lanes``:
    :func:`~auvlab.control.s_surface.s_surface_lanes`): per vehicle the same operations in the
    same order, so the same bits. ``scratch``: :func:`lane_scratch` (28 arguments: a call with
    more compiles to ``*args``, which numba cannot inline)."""
    L = LANES
    lo = c * L
    n = min(L, eta.shape[0] - lo)
    sc, work, R = scratch[0][c], scratch[1][c], scratch[2][c]
    X, S, U = sc[_SC_X:_SC_S], sc[_SC_S:_SC_U], sc[_SC_U:_SC_T]
    T, kn = sc[_SC_T:_SC_KN], sc[_SC_KN:_SC_VW]  # each lane's attitude cos/sin; its knots
    idx, idy = _exact_inverse(grid[2]), _exact_inverse(grid[3])
    lanes_in(cs, eta, nu, ua, ref, lo, n, X, S)
    for j in range(n):
        b = lo + j
        sea, e = seas[b // n_auvs], eta[b]
        wave_work_into(sea, work[j])
        T[6 * j], T[6 * j + 1], T[6 * j + 2], T[6 * j + 3], T[6 * j + 4], T[6 * j + 5] = (
            attitude_trig(e))
        if m > 1:
            kn[7 * j + 3], kn[7 * j + 4], kn[7 * j + 5] = water_velocity_point(
                sea, e[0], e[1], e[2], t0[b // n_auvs], work[j])
    for k in range(n_sub):
        for j in range(n):
            b = lo + j
            env = b // n_auvs
            e, v = eta[b], nu[b]
            t = 6 * j
            vn, ve, vd = _substep_water(seas[env], e, v, T[t], T[t + 1], T[t + 2], T[t + 3],
                                        T[t + 4], T[t + 5], t0[env] + k * dt, k, m, n_sub, dt,
                                        work[j], kn, 7 * j)
            o = _SC_VW + 3 * j
            sc[o], sc[o + 1], sc[o + 2] = vn, ve, vd
            lane_vehicle_in(X, j, e, v, ua[b], vn + noise[b, k, 0], ve + noise[b, k, 1],
                            vd + noise[b, k, 2])
        lanes(cp, X, S, U, dt, n, R)
        for j in range(n):
            b = lo + j
            e, v, a = eta[b], nu[b], ua[b]
            t, o, q = 6 * j, _SC_VW + 3 * j, _SC_UC + 3 * j
            sc[q], sc[q + 1], sc[q + 2] = U[j], U[L + j], U[2 * L + j]
            vw = sc[o:o + 3]
            substep_trig(p, e, v, a, sc[q:q + 3], vw, dt, method, T[t], T[t + 1], T[t + 2],
                         T[t + 3], T[t + 4], T[t + 5])
            c1, s1, c2, s2, c3, s3 = attitude_trig(e)  # the new attitude
            T[t], T[t + 1], T[t + 2], T[t + 3], T[t + 4], T[t + 5] = c1, s1, c2, s2, c3, s3
            _log_substep(b, k, e, v, a, vw, c1, s1, c2, s2, c3, s3, depth, grid, idx, idy,
                         log_eta, log_nu, log_ua, log_vw, log_speed, log_alt)
    lanes_state_out(S, cs, lo, n)
    for j in range(n):
        b = lo + j
        for i in range(3):
            vw_meas[b, i] = X[(LX_VW + i) * L + j]  # the last sub-step's ADCP reading
        diverged[b] = not _finite_pose(eta[b])


def env_kernels(law, flow_every=1, lanes=None):  # type: ignore[no-untyped-def]
    """The environment sub-step kernels with ``law`` and ``flow_every`` bound in:
    ``(parallel, serial)``.

    Each kernel is ``kernel(cp, cs, p, seas, n_auvs, eta, nu, ua, ref, noise, t0, dt, n_sub,
    method, log_eta, log_nu, log_ua, log_vw, depth, grid, log_speed, log_alt, vw_meas,
    diverged)`` and runs
    ``n_sub`` closed-loop sub-steps of every vehicle of every environment, in place
    (``prange`` over vehicles in ``parallel``; ``serial`` is one thread, for small batches):

    * cp: packed gains of the law ``law(cp, cs, eta, nu, ua, ref, vw_meas, dt, uc_out)``.
      cs: (B, n_state) controller state, mutated.
    * p: packed vehicle constants (:meth:`Remus100Params.pack`).
    * seas: (n_envs, L) packed seas, one row per environment.
    * n_auvs: vehicles per environment; B = n_envs · n_auvs, vehicle b in env b // n_auvs.
    * eta, nu: (B, 6); ua: (B, 3); mutated (state after the last sub-step).
    * ref: (B, N_REF) references held over the sub-steps.
    * noise: (B, n_sub, 3) ADCP noise [m/s] added to the true water velocity.
    * t0: (n_envs,) time of the first sub-step [s]; dt: sub-step [s]; method: 0 Euler, 1 RK4.
    * log_eta, log_nu: (B, n_sub, 6); log_ua, log_vw: (B, n_sub, 3): the state after each
      sub-step and the NED water velocity the sub-step used (the true flow where flow_every
      is 1, the interpolated flow otherwise).
    * depth: (nx, ny) seabed grid; grid: [x0, y0, dx, dy] of it
      (:class:`~auvlab.sim.terrain.Bathymetry`).
    * log_speed: (B, n_sub) speed through the water after each sub-step [m/s].
    * log_alt: (B, n_sub) altitude above the seabed after each sub-step [m].
    * vw_meas: (B, 3) written: the last sub-step's ADCP-measured water velocity (true plus
      noise, what the law saw; the observation reports it) [m/s].
    * diverged: (B,) bool, written: whether the vehicle's pose is no longer finite.

    ``flow_every`` (``EnvOptions.flow_every``): 1 evaluates the wave field at every sub-step;
    m > 1 at the call's start and then every m sub-steps where the vehicle is predicted to be m
    sub-steps on (:func:`_flow_knot`), linearly interpolated in time in between (a last, shorter
    segment when m does not divide n_sub): 1 + ceil(n_sub / m) evaluations instead of n_sub.

    The law is bound in, not passed, for the reason of
    :func:`auvlab.control.closed_loop.closed_loop_kernels` (numba types a dispatcher argument
    on every call); compiled once per law, ``flow_every`` and process, not cached on disk
    (closures). ``flow_every`` is a constant of the closure, so that with 1 the compiler drops
    the interpolation and the loop is the exact one (as an argument it cost ~4.5% of
    ``auvlab bench ab``'s ``env-kernel``).
    """
    return _env_kernels(law, int(flow_every), lanes)


@functools.cache
def _env_kernels(law, m, lanes):  # type: ignore[no-untyped-def]

    # one body compiled twice (prange is range where parallel is off); safe only because these
    # closures are not cached on disk (see _sonar_parallel in auvlab.envs.kernels)
    if lanes is None:
        def kernel(cp, cs, p, seas, n_auvs, eta, nu, ua, ref, noise, t0, dt, n_sub, method,  # type: ignore[no-untyped-def]
                   log_eta, log_nu, log_ua, log_vw, depth, grid, log_speed, log_alt, vw_meas,
                   diverged, scratch):
            for b in prange(eta.shape[0]):
                env = b // n_auvs
                diverged[b] = _one_vehicle(
                    law, cp, cs[b], p, seas[env], eta[b], nu[b], ua[b], ref[b], noise[b],
                    t0[env], dt, n_sub, method, m, b, log_eta, log_nu, log_ua, log_vw,
                    np.empty(3), vw_meas[b], np.empty(3), depth, grid, log_speed, log_alt)

        return njit(parallel=True)(kernel), njit(kernel)

    def lane_kernel(cp, cs, p, seas, n_auvs, eta, nu, ua, ref, noise, t0, dt, n_sub, method,  # type: ignore[no-untyped-def]
                    log_eta, log_nu, log_ua, log_vw, depth, grid, log_speed, log_alt, vw_meas,
                    diverged, scratch):
        for c in prange((eta.shape[0] + LANES - 1) // LANES):
            _lane_chunk(lanes, cp, cs, p, seas, n_auvs, eta, nu, ua, ref, noise, t0, dt, n_sub,
                        method, m, log_eta, log_nu, log_ua, log_vw, depth, grid, log_speed,
                        log_alt, vw_meas, diverged, c, scratch)

    # no reference counting: the sub-step loop makes a dozen array views per vehicle, each an
    # atomic increment and decrement with it (the lanes' gain, ~45 ns a sub-step, was gone)
    return njit(parallel=True, _nrt=False)(lane_kernel), njit(_nrt=False)(lane_kernel)


@njit(cache=True)
def ideal_env_substeps(cp, seas, n_auvs, eta, nu, ref, t0, dt, n_sub, log_eta, log_nu,  # type: ignore[no-untyped-def]
                       log_vw, depth, grid, log_speed, log_alt):
    """Kinematic Ideal-mode sub-steps (no hydrodynamics; the water does not move the vehicle).

    The true water velocity at each sub-step is still logged (the ADCP observation reports it);
    the logged speed is the speed over ground (the water does not act). Shapes as
    :func:`env_kernels`; ``log_ua`` is not needed (no actuators).
    """
    for b in range(eta.shape[0]):
        env = b // n_auvs
        e, v = eta[b], nu[b]
        work = wave_work(seas[env])
        for k in range(n_sub):
            vn, ve, vd = water_velocity_point(seas[env], e[0], e[1], e[2], t0[env] + k * dt,
                                              work)
            ideal_substep(cp, e, v, ref[b], dt)
            for i in range(6):
                log_eta[b, k, i] = e[i]
                log_nu[b, k, i] = v[i]
            log_vw[b, k, 0] = vn
            log_vw[b, k, 1] = ve
            log_vw[b, k, 2] = vd
            log_speed[b, k] = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            log_alt[b, k] = bilinear_depth(depth, grid[0], grid[1], grid[2], grid[3], e[0],
                                           e[1]) - e[2]


@njit(cache=True, inline="always")
def _exact_inverse(d):  # type: ignore[no-untyped-def]
    """``1 / d`` if ``v * (1 / d)`` is ``v / d`` bit for bit for every v, else 0.0.

    That holds when d is a power of two (1/d is then exact, so the product and the quotient are
    the same real number, rounded once): the seabed grids' 2 m spacing is. A division costs ~13
    cycles of latency, a multiplication 3, on every seabed lookup of the sonar's bisections.
    """
    if not d > 0.0:  # also NaN: the lookup divides (as it always did)
        return 0.0
    m, _ = math.frexp(d)
    inv = 1.0 / d
    return inv if m == 0.5 and math.isfinite(inv) else 0.0


@njit(cache=True, inline="always")
def _grid_coord(x, x0, dx, idx):  # type: ignore[no-untyped-def]
    """Grid coordinate (x - x0) / dx of a lookup, by ``idx`` (:func:`_exact_inverse`) unless 0."""
    return (x - x0) * idx if idx != 0.0 else (x - x0) / dx


@njit(cache=True, inline="always")
def bilinear_depth(depth, x0, y0, dx, dy, x, y, idx=0.0, idy=0.0):  # type: ignore[no-untyped-def]
    """Seabed depth at (x, y), as :meth:`auvlab.sim.terrain.Bathymetry.depth_at` (clamped);
    ``idx``/``idy``: :func:`_exact_inverse` of dx/dy (0.0: divide)."""
    nx, ny = depth.shape
    gx, gy = _grid_coord(x, x0, dx, idx), _grid_coord(y, y0, dy, idy)
    fx = min(max(gx, 0.0), nx - 1.0)
    fy = min(max(gy, 0.0), ny - 1.0)
    i = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    tx = fx - i
    ty = fy - j
    return ((1 - tx) * (1 - ty) * depth[i, j] + tx * (1 - ty) * depth[i + 1, j]
            + (1 - tx) * ty * depth[i, j + 1] + tx * ty * depth[i + 1, j + 1])


@njit(cache=True)
def seabed_depths(depth, x0, y0, dx, dy, xy, out):  # type: ignore[no-untyped-def]
    """:func:`bilinear_depth` at each (north, east) row of ``xy`` into ``out``, which is
    :meth:`auvlab.sim.terrain.Bathymetry.depth_at` bit for bit (the same operations in the same
    order); returns False, with ``out`` partly written, at the first point that is not finite
    (the numpy lookup decides what those give)."""
    for n in range(xy.shape[0]):
        x, y = xy[n, 0], xy[n, 1]
        if not (math.isfinite(x) and math.isfinite(y)):
            return False
        out[n] = bilinear_depth(depth, x0, y0, dx, dy, x, y)
    return True


@njit(cache=True)
def _ray_cylinders(ox, oy, dxr, dyr, centers, radii, max_range):  # type: ignore[no-untyped-def]
    out = max_range
    a = dxr * dxr + dyr * dyr
    for m in range(radii.shape[0]):
        px = ox - centers[m, 0]
        py = oy - centers[m, 1]
        b = px * dxr + py * dyr
        c = px * px + py * py - radii[m] * radii[m]
        if c <= 0.0:
            return 0.0
        disc = b * b - a * c
        if disc >= 0.0 and a > 1e-12:
            s = (-b - math.sqrt(max(disc, 0.0))) / a
            if s >= 0.0 and s < out:
                out = s
    return out


def sonar_ranges(eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step, out,  # type: ignore[no-untyped-def]
                 bounds=None):
    """Exact sonar ranges of a batch, as :meth:`auvlab.sim.sensors.sonar.Sonar.ranges`.

    Args:
        eta: (B, 6) poses [m, rad].
        beams: (n_beams, 3) unit beam directions in the body frame.
        depth, x0, y0, dx, dy: the seabed grid (:class:`~auvlab.sim.terrain.Bathymetry`).
        centers: (M, 2) cylinder axes [m]; radii: (M,) [m].
        max_range: range reported for no echo [m]; step: ray-march step [m].
        out: (B, n_beams) ranges [m], written.
        bounds: :func:`seabed_bounds` of ``depth`` (computed when None; pass it to save the
            scan of the grid). ``(-inf, inf)`` turns the skipping off.
    """
    d_min, slope = seabed_bounds(depth, dx, dy) if bounds is None else bounds
    kern = _sonar_serial if eta.shape[0] < 32 else _sonar_parallel
    kern(eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step, d_min, slope, out)


def seabed_bounds(depth: np.ndarray, dx: float, dy: float) -> tuple[float, float]:
    """(shallowest node depth [m], bound on the bilinear seabed's slope |grad depth| [-]).

    Inside a cell the bilinear x-derivative is a convex combination of the cell's two x-edge
    differences over dx (likewise y), so ``sqrt(Lx^2 + Ly^2)`` with L the largest edge
    difference over the spacing bounds the gradient everywhere (zero outside the clamped grid).
    """
    lx = float(np.abs(np.diff(depth, axis=0)).max(initial=0.0)) / dx
    ly = float(np.abs(np.diff(depth, axis=1)).max(initial=0.0)) / dy
    return float(np.min(depth)), math.hypot(lx, ly) * (1.0 + 1e-9)


# The march skips samples that provably lie above the seabed, so every range is unchanged (the
# first sample at or below the seabed, and the sample before it that brackets the bisection, are
# the same): along a ray the clearance (seabed depth - ray depth) falls at most at the rate
# dzr + slope * |horizontal direction| per metre, so from a sample with clearance c the next
# c / rate metres are clear. Above the shallowest node the clearance is at least d_min - z, with
# no lookup. _CLEAR_MARGIN covers the lookup's rounding (~1e-14 m at 60 m).
_CLEAR_MARGIN = 1e-9  # [m]


@njit(cache=True)
def _sonar_vehicle(b, eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step,  # type: ignore[no-untyped-def]
                   d_min, slope, out):
    """Every beam of vehicle ``b`` (the body of both batch sonar kernels below).

    Two passes: the march brackets each beam's first echo between two samples, then
    :func:`halve_echo` bisects each bracketed beam (24 halvings, most decided without a seabed
    lookup, with the lookups' signs). Until 2026-12-18 the halvings were lookups run in lockstep
    over the beams, so that their dependent chains overlapped; with few lookups left, one beam
    after another is as fast.
    """
    n_b = beams.shape[0]
    n_s = int(math.ceil((max_range + step) / step - 1e-12))
    # np.arange(0, max_range + step, step) has ceil((max_range + step) / step) samples
    z_clear = d_min - _CLEAR_MARGIN
    cph, sph, cth, sth, cps, sps = attitude_trig(eta[b])
    ox, oy, oz = eta[b, 0], eta[b, 1], eta[b, 2]
    idx, idy = _exact_inverse(dx), _exact_inverse(dy)
    # per beam: NED direction (3), bracket (lo, hi) of the echo, range; bracketed beams listed
    work = np.empty((6, n_b))
    todo = np.empty(n_b, dtype=np.int64)
    n_todo = 0
    for n in range(n_b):
        bx, by, bz = beams[n, 0], beams[n, 1], beams[n, 2]
        dxr, dyr, dzr = body_to_ned_trig(cph, sph, cth, sth, cps, sps, bx, by, bz)
        work[0, n], work[1, n], work[2, n] = dxr, dyr, dzr
        # clearance lost per sample, at most
        rate = (dzr + slope * math.sqrt(dxr * dxr + dyr * dyr)) * step
        # c * (1 / rate) can round one ulp above c / rate, so int() may skip one sample more
        # where c / rate is within an ulp of an integer: that sample is still clear, by
        # _CLEAR_MARGIN, so the ranges do not change, and the march's chain loses a division.
        # (1 / rate overflows only for a subnormal rate; min() then skips to the end, correctly.)
        irate = 1.0 / rate if rate > 0.0 else 0.0
        r = max_range
        prev = 0.0
        k = 0
        while k < n_s:
            s = min(k * step, max_range)
            zs = oz + s * dzr
            if zs < z_clear:
                c = d_min - zs  # no lookup: every node is at least this deep
            else:
                g = zs - bilinear_depth(depth, x0, y0, dx, dy, ox + s * dxr, oy + s * dyr,
                                        idx, idy)
                if g >= 0.0:
                    if k == 0:
                        r = 0.0
                    else:
                        work[3, n], work[4, n] = prev, s  # bisected below
                        todo[n_todo] = n
                        n_todo += 1
                    break
                c = -g
            c -= _CLEAR_MARGIN
            # samples after k that are provably clear; a NaN (a non-finite pose) skips none
            if not c > 0.0:
                skip = 0
            elif not rate > 0.0:
                skip = n_s if rate <= 0.0 else 0
            elif c >= rate * n_s:
                skip = n_s
            else:
                skip = int(min(c * irate, float(n_s)))
            k += skip
            prev = min(k * step, max_range) if skip else s
            k += 1
        work[5, n] = r
    for i in range(n_todo):
        n = todo[i]
        work[5, n] = halve_echo(work[3, n], work[4, n], ox, oy, oz, work[0, n], work[1, n],
                                work[2, n], depth, x0, y0, dx, dy, idx, idy, _SIGN_MARGIN)
    for n in range(n_b):
        r = work[5, n]
        if radii.shape[0] > 0:
            r = min(r, _ray_cylinders(ox, oy, work[0, n], work[1, n], centers, radii, max_range))
        out[b, n] = r


# Beyond _SIGN_MARGIN times the cell's scale (_cell_polynomial) the cell polynomial's sign is
# the lookup's: the two differ by rounding only, a few eps (2.2e-16) times that scale, and
# 1e-12 is ~4,500 eps (tests/envs/test_kernels.py measures the difference). Below _SCALE_MIN
# the margin would reach subnormal numbers, whose rounding is absolute, not relative.
_SIGN_MARGIN = 1e-12
_SCALE_MIN = 1e-280


@njit(cache=True, inline="always")
def _grid_axis(g, n):  # type: ignore[no-untyped-def]
    """(cell, regime) of a grid coordinate as :func:`bilinear_depth` clamps it: regime -1 below
    the grid (fraction 0 in cell 0), 1 above it (fraction 1 in cell n - 2), 0 inside."""
    if g < 0.0:
        return 0, -1
    if g > n - 1.0:
        return n - 2, 1
    return min(int(g), n - 2), 0


@njit(cache=True, inline="always")
def _cell_polynomial(lo, hi, ox, oy, oz, dxr, dyr, dzr, depth, x0, y0, dx, dy, idx, idy):  # type: ignore[no-untyped-def]
    """``(ok, c0, c1, c2, scale)``: whether the ray's bracket [lo, hi] lies in one seabed cell,
    the clearance ``oz + s dzr - depth`` there as ``c0 + u (c1 + u c2)`` in u = s - lo, and the
    size [m] of the terms whose rounding the lookup and the polynomial differ by.

    Every lookup between the bracket's ends then falls in that cell: the grid coordinate of
    ``o + s d`` is monotone in s in floating point too (each rounded operation is, for either
    sign of d and of the spacing), so a point between the ends has a cell (and clamping)
    between theirs. Inside one cell the bilinear depth along a ray is a quadratic in s.

    Not ok also where the polynomial could overflow over the bracket or the margin would be
    subnormal (grids of absurd spacing or depth): the lookups then decide every halving.
    """
    nx, ny = depth.shape
    # the coordinates a lookup at lo and at hi forms (its call sites pass o + s d)
    ax, ay = _grid_coord(ox + lo * dxr, x0, dx, idx), _grid_coord(oy + lo * dyr, y0, dy, idy)
    bx, by = _grid_coord(ox + hi * dxr, x0, dx, idx), _grid_coord(oy + hi * dyr, y0, dy, idy)
    if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(bx) and math.isfinite(by)):
        return False, 0.0, 0.0, 0.0, 0.0
    i, rx = _grid_axis(ax, nx)
    j, ry = _grid_axis(ay, ny)
    i2, rx2 = _grid_axis(bx, nx)
    j2, ry2 = _grid_axis(by, ny)
    if i != i2 or rx != rx2 or j != j2 or ry != ry2:
        return False, 0.0, 0.0, 0.0, 0.0
    # fractions at lo and their rates per metre of ray (0 where the grid is clamped)
    tx = ax - i if rx == 0 else (0.0 if rx < 0 else 1.0)
    ty = ay - j if ry == 0 else (0.0 if ry < 0 else 1.0)
    vx = dxr / dx if rx == 0 else 0.0
    vy = dyr / dy if ry == 0 else 0.0
    d00, d10, d01, d11 = depth[i, j], depth[i + 1, j], depth[i, j + 1], depth[i + 1, j + 1]
    da, db, dd = d10 - d00, d01 - d00, d00 - d10 - d01 + d11
    c0 = oz + lo * dzr - (d00 + da * tx + db * ty + dd * tx * ty)
    c1 = dzr - (da * vx + db * vy + dd * (tx * vy + ty * vx))
    c2 = -dd * vx * vy
    # the world and grid coordinates (in cells) times the depth differences they weigh, the
    # depths, the ray's z (|s d| <= |s| (|dx| + |dy| + |dz|): any direction, not only unit ones)
    reach = abs(hi) * (abs(dxr) + abs(dyr) + abs(dzr) + 1.0)
    cells = ((abs(ox) + abs(oy) + 2.0 * reach) / min(abs(dx), abs(dy))
             + abs(ax) + abs(ay) + abs(bx) + abs(by))
    scale = ((cells + 4.0) * (abs(da) + abs(db) + abs(dd))
             + 4.0 * max(abs(d00), abs(d10), abs(d01), abs(d11)) + abs(oz) + abs(lo) + reach)
    w = hi - lo
    bound = abs(c0) + w * (abs(c1) + w * abs(c2))  # |polynomial| over the bracket, at most
    if not (math.isfinite(bound) and math.isfinite(scale) and scale >= _SCALE_MIN):
        return False, 0.0, 0.0, 0.0, 0.0
    return True, c0, c1, c2, scale


# Half-width of the band around the cell polynomial's root inside which halve_echo evaluates
# the polynomial [m]: wide enough that the clearance at its edges is far beyond the margin.
_BAND = 1e-6


@njit(cache=True, inline="always")
def _clearance(s, ox, oy, oz, dxr, dyr, dzr, depth, x0, y0, dx, dy, idx, idy):  # type: ignore[no-untyped-def]
    """Looked-up clearance at ``s`` along the ray: ray depth - seabed depth [m] (>= 0: at or
    below the seabed)."""
    return oz + s * dzr - bilinear_depth(depth, x0, y0, dx, dy, ox + s * dxr, oy + s * dyr, idx,
                                         idy)


@njit(cache=True, inline="always")
def _poly(c0, c1, c2, u):  # type: ignore[no-untyped-def]
    return c0 + u * (c1 + u * c2)


@njit(cache=True, inline="always")
def _root_in(c0, c1, c2, w):  # type: ignore[no-untyped-def]
    """A root of ``c0 + c1 u + c2 u^2``, the one in [0, w] where the quadratic formula's first
    root is not (the stable formula; NaN without a real root). Not checked against [0, w]:
    the caller certifies what it uses."""
    if c2 == 0.0:
        return -c0 / c1 if c1 != 0.0 else math.nan
    disc = c1 * c1 - 4.0 * c2 * c0
    if not disc >= 0.0:
        return math.nan
    q = -0.5 * (c1 + math.copysign(math.sqrt(disc), c1))
    r1 = q / c2
    if r1 >= 0.0 and r1 <= w:
        return r1
    return c0 / q if q != 0.0 else math.nan


@njit(cache=True)
def halve_echo(lo, hi, ox, oy, oz, dxr, dyr, dzr, depth, x0, y0, dx, dy, idx, idy, margin):  # type: ignore[no-untyped-def]
    """The sonar's 24 bisections of one beam's bracket; returns the range ``(lo + hi) / 2``.

    Args:
        lo, hi: the bracket [m along the beam], lo < hi: lo clear of the seabed, hi not.
        ox, oy, oz: the sonar's NED position [m]; dxr, dyr, dzr: the beam's NED direction
            (a unit vector in the sonar; the margin allows any).
        depth ... idy: the seabed grid (:func:`bilinear_depth`).
        margin: clearances beyond ±margin times the cell's scale are decided by the cell
            polynomial (:data:`_SIGN_MARGIN`); ``inf`` looks every midpoint up.

    Each halving needs only the sign of the clearance at the midpoint. Once the bracket lies in
    one grid cell (:func:`_cell_polynomial`, tried after each looked-up halving) the clearance
    there is a quadratic in s, the same real function as the lookup, which it matches to
    rounding. Its sign decides wherever it is beyond the margin, where the two signs agree;
    within the margin the lookup decides. Outside a band of ±``_BAND`` around the quadratic's
    root, a comparison with the root decides, once four points certify it. So every sign, and
    the range, is the lookup's bit for bit (``tests/envs/test_kernels.py``), at about half the
    cost per beam (~300 against 620-720 ns; a seabed lookup is a chain of ~20 dependent
    operations).
    """
    left = 24
    c0 = c1 = c2 = 0.0
    base = lo
    while left > 0:
        ok, c0, c1, c2, scale = _cell_polynomial(lo, hi, ox, oy, oz, dxr, dyr, dzr, depth, x0,
                                                 y0, dx, dy, idx, idy)
        if ok:
            base = lo
            margin = margin * scale
            break
        mid = 0.5 * (lo + hi)
        below = _clearance(mid, ox, oy, oz, dxr, dyr, dzr, depth, x0, y0, dx, dy, idx,
                           idy) >= 0.0
        hi = mid if below else hi
        lo = lo if below else mid
        left -= 1
    # Comparisons with the polynomial's root decide the halvings whose midpoint lies outside
    # the band [a, b] around it, once the polynomial is certified beyond -margin on [lo, a] and
    # beyond +margin on [b, hi]: checking the four points suffices for a quadratic that is
    # negative at lo and a and positive at b and hi (a root in [lo, a] or [b, hi] would make
    # three, and an extremum inside either interval would contradict the signs at the others).
    a, b = -math.inf, math.inf  # no band: every midpoint evaluates the polynomial
    if left > 0:
        r = _root_in(c0, c1, c2, hi - base)
        sa, sb = base + r - _BAND, base + r + _BAND
        if (lo < sa and sb < hi and c0 < -margin  # c0: the polynomial at lo (= base)
                and _poly(c0, c1, c2, sa - base) < -margin
                and _poly(c0, c1, c2, sb - base) > margin
                and _poly(c0, c1, c2, hi - base) > margin):
            a, b = sa, sb
    for _ in range(left):
        mid = 0.5 * (lo + hi)
        # a branch taken only near the root, so well predicted; the decision itself is a select
        if mid > a and mid < b:
            gm = _poly(c0, c1, c2, mid - base)
            if gm < margin and gm > -margin:  # rare: the lookup decides
                gm = _clearance(mid, ox, oy, oz, dxr, dyr, dzr, depth, x0, y0, dx, dy, idx, idy)
            below = gm >= 0.0
        else:
            below = mid >= b
        hi = mid if below else hi
        lo = lo if below else mid
    return 0.5 * (lo + hi)


# Two functions, not one body compiled twice: numba's on-disk cache keys an entry on the
# function's bytecode and signature but not on its flags, so njit(cache=True, parallel=True)(f)
# and njit(cache=True)(f) share one entry, and whichever compiled first was loaded for both.
@njit(cache=True, parallel=True)
def _sonar_parallel(eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step, d_min,  # type: ignore[no-untyped-def]
                    slope, out):
    for b in prange(eta.shape[0]):
        _sonar_vehicle(b, eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step,
                       d_min, slope, out)


@njit(cache=True)
def _sonar_serial(eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step, d_min,  # type: ignore[no-untyped-def]
                  slope, out):
    for b in range(eta.shape[0]):
        _sonar_vehicle(b, eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step,
                       d_min, slope, out)


@njit(cache=True, inline="always")
def _scaled(x, s):  # type: ignore[no-untyped-def]
    """``clip(x / s, -1, 1)`` with NaN -> 0 (:func:`auvlab.tasks.observation.scale_signed`, then
    the environment's ``nan_to_num`` and clip)."""
    return _finite_clip(x / s)


@njit(cache=True, inline="always")
def _scaled_unsigned(x, s):  # type: ignore[no-untyped-def]
    """``clip(2 x / s - 1, -1, 1)`` with NaN -> 0 (:func:`~auvlab.tasks.observation.
    scale_unsigned`)."""
    return _finite_clip(2.0 * x / s - 1.0)


@njit(cache=True, inline="always")
def _finite_clip(v):  # type: ignore[no-untyped-def]
    """``v`` clipped to [-1, 1], NaN -> 0 (numpy's ``clip(nan_to_num(v), -1, 1)``)."""
    if v != v:
        return 0.0
    return min(max(v, -1.0), 1.0)


@njit(cache=True, error_model="numpy")
def data_collection_step_drawing(next_double, states, pcgs, active, rl_step_s, node_pos, rates,  # type: ignore[no-untyped-def]
                                 *args):
    """The Poisson arrivals (:func:`~auvlab.envs.draws.poisson_rows`, one row after another),
    then :func:`auvlab.tasks.kernels.data_collection_step` on them, in one call: for a few
    environments the draw's Python wrapper cost more than the draw (~20 µs for one).

    Args:
        next_double, states, pcgs: the rows' :class:`~auvlab.envs.draws.RowGenerators`
            addresses (``next_double``, ``state``, ``pcg64``).
        active: (E,) rows that draw (the others get no arrivals).
        rl_step_s: the RL step [s]; the means are ``rates · rl_step_s``.
        node_pos, rates, *args: :func:`~auvlab.tasks.kernels.data_collection_step`'s arguments
            without ``arrivals`` (``node_pos``, ``rates``, then ``buffers_in``, ``targets_in``
            and the rest in its order).

    Returns:
        ``(ok, outputs)``: ``ok`` is false when a mean lies outside NumPy's accepted range; then
        nothing was drawn and ``outputs`` must be discarded (NumPy's own draw gives the error).
    """
    lam = rates * rl_step_s
    arrivals = np.zeros(lam.shape, dtype=np.int64)
    ok = valid_means(lam, active)
    if ok:
        for e in range(lam.shape[0]):
            if active[e]:
                poisson_row(next_double, states, pcgs, lam, arrivals, e)
    return ok, data_collection_step(node_pos, rates, args[0], arrivals, *args[1:])


#: The limits :func:`limit_checks` evaluates, in ``BatchedCore._limits``'s reason order.
LIMITS = ("diverged", "seabed", "collision", "outside", "surface")


@njit(cache=True)
def limit_checks(diverged, collided, altitude, pos_sub, bounds, enabled, culprits, reasons,  # type: ignore[no-untyped-def]
                 terminated):
    """``BatchedCore._limits_numpy`` compiled: which AUVs met which limit, into the outputs.

    Args:
        diverged, collided: (E, N) bool per-AUV flags computed by the caller.
        altitude: (E, N, K) sub-step altitudes [m]; pos_sub: (E, N, K, 3) positions [m].
        bounds: seabed contact altitude, then the outside box's low x/y, high x and high y [m].
        enabled: (5,) which of :data:`LIMITS` count.
        culprits: (E, N) False, written: the AUVs that met an enabled limit.
        reasons: (5, E) False, written: per limit, whether any AUV of the env met it.
        terminated: (E,) False, written: whether any AUV of the env met one.
    """
    E, N, K = altitude.shape
    contact, lo, hix, hiy = bounds[0], bounds[1], bounds[2], bounds[3]
    for e in range(E):
        for i in range(N):
            seabed = outside = surface = False
            for k in range(K):
                seabed = seabed or altitude[e, i, k] < contact
                x, y = pos_sub[e, i, k, 0], pos_sub[e, i, k, 1]
                outside = outside or x < lo or x > hix or y < lo or y > hiy
                surface = surface or pos_sub[e, i, k, 2] < 0.0
            met = (diverged[e, i], seabed, collided[e, i], outside, surface)  # LIMITS order
            for r in range(5):
                if enabled[r] and met[r]:
                    reasons[r, e] = True
                    culprits[e, i] = True
                    terminated[e] = True


@njit(cache=True)
def action_references(action, hovering, hold, eta, scales, out):  # type: ignore[no-untyped-def]
    """``BatchedCore.references`` (paper Eq. (6) and station keeping), into ``out``.

    Args:
        action: (B, 3) float64 actions (clipped to [-1, 1], NaN -> 0).
        hovering: (B,) bool; hold: (B, 3) hold points [m]; eta: (B, 6) poses.
        scales: pitch_max [rad], yaw_rate_max [rad/s], rpm_max, the station's rpm_max and
            radius [m].
        out: (B, N_REF) zeros, written.
    """
    pitch_max, yaw_rate_max, rpm_max, st_rpm_max, st_radius = (scales[0], scales[1], scales[2],
                                                               scales[3], scales[4])
    for b in range(action.shape[0]):
        if hovering[b]:  # hold station: heading to the hold point, its depth, rpm by distance
            d0 = hold[b, 0] - eta[b, 0]
            d1 = hold[b, 1] - eta[b, 1]
            dist = math.hypot(d0, d1)
            out[b, REF_PSI] = math.atan2(d1, d0) if dist > 1e-6 else eta[b, 5]
            out[b, REF_HEADING_MODE] = 1.0
            out[b, REF_Z] = hold[b, 2]
            out[b, REF_DEPTH_MODE] = 1.0
            x = dist / st_radius - 1.0
            out[b, REF_N] = st_rpm_max * (x if x != x else min(max(x, 0.0), 1.0))
        else:
            out[b, REF_THETA] = _finite_clip(action[b, 0]) * pitch_max
            out[b, REF_PSI_DOT] = _finite_clip(action[b, 1]) * yaw_rate_max
            out[b, REF_N] = 0.5 * (_finite_clip(action[b, 2]) + 1.0) * rpm_max


@njit(cache=True)
def usv_follow(usv_xy, auv_pos, reach, out):  # type: ignore[no-untyped-def]
    """:func:`auvlab.sim.sensors.usbl.usv_step` with ``reach = max_speed · dt`` [m], into ``out``
    (E, 2): the USV moves toward its AUVs' horizontal centroid by at most ``reach``."""
    E, N = auv_pos.shape[0], auv_pos.shape[1]
    for e in range(E):
        tx = 0.0  # numpy's reduction over the AUV axis: in order, from 0.0
        ty = 0.0
        for i in range(N):
            tx += auv_pos[e, i, 0]
            ty += auv_pos[e, i, 1]
        dx = tx / N - usv_xy[e, 0]
        dy = ty / N - usv_xy[e, 1]
        dist = 0.0 + ((0.0 + dx * dx) + dy * dy)
        dist = math.sqrt(dist)
        if dist > reach:
            f = reach / (dist if dist >= 1e-300 else 1e-300)
        else:
            f = 1.0
        out[e, 0] = usv_xy[e, 0] + dx * f
        out[e, 1] = usv_xy[e, 1] + dy * f


@njit(cache=True)
def _assemble_vehicle(b, eta, nu, vw, pos_obs, goal, ranges, task, n_auvs, depth, x0, y0, dx,  # type: ignore[no-untyped-def]
                      dy, scales, adcp_bias, att_rv, gyro_add, sonar_z, sonar_noise, out):
    """Row ``b`` of :func:`assemble_observation` (the body of both batch kernels below)."""
    S, T = ranges.shape[1], task.shape[1]
    s_pos, s_cur, s_dep, s_rate, s_son = scales[0], scales[1], scales[2], scales[3], scales[4]
    noisy_att = att_rv.shape[0] > 0
    noisy_sonar = sonar_z.shape[0] > 0
    cph, sph, cth, sth, cps, sps = attitude_trig(eta[b])
    # R(Theta) (Fossen 2021 Eq. 2.18); the body vector is R^T v
    r00, r01, r02 = cps * cth, -sps * cph + cps * sth * sph, sps * sph + cps * cph * sth
    r10, r11, r12 = sps * cth, cps * cph + sph * sth * sps, -cps * sph + sth * sps * cph
    r20, r21, r22 = -sth, cth * sph, cth * cph
    px, py, pz = pos_obs[b, 0], pos_obs[b, 1], pos_obs[b, 2]
    o = out[b]
    # goal offset, body frame
    gx, gy, gz = goal[b, 0] - px, goal[b, 1] - py, goal[b, 2] - pz
    o[0] = _scaled(r00 * gx + r10 * gy + r20 * gz, s_pos)
    o[1] = _scaled(r01 * gx + r11 * gy + r21 * gz, s_pos)
    o[2] = _scaled(r02 * gx + r12 * gy + r22 * gz, s_pos)
    # measured water velocity, body frame
    vx, vy, vz = vw[b, 0], vw[b, 1], vw[b, 2]
    o[3] = _scaled(r00 * vx + r10 * vy + r20 * vz + adcp_bias[0], s_cur)
    o[4] = _scaled(r01 * vx + r11 * vy + r21 * vz + adcp_bias[1], s_cur)
    o[5] = _scaled(r02 * vx + r12 * vy + r22 * vz + adcp_bias[2], s_cur)
    # depth and altitude (seabed under the true position)
    seabed = bilinear_depth(depth, x0, y0, dx, dy, eta[b, 0], eta[b, 1])
    o[6] = _scaled_unsigned(pz, s_dep)
    o[7] = _scaled_unsigned(seabed - pz, s_dep)
    # attitude quaternion (Fossen 2021 Eq. 2.63), eta >= 0, IMU noise as a small rotation
    cr, sr = math.cos(0.5 * eta[b, 3]), math.sin(0.5 * eta[b, 3])
    cp, sp = math.cos(0.5 * eta[b, 4]), math.sin(0.5 * eta[b, 4])
    cy, sy = math.cos(0.5 * eta[b, 5]), math.sin(0.5 * eta[b, 5])
    q0 = cr * cp * cy + sr * sp * sy
    q1 = sr * cp * cy - cr * sp * sy
    q2 = cr * sp * cy + sr * cp * sy
    q3 = cr * cp * sy - sr * sp * cy
    if q0 < 0.0:
        q0, q1, q2, q3 = -q0, -q1, -q2, -q3
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q0, q1, q2, q3 = q0 / n, q1 / n, q2 / n, q3 / n
    if noisy_att:
        ax, ay, az = att_rv[b, 0], att_rv[b, 1], att_rv[b, 2]
        ang = math.sqrt(ax * ax + ay * ay + az * az)
        if ang > 0.0:
            ax, ay, az = ax / ang, ay / ang, az / ang
        else:
            ax = ay = az = 0.0
        sa = math.sin(0.5 * ang)
        d0, d1, d2, d3 = math.cos(0.5 * ang), ax * sa, ay * sa, az * sa
        # Hamilton product q * dq (Fossen 2021 Eq. 2.56)
        m0 = q0 * d0 - q1 * d1 - q2 * d2 - q3 * d3
        m1 = q0 * d1 + q1 * d0 + q2 * d3 - q3 * d2
        m2 = q0 * d2 - q1 * d3 + q2 * d0 + q3 * d1
        m3 = q0 * d3 + q1 * d2 - q2 * d1 + q3 * d0
        n = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2 + m3 * m3)
        q0, q1, q2, q3 = m0 / n, m1 / n, m2 / n, m3 / n
        if q0 < 0.0:
            q0, q1, q2, q3 = -q0, -q1, -q2, -q3
    o[8], o[9], o[10], o[11] = (_finite_clip(q0), _finite_clip(q1), _finite_clip(q2),
                                _finite_clip(q3))
    # angular rates
    for i in range(3):
        o[12 + i] = _scaled(nu[b, 3 + i] + gyro_add[b, i], s_rate)
    # sonar ranges (noise floor and range-proportional noise; no echo stays max range)
    for k in range(S):
        r = ranges[b, k]
        if noisy_sonar and r < sonar_noise[2]:
            sd = math.hypot(sonar_noise[0], sonar_noise[1] * r)
            r = min(max(r + sonar_z[b, k] * sd, 0.0), sonar_noise[2])
        o[15 + k] = _scaled_unsigned(r, s_son)
    # other AUVs of the environment, in index order, body frame
    base = b - b % n_auvs
    c = 15 + S
    for j in range(base, base + n_auvs):
        if j == b:
            continue
        ox, oy, oz = pos_obs[j, 0] - px, pos_obs[j, 1] - py, pos_obs[j, 2] - pz
        o[c] = _scaled(r00 * ox + r10 * oy + r20 * oz, s_pos)
        o[c + 1] = _scaled(r01 * ox + r11 * oy + r21 * oz, s_pos)
        o[c + 2] = _scaled(r02 * ox + r12 * oy + r22 * oz, s_pos)
        c += 3
    for k in range(T):
        o[c + k] = _finite_clip(task[b, k])


@njit(cache=True)
def assemble_observation(eta, nu, vw, pos_obs, goal, ranges, task, n_auvs, depth, x0, y0,  # type: ignore[no-untyped-def]
                         dx, dy, scales, adcp_bias, att_rv, gyro_add, sonar_z, sonar_noise,
                         out):
    """Paper Eq. (5) of every vehicle from its measurements, in one compiled pass.

    The numpy reference is ``BatchedCore._assemble_numpy`` (the functions of
    :mod:`auvlab.tasks.observation`); ``tests/envs/test_kernels.py`` holds the two equal.

    Args:
        eta: (B, 6) true poses (rotations, quaternion, seabed lookup) [m, rad].
        nu: (B, 6) body velocities [m/s, rad/s]. vw: (B, 3) ADCP-measured NED water velocity.
        pos_obs: (B, 3) reported positions (USBL xy when enabled, measured depth) [m].
        goal: (B, 3) each vehicle's goal (reported) [m].
        ranges: (B, S) exact sonar ranges [m]. task: (B, T) task features.
        n_auvs: vehicles per environment (vehicle b is AUV b % n_auvs of env b // n_auvs).
        depth, x0, y0, dx, dy: the seabed grid.
        scales: [position_m, current_mps, depth_m, angular_rate_rps, sonar_range_m].
        adcp_bias: (3,) body-frame ADCP bias [m/s] (zeros when noiseless).
        att_rv: (B, 3) attitude-noise rotation vectors [rad], or (0, 3) for a noiseless IMU.
        gyro_add: (B, 3) gyro bias plus noise [rad/s] (zeros when noiseless).
        sonar_z: (B, S) standard normals for the range noise, or (0, S) when noiseless.
        sonar_noise: [noise_std m, noise_frac, max_range m].
        out: (B, D) float32, written.
    """
    for b in range(eta.shape[0]):
        _assemble_vehicle(b, eta, nu, vw, pos_obs, goal, ranges, task, n_auvs, depth, x0, y0,
                          dx, dy, scales, adcp_bias, att_rv, gyro_add, sonar_z, sonar_noise, out)


# a twin, not one body compiled twice: see _sonar_parallel
@njit(cache=True, parallel=True)
def assemble_observation_parallel(eta, nu, vw, pos_obs, goal, ranges, task, n_auvs, depth, x0,  # type: ignore[no-untyped-def]
                                  y0, dx, dy, scales, adcp_bias, att_rv, gyro_add, sonar_z,
                                  sonar_noise, out):
    """:func:`assemble_observation` with the vehicles on numba's threads (the same bits)."""
    for b in prange(eta.shape[0]):
        _assemble_vehicle(b, eta, nu, vw, pos_obs, goal, ranges, task, n_auvs, depth, x0, y0,
                          dx, dy, scales, adcp_bias, att_rv, gyro_add, sonar_z, sonar_noise, out)


#: :func:`observe_few` serves batches below this many vehicles; larger ones draw, march the
#: sonar and assemble on numba's threads, where the Python between the calls is negligible.
OBSERVE_FEW_BELOW = 32


@njit(cache=True)
def observe_few(fill, bitgens, layout, eta, nu, vw, goal, task, n_auvs, depth_noise, imu_noise,  # type: ignore[no-untyped-def]
                beams, depth, x0, y0, dx, dy, centers, radii, max_range, step, d_min, slope,
                scales, adcp_bias, sonar_noise, out):
    """The observation of a few environments without USBL in one call, bit for bit
    ``BatchedCore._observe``'s general path: each environment's block of standard normals,
    the measured depth and the IMU noise made from it, the sonar ranges and
    :func:`assemble_observation`.

    Args:
        fill: :data:`~auvlab.envs.draws.NORMAL_FILL_ADDRESS` (not 0).
        bitgens: (R,) the environments' ``bitgen_t`` addresses
            (:attr:`~auvlab.envs.draws.RowGenerators.bitgen`); each draws one block.
        layout: (4,) int64 standard normals per environment for the depth sensor (N or 0), the
            attitude (3N or 0), the gyro (3N or 0) and the sonar (S N or 0), in that order.
        eta, nu, vw, goal, task: (B, ...) as :func:`assemble_observation` (B = R n_auvs), with
            ``eta`` also the poses the sonar casts from.
        depth_noise: depth sensor bias and noise std [m].
        imu_noise: attitude noise std [rad], then the gyro's bias (3) [rad/s] and noise std.
        beams ... slope: the sonar's arguments (:func:`sonar_ranges`).
        scales, adcp_bias, sonar_noise, out: as :func:`assemble_observation`.
    """
    R, N = bitgens.shape[0], n_auvs
    B, S = eta.shape[0], beams.shape[0]
    n_dep, n_att, n_gyr, n_son = layout[0], layout[1], layout[2], layout[3]
    o_att, o_gyr = n_dep, n_dep + n_att
    o_son = o_gyr + n_gyr
    z = np.zeros((R, o_son + n_son))
    for e in range(R):
        standard_normal_row(fill, bitgens, z, e)
    # the numpy path's arithmetic, element by element: (z + bias) + std n, scale n, bias + std n
    pos = np.empty((B, 3))
    att_rv = np.empty((B if n_att else 0, 3))
    gyro = np.zeros((B, 3))
    sonar_z = np.empty((B if n_son else 0, S))
    for b in range(B):
        e, i = b // N, b % N
        pos[b, 0], pos[b, 1], pos[b, 2] = eta[b, 0], eta[b, 1], eta[b, 2]
        if n_dep:
            pos[b, 2] = (eta[b, 2] + depth_noise[0]) + depth_noise[1] * z[e, i]
        for c in range(3 if n_att else 0):
            att_rv[b, c] = imu_noise[0] * z[e, o_att + 3 * i + c]
        for c in range(3 if n_gyr else 0):
            gyro[b, c] = imu_noise[1 + c] + imu_noise[4] * z[e, o_gyr + 3 * i + c]
        if n_son:
            for k in range(S):
                sonar_z[b, k] = z[e, o_son + S * i + k]
    ranges = np.empty((B, S))
    _sonar_serial(eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step, d_min,
                  slope, ranges)
    assemble_observation(eta, nu, vw, pos, goal, ranges, task, N, depth, x0, y0, dx, dy, scales,
                         adcp_bias, att_rv, gyro, sonar_z, sonar_noise, out)
