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
    depth_rate_trig,
    euler_rates_trig,
    exp_stale,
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
# CS_X_TF / CS_E_TF memoise the reference filter's exp(-dt / T) (see base.exp_stale)
CS_INIT, CS_PSI_D, CS_IY, CS_IZ, CS_IP, CS_TH_X, CS_N, CS_X_TF, CS_E_TF, N_CS = range(10)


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
def _pid(kp: float, ki: float, kd: float, i_max: float, integ: float, e: float, e_dot: float,
         dt: float, d_max: float) -> tuple[float, float]:
    """One PID loop: ``(output [rad] clipped to +-d_max, next integral)``.

    Conditional integration (anti-windup): the integral ``integ`` of the error only advances
    while the output is not saturated in the direction the error pushes, and is clamped so its
    contribution stays within ``i_max``.
    """
    u = kp * e + ki * integ + kd * e_dot
    saturated = (u >= d_max and e > 0.0) or (u <= -d_max and e < 0.0)
    if not saturated and ki > 0.0:
        integ = min(max(integ + dt * e, -i_max / ki), i_max / ki)
    return min(max(u, -d_max), d_max), integ


# error_model="numpy" and the read-compute-write shape: see s_surface_law (same reasons; every
# divisor here is a validated positive gain or the cos(theta) floor, so no division by zero).
@njit(cache=True, error_model="numpy")
def pid_law(cp, cs, eta, nu, ua, ref, vw_meas, dt, uc_out):  # type: ignore[no-untyped-def]
    """One control step of the PID baseline for one vehicle (same signature as every law).

    ``vw_meas`` is unused: the PID has no disturbance feed-forward.
    """
    # ---- read: gains, inputs and state into locals, before any branch ----
    (y_kp, y_ki, y_kd, y_im, z_kp, z_ki, z_kd, z_im, p_kp, p_ki, p_kd, p_im, r_max, e_psi_max, tf,
     th_max, d_max, n_max, n_rate) = (
        cp[CP_YKP], cp[CP_YKI], cp[CP_YKD], cp[CP_YIM], cp[CP_ZKP], cp[CP_ZKI], cp[CP_ZKD],
        cp[CP_ZIM], cp[CP_PKP], cp[CP_PKI], cp[CP_PKD], cp[CP_PIM], cp[CP_RMAX], cp[CP_EPSIMAX],
        cp[CP_TF], cp[CP_THMAX], cp[CP_DMAX], cp[CP_NMAX], cp[CP_NRATE])
    z, phi, theta, psi = eta[2], eta[3], eta[4], eta[5]
    u, v, w, q, r = nu[0], nu[1], nu[2], nu[4], nu[5]
    n_actual = ua[2]
    ref_theta, ref_psi, ref_psi_dot = ref[REF_THETA], ref[REF_PSI], ref[REF_PSI_DOT]
    ref_z, ref_z_dot, ref_n = ref[REF_Z], ref[REF_Z_DOT], ref[REF_N]
    heading_mode = ref[REF_HEADING_MODE] > 0.5
    depth_mode = ref[REF_DEPTH_MODE] > 0.5
    init, psi_d, i_y, i_z = cs[CS_INIT], cs[CS_PSI_D], cs[CS_IY], cs[CS_IZ]
    i_p, th_x, n_c = cs[CS_IP], cs[CS_TH_X], cs[CS_N]
    x_tf, e_tf = cs[CS_X_TF], cs[CS_E_TF]
    if init == 0.0:
        init = 1.0
        psi_d = psi
        th_x = min(max(ref_theta, -th_max), th_max)
        n_c = n_actual
    # attitude trigonometry once (shared by the Euler rates and the depth rate)
    cphi, sphi, cth = math.cos(phi), math.sin(phi), math.cos(theta)
    theta_dot, psi_dot = euler_rates_trig(cphi, sphi, cth, q, r)
    r_d = min(max(ref_psi_dot, -r_max), r_max)
    # ---- yaw ----
    if heading_mode:
        e_psi = wrap_angle(ref_psi - psi)
        psi_d = ref_psi
    else:
        e_psi, psi_d = integrate_heading(psi_d, psi, r_d, e_psi_max, dt)
    rudder, i_y = _pid(y_kp, y_ki, y_kd, y_im, i_y, e_psi, r_d - psi_dot, dt, d_max)
    # ---- depth or pitch ----
    if depth_mode:
        z_dot = depth_rate_trig(cphi, sphi, cth, math.sin(theta), u, v, w)
        stern, i_z = _pid(z_kp, z_ki, z_kd, z_im, i_z, ref_z - z, ref_z_dot - z_dot,
                          dt, d_max)
    else:
        theta_d = min(max(ref_theta, -th_max), th_max)
        theta_dot_d = (theta_d - th_x) / tf
        x = -dt / tf
        if exp_stale(x, x_tf, e_tf):
            x_tf, e_tf = x, math.exp(x)
            cs[CS_X_TF], cs[CS_E_TF] = x_tf, e_tf  # here, not at the end: see exp_stale
        th_x += (theta_d - th_x) * (1.0 - e_tf)
        stern, i_p = _pid(p_kp, p_ki, p_kd, p_im, i_p, theta_d - theta,
                          theta_dot_d - theta_dot, dt, d_max)
        stern = -stern
    n_c = propeller_command(n_c, ref_n, n_max, n_rate, dt)
    # ---- write: state and commands ----
    cs[CS_INIT], cs[CS_PSI_D], cs[CS_IY], cs[CS_IZ] = init, psi_d, i_y, i_z
    cs[CS_IP], cs[CS_TH_X], cs[CS_N] = i_p, th_x, n_c
    uc_out[0], uc_out[1], uc_out[2] = rudder, stern, n_c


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
