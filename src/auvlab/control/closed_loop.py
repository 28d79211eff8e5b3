"""Closed loop in one compiled call: water velocity -> ADCP -> control law -> vehicle sub-step.

:func:`closed_loop_kernels` gives the kernels that run ``n_sub`` sub-steps for a batch
(``prange`` over vehicles). Per sub-step and vehicle they evaluate the sea at the vehicle
(:func:`auvlab.sim.sea.kernels.water_velocity_point`), add the pre-drawn ADCP noise, call the
controller's law and advance the vehicle (:func:`auvlab.sim.vehicle.kernels.substep`).

**How the controller is chosen.** The law (a numba dispatcher) is bound into the kernels as a
compile-time constant: numba compiles them once per law, so the call inside the loop is a direct
(inlinable) call with no run-time dispatch, and adding a controller means registering it - this
module never changes. (An int-coded ``if kind == 0 ... elif`` table would be a second registry to
keep in sync and would compile every law into every call.)

:func:`run_closed_loop_reference` is the same loop in plain Python over the numpy vehicle
(:func:`auvlab.sim.vehicle.remus100.step_numpy`) and numpy sea (:meth:`Sea.water_velocity`); the
law runs interpreted (``law.py_func``), so the two paths share only the law's source. A test holds
them within 5e-7 (the kernels' wave sum is float32, :mod:`auvlab.sim.sea.kernels`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from auvlab.control.base import N_REF
from auvlab.errors import ConfigError
from auvlab.sim.sea.kernels import water_velocity_point, wave_work
from auvlab.sim.sea.states import Sea
from auvlab.sim.vehicle.kernels import substep
from auvlab.sim.vehicle.params import Remus100Params
from auvlab.sim.vehicle.remus100 import (
    SERIAL_BELOW,
    VehicleState,
    check_n_sub,
    integrator_code,
    step_numpy,
)

__all__ = ["ClosedLoopLog", "closed_loop_kernels", "run_closed_loop",
           "run_closed_loop_reference", "draw_adcp_noise", "log_state"]


@njit(cache=True, inline="always")
def log_state(b, k, e, v, a, vw, log_eta, log_nu, log_ua, log_vw):  # type: ignore[no-untyped-def]
    """Vehicle b's pose e, velocity v, actuators a and water velocity vw after sub-step k into
    the (B, n_sub, 6 or 3) logs, by index (no views)."""
    for i in range(6):
        log_eta[b, k, i] = e[i]
        log_nu[b, k, i] = v[i]
    for i in range(3):
        log_ua[b, k, i] = a[i]
        log_vw[b, k, i] = vw[i]


# Not cached: numba's on-disk index for kernels keyed on a dispatcher-typed argument (the law)
# raised "ReferenceError: underlying object has vanished" on save after the laws' code changed
# (seen twice while developing). Compiling per process costs seconds and is always correct.
@njit
def _vehicle_loop(law, cp, cs, p, sea, eta, nu, ua, ref, noise, t0, dt, n_sub, method,  # type: ignore[no-untyped-def]
                  log_eta, log_nu, log_ua, log_uc, log_vw, b):
    """``n_sub`` closed-loop sub-steps of vehicle ``b`` (the body of both batch kernels)."""
    held = ref.shape[1] == 1
    logging = log_eta.shape[1] > 0
    vw = np.empty(3)
    vm = np.empty(3)
    uc = np.empty(3)
    work = wave_work(sea)
    e, v, a, c = eta[b], nu[b], ua[b], cs[b]
    for k in range(n_sub):
        t = t0 + k * dt
        vn, ve, vd = water_velocity_point(sea, e[0], e[1], e[2], t, work)
        vw[0], vw[1], vw[2] = vn, ve, vd
        vm[0] = vn + noise[b, k, 0]
        vm[1] = ve + noise[b, k, 1]
        vm[2] = vd + noise[b, k, 2]
        r = ref[b, 0] if held else ref[b, k]
        law(cp, c, e, v, a, r, vm, dt, uc)
        substep(p, e, v, a, uc, vw, dt, method)
        if logging:
            log_state(b, k, e, v, a, vw, log_eta, log_nu, log_ua, log_vw)
            for i in range(3):
                log_uc[b, k, i] = uc[i]


@functools.cache
def closed_loop_kernels(law):  # type: ignore[no-untyped-def]
    """The batch kernels with ``law`` bound in: ``(parallel, serial)``, compiled once per law.

    Each kernel is ``kernel(cp, cs, p, sea, eta, nu, ua, ref, noise, t0, dt, n_sub, method,
    log_eta, log_nu, log_ua, log_uc, log_vw)`` and runs ``n_sub`` closed-loop sub-steps for a
    batch, in place (``prange`` over vehicles in ``parallel``; ``serial`` is one thread, for
    small batches, where threads only cost):

    * cp: packed gains. cs: (B, n_state) controller state, mutated.
    * p: packed vehicle constants. sea: packed sea.
    * eta, nu: (B, 6); ua: (B, 3); mutated.
    * ref: (B, R, N_REF) references, R = 1 (held) or R = n_sub (one per sub-step).
    * noise: (B, n_sub, 3) ADCP noise [m/s] added to the true water velocity.
    * t0: time of the first sub-step [s]; dt: sub-step [s]; method: 0 Euler, 1 RK4.
    * log_eta, log_nu: (B, L, 6); log_ua, log_uc, log_vw: (B, L, 3); L = n_sub logs the state
      after each sub-step, the command and the true water velocity; L = 0 logs nothing.

    Why bound rather than passed: numba types a dispatcher argument on every call (~15 us, as
    long as 20 sub-steps of one vehicle take), while a dispatcher the kernel closes over is a
    compile-time constant; the call to the law stays direct (inlinable) either way. Not cached
    on disk (numba cannot cache closures); compiling costs seconds once per law and process.
    """

    # one body compiled twice (prange is range where parallel is off); safe only because these
    # closures are not cached on disk (see _sonar_parallel in auvlab.envs.kernels)
    def kernel(cp, cs, p, sea, eta, nu, ua, ref, noise, t0, dt, n_sub, method,  # type: ignore[no-untyped-def]
               log_eta, log_nu, log_ua, log_uc, log_vw):
        for b in prange(eta.shape[0]):
            _vehicle_loop(law, cp, cs, p, sea, eta, nu, ua, ref, noise, t0, dt, n_sub, method,
                          log_eta, log_nu, log_ua, log_uc, log_vw, b)

    return njit(parallel=True)(kernel), njit(kernel)


@dataclass(frozen=True, slots=True)
class ClosedLoopLog:
    """Per-sub-step history of a closed-loop run (state after each sub-step).

    Attributes:
        t: (n_sub,) time at the end of each sub-step [s].
        eta, nu: (B, n_sub, 6). u_actual, u_command, v_water: (B, n_sub, 3).
    """

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    u_actual: np.ndarray
    u_command: np.ndarray
    v_water: np.ndarray


def draw_adcp_noise(rng: np.random.Generator | None, batch: int, n_sub: int,
                    sigma: float) -> np.ndarray:
    """Pre-drawn white ADCP noise (B, n_sub, 3) [m/s] with standard deviation ``sigma``."""
    if rng is None or sigma <= 0.0:
        return np.zeros((batch, n_sub, 3))
    return rng.normal(0.0, sigma, size=(batch, n_sub, 3))


def _prepare(controller, params, state, ref, n_sub, noise):  # type: ignore[no-untyped-def]
    check_n_sub(n_sub)
    b = state.batch
    ref = np.ascontiguousarray(ref, dtype=np.float64)
    if ref.ndim == 2:
        ref = ref[:, None, :]
    if (ref.ndim != 3 or ref.shape[0] != b or ref.shape[1] not in (1, n_sub)
            or ref.shape[2] != N_REF):
        raise ConfigError("reference", f"expected shape ({b}, N_REF) or ({b}, 1|{n_sub}, "
                          f"{N_REF}), got {ref.shape}")
    for name, arr, cols in (("eta", state.eta, 6), ("nu", state.nu, 6),
                            ("u_actual", state.u_actual, 3)):
        if np.shape(arr) != (b, cols):
            raise ConfigError(name, f"expected shape ({b}, {cols}), got {np.shape(arr)}")
    if not np.isfinite(ref).all():
        raise ConfigError("reference", "reference must be finite (got NaN or inf)")
    if noise is None:
        noise = np.zeros((b, n_sub, 3))
    noise = np.ascontiguousarray(noise, dtype=np.float64)
    if noise.shape != (b, n_sub, 3):
        raise ConfigError("noise", f"expected shape ({b}, {n_sub}, 3), got {noise.shape}")
    if controller.state.data.shape[0] != b:
        controller.reset(batch=b)
    method = integrator_code(params)
    return ref, noise, method


def run_closed_loop(controller, params: Remus100Params, sea: Sea, state: VehicleState,  # type: ignore[no-untyped-def]
                    ref: np.ndarray, t0: float = 0.0, n_sub: int = 1,
                    noise: np.ndarray | None = None, log: bool = False
                    ) -> tuple[VehicleState, ClosedLoopLog | None]:
    """Run ``n_sub`` closed-loop sub-steps of ``params.config.dt`` (numba, one call).

    Args:
        controller: a law controller (:class:`~auvlab.control.base.LawController`); its state
            advances.
        params: vehicle constants and config (integrator, dt).
        sea: the realised sea.
        state: vehicle state (not modified).
        ref: (B, N_REF) held reference, or (B, n_sub, N_REF) one per sub-step.
        t0: time at the start [s].
        n_sub: number of sub-steps.
        noise: (B, n_sub, 3) ADCP noise [m/s] (see :func:`draw_adcp_noise`); None = exact ADCP.
        log: return a :class:`ClosedLoopLog` of every sub-step.

    Returns:
        The new vehicle state and the log (None unless ``log``).
    """
    ref, noise, method = _prepare(controller, params, state, ref, n_sub, noise)
    b = state.batch
    eta = np.array(state.eta, dtype=np.float64, order="C")
    nu = np.array(state.nu, dtype=np.float64, order="C")
    ua = np.array(state.u_actual, dtype=np.float64, order="C")
    L = n_sub if log else 0
    logs = (np.zeros((b, L, 6)), np.zeros((b, L, 6)), np.zeros((b, L, 3)), np.zeros((b, L, 3)),
            np.zeros((b, L, 3)))
    dt = float(params.config.dt)
    kernel = closed_loop_kernels(controller.law)[0 if b >= SERIAL_BELOW else 1]
    kernel(controller._cp, controller.state.data, params.pack(), sea.packed,
           eta, nu, ua, ref, noise, float(t0), dt, int(n_sub), method, *logs)
    out = VehicleState(eta, nu, ua)
    if not log:
        return out, None
    t = t0 + dt * np.arange(1, n_sub + 1)
    return out, ClosedLoopLog(t, *logs)


def run_closed_loop_reference(controller, params: Remus100Params, sea: Sea,  # type: ignore[no-untyped-def]
                              state: VehicleState, ref: np.ndarray, t0: float = 0.0,
                              n_sub: int = 1, noise: np.ndarray | None = None
                              ) -> tuple[VehicleState, ClosedLoopLog]:
    """:func:`run_closed_loop` in plain Python over the numpy vehicle and sea (the reference)."""
    ref, noise, _ = _prepare(controller, params, state, ref, n_sub, noise)
    b = state.batch
    eta = np.array(state.eta, dtype=np.float64)
    nu = np.array(state.nu, dtype=np.float64)
    ua = np.array(state.u_actual, dtype=np.float64)
    dt = float(params.config.dt)
    law = controller.law.py_func
    cp, cs = controller._cp, controller.state.data
    logs = [np.zeros((b, n_sub, k)) for k in (6, 6, 3, 3, 3)]
    uc = np.zeros((b, 3))
    for k in range(n_sub):
        vw = sea.water_velocity(eta[:, :3], t0 + k * dt)
        vm = vw + noise[:, k]
        for i in range(b):
            law(cp, cs[i], eta[i], nu[i], ua[i], ref[i, 0 if ref.shape[1] == 1 else k], vm[i],
                dt, uc[i])
        eta, nu, ua = step_numpy(params, eta, nu, ua, uc, vw, dt, 1)
        for arr, val in zip(logs, (eta, nu, ua, uc, vw), strict=True):
            arr[:, k] = val
    t = t0 + dt * np.arange(1, n_sub + 1)
    return VehicleState(eta, nu, ua), ClosedLoopLog(t, *logs)
