"""Ideal mode: no hydrodynamics; the reference moves the vehicle kinematically (paper Table II).

Paper: "an idealized control setting (Ideal) ... removes hydrodynamic limitations and the RL policy
can directly change the AUVs' positions". Within the limits of paper Table I:

* speed U = u_max * clip(n_ref / n_max, 0, 1) (2.3 m/s at 1525 rpm), reached at once;
* yaw rate psi_dot = clip(psi_dot_ref, +-r_max) (15 deg/s); in heading mode the heading moves
  towards psi_ref at up to r_max;
* pitch theta moves towards clip(theta_ref, +-theta_max) at up to ``q_max``; in depth mode the
  pitch is the one that points the path at z_ref within one step, limited the same way;
* position: x_dot = U cos(theta) cos(psi), y_dot = U cos(theta) sin(psi), z_dot = -U sin(theta)
  (Fossen 2021 Eq. 2.18 with v = w = 0). Roll stays 0; the water does not move the vehicle.

Environments use :class:`Ideal` (``kinematic = True`` in the registry) in place of the vehicle
dynamics: :meth:`Ideal.step` advances the pose directly.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from numba import njit, prange
from pydantic import Field

from auvlab.config import StrictModel, validate
from auvlab.control.base import (
    N_REF,
    REF_DEPTH_MODE,
    REF_HEADING_MODE,
    REF_N,
    REF_PSI,
    REF_PSI_DOT,
    REF_THETA,
    REF_Z,
    validate_inputs,
    wrap_angle,
)
from auvlab.errors import ConfigError

__all__ = ["IdealConfig", "Ideal", "ideal_substep", "ideal_steps"]


class IdealConfig(StrictModel):
    """Limits of the Ideal mode (paper Table I)."""

    u_max: float = Field(2.3, gt=0.0, le=5.0, description="speed at n_max [m/s] (paper)")
    n_max: float = Field(1525.0, gt=0.0, le=3000.0, description="propeller limit [rpm] (paper)")
    r_max: float = Field(math.radians(15.0), gt=0.0, le=1.0, description="turn rate limit [rad/s]")
    q_max: float = Field(math.radians(15.0), gt=0.0, le=2.0, description="pitch rate limit [rad/s]")
    theta_max: float = Field(
        math.radians(30.0), gt=0.0, le=math.radians(80.0), description="pitch limit [rad]"
    )


CP_UMAX, CP_NMAX, CP_RMAX, CP_QMAX, CP_THMAX, N_CP = range(6)


@njit(cache=True, inline="always")
def _toward(x: float, target: float, rate: float, dt: float) -> float:
    step = rate * dt
    return x + min(max(target - x, -step), step)


@njit(cache=True)
def ideal_substep(cp, eta, nu, ref, dt):  # type: ignore[no-untyped-def]
    """Advance one vehicle kinematically by dt [s], in place on eta (6,) and nu (6,)."""
    speed = cp[CP_UMAX] * min(max(ref[REF_N] / cp[CP_NMAX], 0.0), 1.0)
    r_max, th_max = cp[CP_RMAX], cp[CP_THMAX]
    psi, theta = eta[5], eta[4]
    if ref[REF_HEADING_MODE] > 0.5:
        r = min(max(wrap_angle(ref[REF_PSI] - psi) / dt, -r_max), r_max)
    else:
        r = min(max(ref[REF_PSI_DOT], -r_max), r_max)
    if ref[REF_DEPTH_MODE] > 0.5:
        if speed > 0.0:
            s = min(max(-(ref[REF_Z] - eta[2]) / (speed * dt), -1.0), 1.0)
            theta_t = math.asin(s)
        else:
            theta_t = 0.0
    else:
        theta_t = ref[REF_THETA]
    theta_t = min(max(theta_t, -th_max), th_max)
    theta_new = _toward(theta, theta_t, cp[CP_QMAX], dt)
    q = (theta_new - theta) / dt
    psi_new = wrap_angle(psi + dt * r)
    cth = math.cos(theta_new)
    eta[0] += dt * speed * cth * math.cos(psi_new)
    eta[1] += dt * speed * cth * math.sin(psi_new)
    eta[2] -= dt * speed * math.sin(theta_new)
    eta[3] = 0.0
    eta[4] = theta_new
    eta[5] = psi_new
    nu[0], nu[1], nu[2], nu[3], nu[4], nu[5] = speed, 0.0, 0.0, 0.0, q, r


@njit(cache=True, parallel=True)
def ideal_steps(cp, eta, nu, ref, dt, n_sub):  # type: ignore[no-untyped-def]
    """``n_sub`` kinematic sub-steps for a batch, in place (eta, nu (B, 6); ref (B, N_REF))."""
    for b in prange(eta.shape[0]):
        for _ in range(n_sub):
            ideal_substep(cp, eta[b], nu[b], ref[b], dt)


class Ideal:
    """Kinematic Ideal mode; :meth:`step` replaces the vehicle dynamics.

    Args:
        config: an :class:`IdealConfig`, or its fields as keyword arguments.
    """

    name: ClassVar[str] = "ideal"
    kinematic: ClassVar[bool] = True

    def __init__(self, config: IdealConfig | None = None, **limits: float) -> None:
        self.config = config if config is not None else validate(IdealConfig, limits, "ideal")
        c = self.config
        self._cp = np.array([c.u_max, c.n_max, c.r_max, c.q_max, c.theta_max], dtype=np.float64)

    def packed(self) -> np.ndarray:
        """Limits packed for :func:`ideal_substep`."""
        return self._cp.copy()

    def reset(self, batch: int | None = None, mask: np.ndarray | None = None) -> None:
        """Nothing to forget (the Ideal mode is memoryless)."""

    def label(self) -> str:
        """Short label for plots."""
        return f"Ideal U<={self.config.u_max:g} m/s, r<={math.degrees(self.config.r_max):g} deg/s"

    def step(self, eta: np.ndarray, nu: np.ndarray, ref: np.ndarray, dt: float = 0.05,
             n_sub: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Move every vehicle for ``n_sub * dt`` seconds (inputs untouched).

        Args:
            eta: (B, 6) pose [m, rad]; nu: (B, 6) velocity [m/s, rad/s].
            ref: (B, N_REF) reference.
            dt: sub-step [s]; n_sub: number of sub-steps.

        Returns:
            New ``(eta, nu)``.
        """
        ua = np.zeros((np.shape(eta)[0], 3))
        eta, nu, _, ref, _ = validate_inputs(eta, nu, ua, ref, None)
        if ref.shape[1] != N_REF or not dt > 0.0:
            raise ConfigError("ideal.dt", "dt must be positive")
        eta_o, nu_o = eta.copy(), nu.copy()
        ideal_steps(self._cp, eta_o, nu_o, ref, float(dt), int(n_sub))
        return eta_o, nu_o
