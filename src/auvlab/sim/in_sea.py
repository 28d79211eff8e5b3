"""Vehicles in the sea under held commands: the water velocity at each vehicle every sub-step.

:func:`auvlab.sim.vehicle.remus100.step` holds the water velocity over its ``n_sub`` sub-steps
(the caller supplies it). Here the sea is evaluated at each vehicle's own position and time at
every sub-step (:func:`auvlab.sim.sea.kernels.water_velocity_point`, paper Eq. (5) plus the
steady current) and fed to the vehicle sub-step (:func:`auvlab.sim.vehicle.kernels.substep`), in
one compiled call over the batch. This is "the full vehicle sub-step with waves" of
``auvlab bench sim`` (case ``vehicle_in_sea``): sea and dynamics, no controller; the closed
loop (:mod:`auvlab.control.closed_loop`) adds the ADCP and the control law to the same loop.

:func:`step_in_sea_reference` is the same loop over the numpy vehicle and the numpy sea; a test
holds the two within 3e-6 after 2 s in VES (the kernel's wave sum is float32,
:mod:`auvlab.sim.sea.kernels`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike

from auvlab.sim.sea.kernels import water_velocity_point, wave_work
from auvlab.sim.sea.states import Sea
from auvlab.sim.vehicle.kernels import substep
from auvlab.sim.vehicle.params import Remus100Params
from auvlab.sim.vehicle.remus100 import (
    SERIAL_BELOW,
    VehicleState,
    as_batch,
    check_n_sub,
    integrator_code,
    step_numpy,
)

__all__ = ["step_in_sea", "step_in_sea_reference"]


@njit(cache=True)
def _vehicle(p, sea, eta, nu, ua, uc, t0, dt, n_sub, method, b):  # type: ignore[no-untyped-def]
    """``n_sub`` sub-steps of vehicle ``b`` in the sea (the body of both batch kernels)."""
    e, v, a, c = eta[b], nu[b], ua[b], uc[b]
    vw = np.empty(3)
    work = wave_work(sea)
    for k in range(n_sub):
        vw[0], vw[1], vw[2] = water_velocity_point(sea, e[0], e[1], e[2], t0 + k * dt, work)
        substep(p, e, v, a, c, vw, dt, method)


# two functions, not one compiled twice: numba's disk cache does not key on parallel=True
# (see auvlab.envs.kernels._sonar_parallel)
@njit(cache=True, parallel=True)
def _batch_parallel(p, sea, eta, nu, ua, uc, t0, dt, n_sub, method):  # type: ignore[no-untyped-def]
    for b in prange(eta.shape[0]):
        _vehicle(p, sea, eta, nu, ua, uc, t0, dt, n_sub, method, b)


@njit(cache=True)
def _batch_serial(p, sea, eta, nu, ua, uc, t0, dt, n_sub, method):  # type: ignore[no-untyped-def]
    for b in range(eta.shape[0]):
        _vehicle(p, sea, eta, nu, ua, uc, t0, dt, n_sub, method, b)


def _inputs(params: Remus100Params, state: VehicleState, u_control: ArrayLike, n_sub: int
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    check_n_sub(n_sub)
    b = state.batch
    uc = as_batch(u_control, b, 3, "u_control")
    return (np.array(state.eta, dtype=np.float64, order="C"),
            np.array(state.nu, dtype=np.float64, order="C"),
            np.array(state.u_actual, dtype=np.float64, order="C"), uc)


def step_in_sea(params: Remus100Params, sea: Sea, state: VehicleState, u_control: ArrayLike,
                t0: float = 0.0, n_sub: int = 1) -> VehicleState:
    """Advance a batch by ``n_sub`` sub-steps of ``params.config.dt`` in ``sea`` (numba).

    Args:
        params: vehicle constants and config (integrator, dt, current frame).
        sea: the realised sea (:func:`auvlab.sim.sea.states.build_sea`, or ``World.sea``).
        state: vehicle state, batch B (not modified).
        u_control: (B, 3) or (3,) commands ``[rudder rad, stern rad, rpm]``, held.
        t0: sea time at the first sub-step [s]; sub-step k sees the sea at ``t0 + k dt``.
        n_sub: number of sub-steps, >= 1.

    Returns:
        The new state.

    Raises:
        ConfigError: bad ``n_sub`` or command shape.
    """
    eta, nu, ua, uc = _inputs(params, state, u_control, n_sub)
    kernel = _batch_parallel if state.batch >= SERIAL_BELOW else _batch_serial
    kernel(params.pack(), sea.packed, eta, nu, ua, uc, float(t0),
           float(params.config.dt), int(n_sub), integrator_code(params))
    return VehicleState(eta, nu, ua)


def step_in_sea_reference(params: Remus100Params, sea: Sea, state: VehicleState,
                          u_control: ArrayLike, t0: float = 0.0, n_sub: int = 1) -> VehicleState:
    """:func:`step_in_sea` over the numpy vehicle and :meth:`Sea.water_velocity` (reference)."""
    eta, nu, ua, uc = _inputs(params, state, u_control, n_sub)
    dt = float(params.config.dt)
    for k in range(n_sub):
        vw = sea.water_velocity(eta[:, :3], t0 + k * dt)
        eta, nu, ua = step_numpy(params, eta, nu, ua, uc, vw, dt, 1)
    return VehicleState(eta, nu, ua)
