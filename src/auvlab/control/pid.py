"""PID baseline: separate yaw and depth (or pitch) loops with anti-windup (paper Sec. IV-B).

The paper's baseline is "conventional PID controllers for separate yaw and depth control". Each
loop is ``delta = kp e + ki int(e) + kd e_dot``, with

* **yaw**: e = ssa(psi_d - psi), e_dot = psi_dot_d - psi_dot. In rate mode (paper Eq. (6)) psi_d
  integrates the yaw-rate reference (so the loop is a PID on heading, a PI-plus-acceleration law on
  yaw rate), kept within ``e_psi_max`` of psi; in heading mode psi_d = psi_ref (a step goes straight
  into the loop, as in a conventional autopilot; psi_dot_d is the reference's rate feed-forward);
* **depth** (depth mode): e = z_ref - z, e_dot = z_dot_ref - z_dot with z_dot the measured
  depth rate and z_dot_ref the reference's rate (no kick on reference steps); a positive stern
  plane pitches the nose down, i.e. increases depth, so delta_s = +(kp e + ki int + kd e_dot);
* **pitch** (pitch mode, the RL policy's theta_ref): e = theta_ref - theta, e_dot =
  theta_dot_ref,f - theta_dot (filtered reference derivative), delta_s = -(PID).

Anti-windup: conditional integration (the integrator freezes while the output is saturated in the
direction the error pushes) plus a clamp ``i_max`` on the integral's contribution [rad].
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from numba import njit
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.control.base import (
    REF_DEPTH_MODE,
    REF_HEADING_MODE,
    REF_N,
    REF_PSI,
    REF_PSI_DOT,
    REF_THETA,
    REF_Z,
    REF_Z_DOT,
    ActuatorLimits,
    LawController,
    PropellerConfig,
    depth_rate,
    euler_rates,
    integrate_heading,
    propeller_command,
    wrap_angle,
)

__all__ = ["PidGains", "PidConfig", "Pid", "pid_law"]


class PidGains(StrictModel):
    """Gains of one PID loop; the output is a fin angle [rad]."""

    kp: float = Field(ge=0.0, le=50.0, description="proportional gain [rad per unit error]")
    ki: float = Field(ge=0.0, le=10.0, description="integral gain [rad per unit error s]")
    kd: float = Field(ge=0.0, le=50.0, description="derivative gain [rad per unit error/s]")
    i_max: float = Field(
        0.15, ge=0.0, le=1.0, description="clamp of the integral term's contribution [rad]"
    )


class PidConfig(StrictModel):
    """PID gains (bounded fields), tuned in calm water on the shipped Fig. 4-like reference.

    Tuning: grid over depth (kp, kd, ki) in {0.04..0.3} x {0.3..1.2} x {0..0.01} and yaw (kp, kd)
    in {0.5..2.5}^2 (``run_tracking`` metrics, calm, 400 s); chosen: the lowest RMSE whose
    oscillation index stays under 3 crossings/min (depth 0.3/0.6/0.01: 0.17 m, 2.7 /min; yaw
    2.5/2.5: 2.1 deg), the same criterion the S-surface defaults meet.

    Units of the gains: yaw per rad of heading error, depth per m of depth error, pitch per rad.
    """

    yaw: PidGains = PidGains(kp=2.5, ki=0.02, kd=2.5)
    depth: PidGains = PidGains(kp=0.3, ki=0.01, kd=0.6)
    pitch: PidGains = PidGains(kp=1.0, ki=0.1, kd=0.6)
    r_max: float = Field(0.26, gt=0.0, le=1.0, description="yaw-rate reference limit [rad/s]")
    e_psi_max: float = Field(
        0.5, gt=0.0, le=math.pi, description="rate mode: bound on |psi_d - psi| [rad]"
    )
    derivative_time_constant: float = Field(
        0.5, gt=0.0, le=10.0, description="filter on the pitch reference derivative [s]"
    )
    theta_max: float = Field(
        math.radians(30.0), gt=0.0, le=math.radians(60.0), description="pitch reference limit [rad]"
    )
    actuators: ActuatorLimits = ActuatorLimits()
    propeller: PropellerConfig = PropellerConfig()


(CP_YKP, CP_YKI, CP_YKD, CP_YIM, CP_ZKP, CP_ZKI, CP_ZKD, CP_ZIM, CP_PKP, CP_PKI, CP_PKD, CP_PIM,
 CP_RMAX, CP_EPSIMAX, CP_TF, CP_THMAX, CP_DMAX, CP_NMAX, CP_NRATE, N_CP) = range(20)
CS_INIT, CS_PSI_D, CS_IY, CS_IZ, CS_IP, CS_TH_X, CS_N, N_CS = range(8)


def _pack(cfg: PidConfig) -> np.ndarray:
    cp = np.zeros(N_CP, dtype=np.float64)
    for base, g in ((CP_YKP, cfg.yaw), (CP_ZKP, cfg.depth), (CP_PKP, cfg.pitch)):
        cp[base:base + 4] = g.kp, g.ki, g.kd, g.i_max
    cp[CP_RMAX], cp[CP_EPSIMAX] = cfg.r_max, cfg.e_psi_max
    cp[CP_TF], cp[CP_THMAX] = cfg.derivative_time_constant, cfg.theta_max
    cp[CP_DMAX], cp[CP_NMAX] = cfg.actuators.delta_max, cfg.actuators.n_max
    cp[CP_NRATE] = cfg.propeller.rpm_rate_max
    return cp


@njit(cache=True, inline="always")
def _pid(cp, cs, k0: int, ic: int, e: float, e_dot: float, dt: float, d_max: float) -> float:  # type: ignore[no-untyped-def]
    """PID output [rad], clipped to +-d_max, with conditional integration (anti-windup)."""
    kp, ki, kd, i_max = cp[k0], cp[k0 + 1], cp[k0 + 2], cp[k0 + 3]
    u = kp * e + ki * cs[ic] + kd * e_dot
    saturated = (u >= d_max and e > 0.0) or (u <= -d_max and e < 0.0)
    if not saturated and ki > 0.0:
        cs[ic] = min(max(cs[ic] + dt * e, -i_max / ki), i_max / ki)
    return min(max(u, -d_max), d_max)


@njit(cache=True)
def pid_law(cp, cs, eta, nu, ua, ref, vw_meas, dt, uc_out):  # type: ignore[no-untyped-def]
    """One control step of the PID baseline for one vehicle (same signature as every law).

    ``vw_meas`` is unused: the PID has no disturbance feed-forward.
    """
    theta, psi = eta[4], eta[5]
    d_max = cp[CP_DMAX]
    th_max = cp[CP_THMAX]
    if cs[CS_INIT] == 0.0:
        cs[CS_INIT] = 1.0
        cs[CS_PSI_D] = psi
        cs[CS_TH_X] = min(max(ref[REF_THETA], -th_max), th_max)
        cs[CS_N] = ua[2]
    theta_dot, psi_dot = euler_rates(eta, nu)
    r_max = cp[CP_RMAX]
    r_d = min(max(ref[REF_PSI_DOT], -r_max), r_max)
    # ---- yaw ----
    if ref[REF_HEADING_MODE] > 0.5:
        e_psi = wrap_angle(ref[REF_PSI] - psi)
        cs[CS_PSI_D] = ref[REF_PSI]
    else:
        e_psi, cs[CS_PSI_D] = integrate_heading(cs[CS_PSI_D], psi, r_d, cp[CP_EPSIMAX], dt)
    uc_out[0] = _pid(cp, cs, CP_YKP, CS_IY, e_psi, r_d - psi_dot, dt, d_max)
    # ---- depth or pitch ----
    if ref[REF_DEPTH_MODE] > 0.5:
        e_z = ref[REF_Z] - eta[2]
        uc_out[1] = _pid(cp, cs, CP_ZKP, CS_IZ, e_z, ref[REF_Z_DOT] - depth_rate(eta, nu),
                          dt, d_max)
    else:
        theta_d = min(max(ref[REF_THETA], -th_max), th_max)
        tf = cp[CP_TF]
        theta_dot_d = (theta_d - cs[CS_TH_X]) / tf
        cs[CS_TH_X] += (theta_d - cs[CS_TH_X]) * (1.0 - math.exp(-dt / tf))
        uc_out[1] = -_pid(cp, cs, CP_PKP, CS_IP, theta_d - theta, theta_dot_d - theta_dot, dt,
                          d_max)
    cs[CS_N] = propeller_command(cs[CS_N], ref[REF_N], cp[CP_NMAX], cp[CP_NRATE], dt)
    uc_out[2] = cs[CS_N]


class Pid(LawController):
    """PID baseline with separate yaw and depth/pitch loops; see the module docstring."""

    name: ClassVar[str] = "pid"
    n_state: ClassVar[int] = N_CS
    law: ClassVar = staticmethod(pid_law)
    config_type: ClassVar[type[StrictModel]] = PidConfig

    def packed(self) -> np.ndarray:
        """Gains packed for :func:`pid_law`."""
        return _pack(self.config)  # type: ignore[arg-type]

    def label(self) -> str:
        """Short gain label for plots."""
        c = self.config
        return (f"PID yaw (kp,ki,kd)=({c.yaw.kp:g},{c.yaw.ki:g},{c.yaw.kd:g}) "
                f"depth=({c.depth.kp:g},{c.depth.ki:g},{c.depth.kd:g})")
