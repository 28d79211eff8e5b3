"""PVS baseline: Fossen's ``depthHeadingAutopilot`` (PVS ``vehicles/remus100.py``, c717e07).

Re-derived from the equations (not copied):

* **Heading**: integral sliding-mode control with a 3rd-order reference model (Fossen 2021
  Eq. 16.479; PVS ``lib/control.integralSMC``, ``lib/guidance.refModel3``). With e = psi - psi_d,
  sigma = (r - r_d) + 2 lambda ssa(e) + lambda^2 int ssa(e), the Nomoto-inverse law
  delta_r = (T a_r + v_r - K_d sigma - K_sigma sat(sigma/phi_b)) / K, with v_r = r_d - 2 lambda
  ssa(e) - lambda^2 int and a_r = a_d - 2 lambda (r - r_d) - lambda^2 ssa(e). The reference model
  jerk is j_d = w^3 (psi_ref - psi_d) - (2 zeta + 1) w^2 r_d - (2 zeta + 1) w a_d, Euler-integrated,
  with r_d limited to r_max.
* **Depth**: successive loops. A first-order low-pass z_d of the depth reference (natural frequency
  wn_z), an outer PI theta_d = Kp_z ((z - z_d) + int(z - z_d) / T_z), and an inner pitch PID with
  heave feedback delta_s = -(-Kp_theta ssa(theta - theta_d) - Kd_theta q - Ki_theta int ssa(theta -
  theta_d) - K_w w) (PVS returns the negated stern command).

Default gains are PVS's published ones (:meth:`PvsConfig.published`); :meth:`PvsConfig.paper`
gives the authors' retuned set (demo code: wn 0.1 -> 0.8, r_max 5 -> 13.5 deg/s, wn_z 0.02 ->
0.15, Kp_theta 5 -> 6, Ki_theta 0.3 -> 0.05).

**Reference conversion** (the policy gives theta_ref and psi_dot_ref, paper Eq. (6)):

* heading: psi_ref integrates psi_dot_ref (limited to r_max), kept within ``e_psi_max`` of the
  vehicle heading so a turn the vehicle cannot follow does not wind up;
* depth: z_ref integrates the depth rate the pitch reference implies at the current speed,
  z_ref_dot = -U sin(theta_ref) (U the speed over ground), kept within ``e_z_max`` of the vehicle.
  In depth/heading mode the references pass through unchanged.

Initialisation: PVS starts its reference model and depth filter at 0 (vehicles start at the
surface heading north); here they start at the vehicle's heading and depth at the first call, and
the heading reference model is fed psi_d + ssa(psi_ref - psi_d) so it turns the short way.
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
    ActuatorLimits,
    LawController,
    PropellerConfig,
    exp_stale,
    integrate_heading,
    propeller_command,
    wrap_angle,
)

__all__ = ["PvsConfig", "Pvs", "pvs_law"]

_DEG = math.pi / 180.0


class PvsConfig(StrictModel):
    """Gains of PVS's depth and heading autopilot (defaults: PVS c717e07 ``remus100.__init__``)."""

    wn_d: float = Field(0.1, gt=0.0, le=5.0, description="heading reference model w_n [rad/s]")
    zeta_d: float = Field(1.0, gt=0.0, le=5.0, description="heading reference model damping")
    r_max: float = Field(5.0 * _DEG, gt=0.0, le=1.0, description="reference yaw-rate limit [rad/s]")
    lam: float = Field(0.1, gt=0.0, le=5.0, description="sliding-surface lambda [1/s]")
    phi_b: float = Field(0.1, gt=0.0, le=5.0, description="boundary-layer thickness")
    K_d: float = Field(0.5, ge=0.0, le=20.0, description="SMC linear gain")
    K_sigma: float = Field(0.05, ge=0.0, le=5.0, description="SMC switching gain")
    K_nomoto: float = Field(0.25, gt=0.0, le=10.0, description="Nomoto gain K [1/s]")
    T_nomoto: float = Field(1.0, gt=0.0, le=20.0, description="Nomoto time constant T [s]")
    wn_d_z: float = Field(
        0.02, gt=0.0, le=5.0, description="depth reference low-pass natural frequency [rad/s]"
    )
    Kp_z: float = Field(0.1, ge=0.0, le=5.0, description="outer depth loop gain [rad/m]")
    T_z: float = Field(100.0, gt=0.0, le=1e4, description="outer depth loop integral time [s]")
    Kp_theta: float = Field(5.0, ge=0.0, le=50.0, description="pitch loop P gain [rad/rad]")
    Kd_theta: float = Field(2.0, ge=0.0, le=50.0, description="pitch loop D gain [rad s/rad]")
    Ki_theta: float = Field(0.3, ge=0.0, le=20.0, description="pitch loop I gain [rad/(rad s)]")
    K_w: float = Field(5.0, ge=0.0, le=50.0, description="heave-velocity gain [rad s/m]")
    e_psi_max: float = Field(
        0.5 * math.pi, gt=0.0, le=math.pi,
        description="rate mode: bound on |psi_ref - psi| of the integrated heading [rad]",
    )
    e_z_max: float = Field(
        5.0, gt=0.0, le=100.0,
        description="pitch mode: bound on |z_ref - z| of the integrated depth [m]",
    )
    actuators: ActuatorLimits = ActuatorLimits()
    propeller: PropellerConfig = PropellerConfig()

    @classmethod
    def published(cls) -> PvsConfig:
        """PVS's published gains (c717e07), the defaults."""
        return cls()

    @classmethod
    def paper(cls) -> PvsConfig:
        """The authors' retuned gains (demo code HEAD 6e34cc2, FACTS 'S-surface and baselines')."""
        return cls(wn_d=0.8, r_max=13.5 * _DEG, wn_d_z=0.15, Kp_theta=6.0, Ki_theta=0.05)


