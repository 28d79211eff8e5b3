"""Drop-in for Fossen's Python Vehicle Simulator (PVS) ``remus100.dynamics``.

For researchers porting code from PVS (``vehicles/remus100.py``, MIT, commit c717e07)::

    from auvlab.pvs_compat import dynamics, attitude_euler
    nu, u_actual = dynamics(eta, nu, u_actual, u_control, sample_time, V_c, beta_c)
    eta = attitude_euler(eta, nu, sample_time)

Every argument keeps PVS's meaning; the result equals PVS's to rounding (tests hold it to 1e-9
against trajectories produced by running PVS). Unlike PVS, no input is modified in place. Both
functions run auvlab's batched model (:mod:`auvlab.sim.vehicle.remus100`) on a batch of one with
:meth:`~auvlab.sim.vehicle.params.VehicleConfig.pvs_exact`: PVS's yaw-only current, no free
surface, no command saturation, no rate limits, forward Euler.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvlab.errors import ConfigError
from auvlab.sim import gnc
from auvlab.sim.vehicle.remus100 import BACKENDS, Remus100Params, VehicleConfig

__all__ = ["dynamics", "attitude_euler", "pvs_params"]


@lru_cache(maxsize=1)
def pvs_params() -> Remus100Params:
    """The REMUS 100 constants with the PVS-exact configuration (cached)."""
    return Remus100Params(config=VehicleConfig.pvs_exact())


def _vec(x: ArrayLike, k: int, name: str) -> NDArray[np.float64]:
    a = np.array(x, dtype=np.float64).reshape(-1)
    if a.shape != (k,):
        raise ConfigError(name, f"shape {np.shape(x)}, expected ({k},)")
    return a


def dynamics(eta: ArrayLike, nu: ArrayLike, u_actual: ArrayLike, u_control: ArrayLike,
             sample_time: float, V_c: float = 0.0, beta_c: float = 0.0, *,
             backend: str = "numpy") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """PVS ``remus100.dynamics``: one forward-Euler step of the velocities and actuators.

    Args:
        eta: (6,) ``[x, y, z, phi, theta, psi]`` NED position [m] and Euler angles [rad].
        nu: (6,) ``[u, v, w, p, q, r]`` body velocities [m/s, rad/s].
        u_actual: (3,) actual ``[delta_r rad, delta_s rad, n rpm]``.
        u_control: (3,) commanded ``[delta_r rad, delta_s rad, n rpm]``.
        sample_time: step [s].
        V_c: current speed [m/s] (PVS ``V_current``).
        beta_c: current direction [rad] (PVS stores ``beta_current`` in rad after converting
            its constructor's degrees): the current flows towards ``beta_c`` in NED.
        backend: ``"numpy"`` (default, the per-call cost PVS users know) or ``"numba"``.

    Returns:
        ``(nu_next (6,), u_actual_next (3,))``, new arrays.

    Raises:
        ConfigError: a shape is wrong, ``sample_time <= 0`` or the backend is unknown.
    """
    e = _vec(eta, 6, "eta")
    n = _vec(nu, 6, "nu")
    ua = _vec(u_actual, 3, "u_actual")
    uc = _vec(u_control, 3, "u_control")
    if not sample_time > 0.0:
        raise ConfigError("sample_time", f"must be > 0, got {sample_time}")
    try:
        fn = BACKENDS[backend]
    except KeyError:
        raise ConfigError("backend", f"unknown {backend!r}; known: {', '.join(BACKENDS)}") from None
    vw = np.array([[V_c * math.cos(beta_c), V_c * math.sin(beta_c), 0.0]])
    # the Euler step of eta that comes with it is discarded: PVS's dynamics returns nu, u only
    _, nu1, ua1 = fn(pvs_params(), e[None, :], n[None, :], ua[None, :], uc[None, :], vw,
                     float(sample_time), 1)
    return nu1[0].copy(), ua1[0].copy()


def attitude_euler(eta: ArrayLike, nu: ArrayLike, sample_time: float) -> NDArray[np.float64]:
    """PVS ``gnc.attitudeEuler``: ``eta + sample_time * J(eta) nu`` (a new array).

    Args:
        eta: (6,) generalized position [m, rad].
        nu: (6,) body velocities [m/s, rad/s], in PVS's loop the ``nu`` just returned by
            :func:`dynamics`.
        sample_time: step [s].

    Returns:
        (6,) ``eta`` at the next step.
    """
    e = _vec(eta, 6, "eta")
    n = _vec(nu, 6, "nu")
    return e + sample_time * gnc.eta_dot(e[None, :], n[None, :])[0]
