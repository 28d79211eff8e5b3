"""Compiled kernels of the environments: one RL step's sub-steps for a whole batch, and the sonar.

:func:`env_substeps` is :func:`auvlab.control.closed_loop.closed_loop_kernel` generalised to a
batch of *environments*: vehicle ``b`` belongs to environment ``b // n_auvs`` and sees that
environment's own sea (row ``b // n_auvs`` of a stacked ``(n_envs, L)`` packed-sea array, every
row from :func:`auvlab.sim.sea.kernels.pack_sea` with the same number of components) at that
environment's own clock ``t0[env]``. Per sub-step and vehicle: water velocity at the vehicle
(:func:`~auvlab.sim.sea.kernels.water_velocity_point`), plus the pre-drawn ADCP noise, into the
controller's law, then one vehicle sub-step (:func:`~auvlab.sim.vehicle.kernels.substep`). The
law is a first-class numba dispatcher argument, as in ``closed_loop``. :func:`ideal_env_substeps`
is the same loop for the kinematic Ideal mode (:func:`auvlab.control.ideal.ideal_substep`).
Both log the state after every sub-step (what the metrics need: positions, altitude, power).

:func:`sonar_ranges` is :meth:`auvlab.sim.sensors.sonar.Sonar.ranges` compiled (same ray march,
same 24 bisection steps, same bilinear seabed and cylinder intersection); the numpy version
costs ~0.5 ms per vehicle, which alone would cap an environment at a few hundred steps per
second. ``tests/envs/test_kernels.py`` holds the two equal.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from auvlab.control.ideal import ideal_substep
from auvlab.sim.sea.kernels import water_velocity_point
from auvlab.sim.vehicle.kernels import substep

__all__ = [
    "env_substeps",
    "env_substeps_serial",
    "ideal_env_substeps",
    "sonar_ranges",
    "bilinear_depth",
]


@njit(cache=True, inline="always")
def _speed_through_water(e, v, vw):  # type: ignore[no-untyped-def]
    """‖ν_r[0:3]‖ = ‖ν[0:3] − R(Θ)ᵀ v_w‖ [m/s] (Fossen 2021 Eq. 10.1 with Eq. 2.18)."""
    cph, sph = math.cos(e[3]), math.sin(e[3])
    cth, sth = math.cos(e[4]), math.sin(e[4])
    cps, sps = math.cos(e[5]), math.sin(e[5])
    uc = cps * cth * vw[0] + sps * cth * vw[1] - sth * vw[2]
    vc = ((-sps * cph + cps * sth * sph) * vw[0] + (cps * cph + sph * sth * sps) * vw[1]
          + cth * sph * vw[2])
    wc = ((sps * sph + cps * cph * sth) * vw[0] + (-cps * sph + sth * sps * cph) * vw[1]
          + cth * cph * vw[2])
    du, dv, dw = v[0] - uc, v[1] - vc, v[2] - wc
    return math.sqrt(du * du + dv * dv + dw * dw)


# Not cached: numba's on-disk index for kernels keyed on a dispatcher-typed argument (the law)
# raised "ReferenceError: underlying object has vanished" on save after the laws' code changed
# (seen twice while developing). Compiling per process costs seconds and is always correct.
@njit(inline="always")
def _one_vehicle(law, cp, c, p, sea, e, v, a, r, noise_b, t0, dt, n_sub, method,  # type: ignore[no-untyped-def]
                 le, ln, la, lv, vw, vm, uc, depth, grid, ls, lh):
    for k in range(n_sub):
        t = t0 + k * dt
        vn, ve, vd = water_velocity_point(sea, e[0], e[1], e[2], t)
        vw[0], vw[1], vw[2] = vn, ve, vd
        vm[0] = vn + noise_b[k, 0]
        vm[1] = ve + noise_b[k, 1]
        vm[2] = vd + noise_b[k, 2]
        law(cp, c, e, v, a, r, vm, dt, uc)
        substep(p, e, v, a, uc, vw, dt, method)
        for i in range(6):
            le[k, i] = e[i]
            ln[k, i] = v[i]
        for i in range(3):
            la[k, i] = a[i]
            lv[k, i] = vw[i]
        ls[k] = _speed_through_water(e, v, vw)
        lh[k] = bilinear_depth(depth, grid[0], grid[1], grid[2], grid[3], e[0], e[1]) - e[2]


# Not cached: numba's on-disk index for kernels keyed on a dispatcher-typed argument (the law)
# raised "ReferenceError: underlying object has vanished" on save after the laws' code changed
# (seen twice while developing). Compiling per process costs seconds and is always correct.
@njit(parallel=True)
def env_substeps(law, cp, cs, p, seas, n_auvs, eta, nu, ua, ref, noise, t0, dt, n_sub,  # type: ignore[no-untyped-def]
                 method, log_eta, log_nu, log_ua, log_vw, depth, grid, log_speed, log_alt):
    """``n_sub`` closed-loop sub-steps of every vehicle of every environment, in place.

    Args:
        law: controller law ``law(cp, cs, eta, nu, ua, ref, vw_meas, dt, uc_out)``.
        cp: packed gains. cs: (B, n_state) controller state, mutated.
        p: packed vehicle constants (:meth:`Remus100Params.pack`).
        seas: (n_envs, L) packed seas, one row per environment.
        n_auvs: vehicles per environment; B = n_envs · n_auvs, vehicle b in env b // n_auvs.
        eta, nu: (B, 6); ua: (B, 3); mutated (state after the last sub-step).
        ref: (B, N_REF) references held over the sub-steps.
        noise: (B, n_sub, 3) ADCP noise [m/s] added to the true water velocity.
        t0: (n_envs,) time of the first sub-step [s]; dt: sub-step [s]; method: 0 Euler, 1 RK4.
        log_eta, log_nu: (B, n_sub, 6); log_ua, log_vw: (B, n_sub, 3): the state after each
            sub-step and the true NED water velocity the sub-step used.
        depth: (nx, ny) seabed grid; grid: [x0, y0, dx, dy] of it
            (:class:`~auvlab.sim.terrain.Bathymetry`).
        log_speed: (B, n_sub) speed through the water after each sub-step [m/s].
        log_alt: (B, n_sub) altitude above the seabed after each sub-step [m].
    """
    for b in prange(eta.shape[0]):
        env = b // n_auvs
        _one_vehicle(law, cp, cs[b], p, seas[env], eta[b], nu[b], ua[b], ref[b], noise[b],
                     t0[env], dt, n_sub, method, log_eta[b], log_nu[b], log_ua[b], log_vw[b],
                     np.empty(3), np.empty(3), np.empty(3), depth, grid, log_speed[b],
                     log_alt[b])


# Not cached: numba's on-disk index for kernels keyed on a dispatcher-typed argument (the law)
# raised "ReferenceError: underlying object has vanished" on save after the laws' code changed
# (seen twice while developing). Compiling per process costs seconds and is always correct.
@njit
def env_substeps_serial(law, cp, cs, p, seas, n_auvs, eta, nu, ua, ref, noise, t0, dt, n_sub,  # type: ignore[no-untyped-def]
                        method, log_eta, log_nu, log_ua, log_vw, depth, grid, log_speed,
                        log_alt):
    """:func:`env_substeps` on one thread (small batches: threads only cost there)."""
    vw = np.empty(3)
    vm = np.empty(3)
    uc = np.empty(3)
    for b in range(eta.shape[0]):
        env = b // n_auvs
        _one_vehicle(law, cp, cs[b], p, seas[env], eta[b], nu[b], ua[b], ref[b], noise[b],
                     t0[env], dt, n_sub, method, log_eta[b], log_nu[b], log_ua[b], log_vw[b],
                     vw, vm, uc, depth, grid, log_speed[b], log_alt[b])


@njit(cache=True)
def ideal_env_substeps(cp, seas, n_auvs, eta, nu, ref, t0, dt, n_sub, log_eta, log_nu,  # type: ignore[no-untyped-def]
                       log_vw, depth, grid, log_speed, log_alt):
    """Kinematic Ideal-mode sub-steps (no hydrodynamics; the water does not move the vehicle).

    The true water velocity at each sub-step is still logged (the ADCP observation reports it);
    the logged speed is the speed over ground (the water does not act). Shapes as
    :func:`env_substeps`; ``log_ua`` is not needed (no actuators).
    """
    for b in range(eta.shape[0]):
        env = b // n_auvs
        e, v = eta[b], nu[b]
        for k in range(n_sub):
            vn, ve, vd = water_velocity_point(seas[env], e[0], e[1], e[2], t0[env] + k * dt)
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
def bilinear_depth(depth, x0, y0, dx, dy, x, y):  # type: ignore[no-untyped-def]
    """Seabed depth at (x, y), as :meth:`auvlab.sim.terrain.Bathymetry.depth_at` (clamped)."""
    nx, ny = depth.shape
    fx = min(max((x - x0) / dx, 0.0), nx - 1.0)
    fy = min(max((y - y0) / dy, 0.0), ny - 1.0)
    i = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    tx = fx - i
    ty = fy - j
    return ((1 - tx) * (1 - ty) * depth[i, j] + tx * (1 - ty) * depth[i + 1, j]
            + (1 - tx) * ty * depth[i, j + 1] + tx * ty * depth[i + 1, j + 1])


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


def sonar_ranges(eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step, out):  # type: ignore[no-untyped-def]
    """Exact sonar ranges of a batch, as :meth:`auvlab.sim.sensors.sonar.Sonar.ranges`.

    Args:
        eta: (B, 6) poses [m, rad].
        beams: (n_beams, 3) unit beam directions in the body frame.
        depth, x0, y0, dx, dy: the seabed grid (:class:`~auvlab.sim.terrain.Bathymetry`).
        centers: (M, 2) cylinder axes [m]; radii: (M,) [m].
        max_range: range reported for no echo [m]; step: ray-march step [m].
        out: (B, n_beams) ranges [m], written.
    """
    kern = _sonar_serial if eta.shape[0] < 32 else _sonar_parallel
    kern(eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step, out)


def _sonar_impl(eta, beams, depth, x0, y0, dx, dy, centers, radii, max_range, step, out):  # type: ignore[no-untyped-def]
    n_s = int(math.ceil((max_range + step) / step - 1e-12))
    # np.arange(0, max_range + step, step) has ceil((max_range + step) / step) samples
    for b in prange(eta.shape[0]):
        cph, sph = math.cos(eta[b, 3]), math.sin(eta[b, 3])
        cth, sth = math.cos(eta[b, 4]), math.sin(eta[b, 4])
        cps, sps = math.cos(eta[b, 5]), math.sin(eta[b, 5])
        ox, oy, oz = eta[b, 0], eta[b, 1], eta[b, 2]
        for n in range(beams.shape[0]):
            bx, by, bz = beams[n, 0], beams[n, 1], beams[n, 2]
            # R = Rz(psi) Ry(theta) Rx(phi) (Fossen 2021 Eq. 2.18), body -> NED
            dxr = (cps * cth * bx + (-sps * cph + cps * sth * sph) * by
                   + (sps * sph + cps * cph * sth) * bz)
            dyr = (sps * cth * bx + (cps * cph + sph * sth * sps) * by
                   + (-cps * sph + sth * sps * cph) * bz)
            dzr = -sth * bx + cth * sph * by + cth * cph * bz
            r = max_range
            prev = 0.0
            for k in range(n_s):
                s = min(k * step, max_range)
                g = oz + s * dzr - bilinear_depth(depth, x0, y0, dx, dy, ox + s * dxr,
                                                  oy + s * dyr)
                if g >= 0.0:
                    if k == 0:
                        r = 0.0
                    else:
                        lo, hi = prev, s
                        for _ in range(24):
                            mid = 0.5 * (lo + hi)
                            gm = oz + mid * dzr - bilinear_depth(
                                depth, x0, y0, dx, dy, ox + mid * dxr, oy + mid * dyr)
                            if gm >= 0.0:
                                hi = mid
                            else:
                                lo = mid
                        r = 0.5 * (lo + hi)
                    break
                prev = s
            if radii.shape[0] > 0:
                r = min(r, _ray_cylinders(ox, oy, dxr, dyr, centers, radii, max_range))
            out[b, n] = r


_sonar_parallel = njit(cache=True, parallel=True)(_sonar_impl)
_sonar_serial = njit(cache=True)(_sonar_impl)