(CP_WN, CP_ZD, CP_RMAX, CP_LAM, CP_PHIB, CP_KD, CP_KS, CP_K, CP_T, CP_WNZ, CP_KPZ, CP_TZ, CP_KPT,
 CP_KDT, CP_KIT, CP_KW, CP_EPSIMAX, CP_EZMAX, CP_DMAX, CP_NMAX, CP_NRATE, N_CP) = range(22)
# CS_X_Z / CS_E_Z memoise the depth filter's exp(-dt wn_z) (see base.exp_stale)
(CS_INIT, CS_PSI_D, CS_R_D, CS_A_D, CS_EINT, CS_Z_D, CS_ZINT, CS_THINT, CS_N, CS_PSI_REF,
 CS_Z_REF, CS_X_Z, CS_E_Z, N_CS) = range(14)


def _pack(cfg: PvsConfig) -> np.ndarray:
    cp = np.zeros(N_CP, dtype=np.float64)
    cp[:CP_EPSIMAX] = (cfg.wn_d, cfg.zeta_d, cfg.r_max, cfg.lam, cfg.phi_b, cfg.K_d, cfg.K_sigma,
                       cfg.K_nomoto, cfg.T_nomoto, cfg.wn_d_z, cfg.Kp_z, cfg.T_z, cfg.Kp_theta,
                       cfg.Kd_theta, cfg.Ki_theta, cfg.K_w)
    cp[CP_EPSIMAX], cp[CP_EZMAX] = cfg.e_psi_max, cfg.e_z_max
    cp[CP_DMAX], cp[CP_NMAX] = cfg.actuators.delta_max, cfg.actuators.n_max
    cp[CP_NRATE] = cfg.propeller.rpm_rate_max
    return cp


