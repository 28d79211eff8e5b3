"""REMUS 100 actuators: amplitude saturation, first-order lag and optional rate limits (numpy).

Actuators are ``u = [delta_r, delta_s, n]``: tail rudder [rad], stern planes [rad], propeller
[rpm]. As in PVS ``remus100.dynamics`` the *actual* value is saturated (+-15 deg, +-1525 rpm)
before it is used and before it is integrated; the first-order dynamics are
``delta_dot = (delta_c - delta) / T_delta`` and ``n_dot = (n_c - n) / T_n``. auvlab adds, where
configured, saturation of the command and slew-rate limits (Fossen: an rpm step is unphysical).
The numba twin lives in :func:`auvlab.sim.vehicle.kernels.rates`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from auvlab.sim.vehicle.params import Remus100Params

__all__ = ["saturate", "actuator_rates"]


def _limits(params: Remus100Params) -> NDArray[np.float64]:
    return np.array([params.delta_max, params.delta_max, params.n_max])


def saturate(params: Remus100Params, u: NDArray[np.float64]) -> NDArray[np.float64]:
    """Clip actuator values to their limits.

    Args:
        params: vehicle constants (limits ``delta_max`` [rad], ``n_max`` [rpm]).
        u: (B, 3) ``[rudder rad, stern rad, rpm]``.

    Returns:
        (B, 3) clipped copy.
    """
    lim = _limits(params)
    return np.clip(u, -lim, lim)


def actuator_rates(params: Remus100Params, u_sat: NDArray[np.float64],
                   u_control: NDArray[np.float64]) -> NDArray[np.float64]:
    """First-order actuator rates with the configured slew-rate limits.

    Args:
        params: vehicle constants and config (``T_delta``, ``T_n`` [s]; ``fin_rate_max``
            [rad/s], ``rpm_rate_max`` [rpm/s], ``saturate_command``).
        u_sat: (B, 3) saturated actual actuator values [rad, rad, rpm].
        u_control: (B, 3) commands [rad, rad, rpm].

    Returns:
        (B, 3) rates ``[rad/s, rad/s, rpm/s]``.
    """
    c = params.config
    uc = saturate(params, u_control) if c.saturate_command else u_control
    T = np.array([params.T_delta, params.T_delta, params.T_n])
    rate = (uc - u_sat) / T
    fin = np.inf if c.fin_rate_max is None else c.fin_rate_max
    rpm = np.inf if c.rpm_rate_max is None else c.rpm_rate_max
    lim = np.array([fin, fin, rpm])
    return np.clip(rate, -lim, lim)