# error_model="numpy" and the read-compute-write shape: see s_surface_law (same reasons; every
# divisor here is a validated positive gain, so no division by zero).
@njit(cache=True, error_model="numpy")
def pvs_law(cp, cs, eta, nu, ua, ref, vw_meas, dt, uc_out):  # type: ignore[no-untyped-def]
    """One control step of PVS's depthHeadingAutopilot for one vehicle (``vw_meas`` unused)."""
    # ---- read: gains, inputs and state into locals, before any branch ----
    (wn, zd, r_max, lam, phi_b, k_d, k_sigma, k_nomoto, t_nomoto, wn_z, kp_z, t_z, kp_th, kd_th,
     ki_th, k_w, e_psi_max, ez_max, d_max, n_max, n_rate) = (
        cp[CP_WN], cp[CP_ZD], cp[CP_RMAX], cp[CP_LAM], cp[CP_PHIB], cp[CP_KD], cp[CP_KS],
        cp[CP_K], cp[CP_T], cp[CP_WNZ], cp[CP_KPZ], cp[CP_TZ], cp[CP_KPT], cp[CP_KDT],
        cp[CP_KIT], cp[CP_KW], cp[CP_EPSIMAX], cp[CP_EZMAX], cp[CP_DMAX], cp[CP_NMAX],
        cp[CP_NRATE])
    z, theta, psi = eta[2], eta[4], eta[5]
    u, v, w, q, r = nu[0], nu[1], nu[2], nu[4], nu[5]
    n_actual = ua[2]
    ref_theta, ref_psi_dot, ref_n = ref[REF_THETA], ref[REF_PSI_DOT], ref[REF_N]
    ref_z, ref_psi = ref[REF_Z], ref[REF_PSI]
    heading_mode = ref[REF_HEADING_MODE] > 0.5
    depth_mode = ref[REF_DEPTH_MODE] > 0.5
    init, psi_d, r_d, a_d = cs[CS_INIT], cs[CS_PSI_D], cs[CS_R_D], cs[CS_A_D]
    e_int, z_d, z_int, th_int = cs[CS_EINT], cs[CS_Z_D], cs[CS_ZINT], cs[CS_THINT]
    n_c, psi_ref_i, z_ref_i = cs[CS_N], cs[CS_PSI_REF], cs[CS_Z_REF]
    x_z, a = cs[CS_X_Z], cs[CS_E_Z]  # last (-dt wn_z, exp(-dt wn_z))
    if init == 0.0:
        init = 1.0
        psi_d = psi
        z_d = z
        psi_ref_i = psi
        z_ref_i = z
        n_c = n_actual
    # ---- reference conversion (policy references -> heading and depth) ----
    if heading_mode:
        psi_ref = ref_psi
    else:
        r_cmd = min(max(ref_psi_dot, -r_max), r_max)
        _, psi_ref_i = integrate_heading(psi_ref_i, psi, r_cmd, e_psi_max, dt)
        psi_ref = psi_ref_i
    if depth_mode:
        z_ref = ref_z
    else:
        speed = math.sqrt(u * u + v * v + w * w)
        ez = min(max(z_ref_i - z, -ez_max), ez_max)
        z_ref_i = z + ez - dt * speed * math.sin(ref_theta)
        z_ref = z_ref_i
    # ---- depth autopilot (successive loop closure) ----
    x = -dt * wn_z
    if exp_stale(x, x_z, a):
        x_z, a = x, math.exp(x)
        cs[CS_X_Z], cs[CS_E_Z] = x_z, a  # here, not at the end: see exp_stale
    z_d = a * z_d + (1.0 - a) * z_ref
    theta_d = kp_z * ((z - z_d) + z_int / t_z)
    e_th = wrap_angle(theta - theta_d)
    delta_s = -kp_th * e_th - kd_th * q - ki_th * th_int - k_w * w
    z_int += dt * (z - z_d)
    th_int += dt * e_th
    # ---- heading autopilot: integral SMC + 3rd-order reference model ----
    e_x = wrap_angle(psi - psi_d)
    e_v = r - r_d
    v_r_dot = a_d - 2.0 * lam * e_v - lam * lam * e_x
    v_r = r_d - 2.0 * lam * e_x - lam * lam * e_int
    sigma = e_v + 2.0 * lam * e_x + lam * lam * e_int
    s = sigma / phi_b
    sat = s if abs(s) <= 1.0 else math.copysign(1.0, s)
    delta_r = (t_nomoto * v_r_dot + v_r - k_d * sigma - k_sigma * sat) / k_nomoto
    e_int += dt * e_x
    target = psi_d + wrap_angle(psi_ref - psi_d)  # turn the short way
    j_d = (wn ** 3 * (target - psi_d) - (2.0 * zd + 1.0) * wn * wn * r_d
           - (2.0 * zd + 1.0) * wn * a_d)
    psi_d += dt * r_d
    r_d += dt * a_d
    a_d += dt * j_d
    r_d = min(max(r_d, -r_max), r_max)
    n_c = propeller_command(n_c, ref_n, n_max, n_rate, dt)
    # ---- write: state and commands ----
    cs[CS_INIT], cs[CS_PSI_D], cs[CS_R_D], cs[CS_A_D] = init, psi_d, r_d, a_d
    cs[CS_EINT], cs[CS_Z_D], cs[CS_ZINT], cs[CS_THINT] = e_int, z_d, z_int, th_int
    cs[CS_N], cs[CS_PSI_REF], cs[CS_Z_REF] = n_c, psi_ref_i, z_ref_i
    uc_out[0] = min(max(delta_r, -d_max), d_max)
    uc_out[1] = min(max(-delta_s, -d_max), d_max)
    uc_out[2] = n_c


class Pvs(LawController):
    """PVS's depth and heading autopilot (SMC + PI/PID); see the module docstring."""

    name: ClassVar[str] = "pvs"
    n_state: ClassVar[int] = N_CS
    law: ClassVar = staticmethod(pvs_law)
    config_type: ClassVar[type[StrictModel]] = PvsConfig

    def packed(self) -> np.ndarray:
        """Gains packed for :func:`pvs_law`."""
        return _pack(self.config)  # type: ignore[arg-type]

    def label(self) -> str:
        """Short gain label for plots."""
        c = self.config
        return (f"PVS SMC wn={c.wn_d:g} r_max={math.degrees(c.r_max):.1f}deg "
                f"depth wn_z={c.wn_d_z:g} Kp_th={c.Kp_theta:g} Ki_th={c.Ki_theta:g}")
