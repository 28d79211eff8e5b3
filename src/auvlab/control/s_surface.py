"""S-surface controller (paper Eq. (8)) with model feed-forward and the current term Delta-u.

Paper Eq. (8): ``u = 2 / (1 + exp(-zeta1 e - zeta2 e_dot)) - 1 + Delta_u``, which equals
``tanh((zeta1 e + zeta2 e_dot) / 2) + Delta_u``: a saturated PD law plus a disturbance term. Near
e = 0 it is a linear PD with gains zeta1/2 and zeta2/2, so convergence is local and exponential
(not finite-time); the tanh bounds the output. auvlab applies it the way the classic S-surface
literature does and the authors' demo does not (FACTS, "S-surface and baselines"):

* ``e`` and ``e_dot`` are **normalised** by declared scales (``e_scale``, ``e_dot_scale``), and the
  output u in [-1, 1] is a normalised moment, scaled to the fin range (+-15 deg).
* **Yaw channel.** The yaw-rate reference psi_dot_ref (paper Eq. (6)) is integrated into a heading
  reference psi_d; e = ssa(psi_d - psi) and e_dot = psi_dot_d - psi_dot, so the rate error is the
  exact derivative of e (no numerical differentiation, no kick when the reference jumps every RL
  step) and the PD on heading acts as a PI on yaw rate (no steady rate error). psi_d is kept within
  ``e_psi_max`` of psi (anti-windup). In heading mode psi_d follows psi_ref through a first-order
  reference model (time constant ``heading_time_constant``) limited to the turn rate ``r_max``.
* **Pitch channel.** e = theta_d - theta and e_dot = theta_dot_d - theta_dot, where theta_dot_d is
  the derivative of the reference through a first-order filter (``derivative_time_constant``), so
  a reference step gives a bounded, decaying e_dot instead of a one-sub-step spike.
* **Depth outer loop** (depth mode): vertical line-of-sight guidance, the desired path angle
  sin gamma_d = z_dot_ref / U_r + (z_ref - z) / sqrt((z_ref - z)^2 + lookahead^2) (the reference's
  depth rate fed forward), theta_d = -asin(sin gamma_d - z_dot_c / U_r) limited to ``theta_max``.
* **Delta-u** (``feedforward``) is the normalised fin deflection that the nominal model
  (:class:`~auvlab.control.base.NominalModel`) needs to hold the reference in steady state, with the
  fin effectiveness computed from the velocity **relative to the water**:

  - rudder: N_delta = x_fin (1/2) rho U_rh^2 A_fin CL_r; the steady turn at psi_dot_d needs
    N_delta delta_r = (a + b U_rh) psi_dot_d + c psi_dot_d |psi_dot_d| (steady-turn damping
    identified on the model, see :class:`~auvlab.control.base.NominalModel`);
  - stern plane: M_delta = x_fin (1/2) rho U_rv^2 A_fin CL_s; holding theta_d needs
    -M_delta delta_s = W z_g sin(theta_d) (restoring, Fossen 2021 Eq. 4.15).

  With ``delta_u`` on, the ADCP-measured water velocity v_w enters through the body-frame current
  nu_c = R(Theta)^T v_w (Fossen 2021 Eq. 10.7): U_r uses nu_r = nu - nu_c, and the depth loop
  removes the current's contribution z_dot_c = [J_1(Theta) nu_c]_z to the depth rate. With
  ``delta_u`` off the controller assumes still water (nu_r = nu, z_dot_c = 0): it then misjudges
  the fin effectiveness whenever the current has a component along the body, which is what a head
  or following current (or a wave's orbital velocity) does.

Packed gains (``cp``) and state (``cs``) layouts are the ``CP_*`` / ``CS_*`` constants below.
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
    NominalModel,
    PropellerConfig,
    clip,
    euler_rates,
    integrate_heading,
    propeller_command,
    water_in_body,
    wrap_angle,
)

__all__ = [
    "SChannel",
    "SSurfaceConfig",
    "SSurface",
    "s_surface",
    "s_surface_law",
]


class SChannel(StrictModel):
    """Gains and normalisation of one S-surface channel (paper Eq. (8))."""

    zeta1: float = Field(
        description="surface coefficient on the normalised error", ge=0.01, le=20.0
    )
    zeta2: float = Field(
        description="surface coefficient on the normalised error rate", ge=0.0, le=20.0
    )
    e_scale: float = Field(gt=1e-3, le=3.0, description="error normalisation [rad]")
    e_dot_scale: float = Field(gt=1e-3, le=3.0, description="error-rate normalisation [rad/s]")


class SSurfaceConfig(StrictModel):
    """S-surface controller gains (every field bounded, so an LLM loop can tune them safely).

    Defaults: yaw (zeta1, zeta2) = (2, 1) and pitch (2, 1.5), with e normalised by 0.5 rad (yaw)
    and 0.35 rad (pitch) and e_dot by the 15 deg/s turn-rate limit. Linearised at 2 m/s on the
    nominal model this gives a critically damped heading loop (zeta ~ 1.0, omega_n ~ 0.85 rad/s)
    and a pitch loop with damping ratio ~ 1.0 at omega_n ~ 1.5 rad/s, five times faster than the
    depth outer loop (lookahead 10 m: time constant ~ 5 s), so the cascade does not limit-cycle.
    """

    yaw: SChannel = SChannel(zeta1=2.0, zeta2=1.0, e_scale=0.5, e_dot_scale=0.26)
    pitch: SChannel = SChannel(zeta1=2.0, zeta2=1.5, e_scale=0.35, e_dot_scale=0.26)
    r_max: float = Field(
        0.26, gt=0.0, le=1.0, description="yaw-rate reference limit [rad/s] (paper: 15 deg/s)"
    )
    heading_time_constant: float = Field(
        2.0, gt=0.0, le=60.0, description="heading reference model time constant [s]"
    )
    e_psi_max: float = Field(
        0.5, gt=0.0, le=math.pi, description="anti-windup bound on |psi_d - psi| [rad]"
    )
    derivative_time_constant: float = Field(
        0.5, gt=0.0, le=10.0, description="filter on the reference derivative [s]"
    )
    lookahead: float = Field(
        10.0, gt=0.5, le=200.0, description="depth line-of-sight lookahead distance [m]"
    )
    theta_max: float = Field(
        math.radians(30.0), gt=0.0, le=math.radians(60.0), description="pitch reference limit [rad]"
    )
    adcp_time_constant: float = Field(
        0.5, gt=0.0, le=10.0,
        description="low-pass filter on the ADCP current before Delta-u [s] (noise rejection)",
    )
    feedforward: bool = Field(True, description="add Delta-u (nominal-model fin feed-forward)")
    delta_u: bool = Field(
        True, description="use the ADCP-measured current in Delta-u and the depth loop"
    )
    actuators: ActuatorLimits = ActuatorLimits()
    propeller: PropellerConfig = PropellerConfig()
    model: NominalModel = NominalModel()


# packed gains
(CP_Z1Y, CP_Z2Y, CP_ESY, CP_EDSY, CP_Z1P, CP_Z2P, CP_ESP, CP_EDSP, CP_RMAX, CP_TPSI, CP_EPSIMAX,
 CP_TF, CP_LA, CP_THMAX, CP_FF, CP_DU, CP_DMAX, CP_NMAX, CP_NRATE, CP_RHO, CP_AFIN, CP_CLR,
 CP_CLS, CP_XFIN, CP_BG, CP_NR, CP_NRR, CP_UMIN, CP_CFULL, CP_TADCP, CP_NRU, N_CP) = range(32)
# state
CS_INIT, CS_PSI_D, CS_TH_X, CS_N, CS_VN, CS_VE, CS_VD, N_CS = range(8)


def _pack(cfg: SSurfaceConfig) -> np.ndarray:
    cp = np.zeros(N_CP, dtype=np.float64)
    y, p, m = cfg.yaw, cfg.pitch, cfg.model
    cp[[CP_Z1Y, CP_Z2Y, CP_ESY, CP_EDSY]] = y.zeta1, y.zeta2, y.e_scale, y.e_dot_scale
    cp[[CP_Z1P, CP_Z2P, CP_ESP, CP_EDSP]] = p.zeta1, p.zeta2, p.e_scale, p.e_dot_scale
    cp[CP_RMAX], cp[CP_TPSI], cp[CP_EPSIMAX] = cfg.r_max, cfg.heading_time_constant, cfg.e_psi_max
    cp[CP_TF], cp[CP_LA], cp[CP_THMAX] = cfg.derivative_time_constant, cfg.lookahead, cfg.theta_max
    cp[CP_FF], cp[CP_DU] = float(cfg.feedforward), float(cfg.delta_u)
    cp[CP_DMAX], cp[CP_NMAX] = cfg.actuators.delta_max, cfg.actuators.n_max
    cp[CP_NRATE] = cfg.propeller.rpm_rate_max
    cp[[CP_RHO, CP_AFIN, CP_CLR, CP_CLS, CP_XFIN]] = (
        m.rho, m.fin_area, m.cl_rudder, m.cl_stern, m.x_fin)
    cp[[CP_BG, CP_NR, CP_NRR, CP_UMIN]] = (
        m.bg_moment, m.yaw_damping, m.yaw_quadratic_damping, m.u_min)
    cp[CP_CFULL] = float(m.current_frame == "full")
    cp[CP_TADCP] = cfg.adcp_time_constant
    cp[CP_NRU] = m.yaw_damping_per_speed
    return cp


@njit(cache=True, inline="always")
def s_surface(zeta1: float, zeta2: float, e: float, e_dot: float) -> float:
    """Paper Eq. (8) without Delta-u: 2/(1+exp(-zeta1 e - zeta2 e_dot)) - 1 = tanh((.)/2)."""
    return math.tanh(0.5 * (zeta1 * e + zeta2 * e_dot))


@njit(cache=True)
def s_surface_law(cp, cs, eta, nu, ua, ref, vw_meas, dt, uc_out):  # type: ignore[no-untyped-def]
    """One control step of the S-surface controller for one vehicle (paper Eq. (8)).

    Args:
        cp: packed gains (``CP_*``).
        cs: (N_CS,) state row, mutated: [initialised, psi_d rad, reference-filter state rad, rpm].
        eta: (6,) pose [m, rad]; nu: (6,) velocity over ground [m/s, rad/s].
        ua: (3,) actual actuators [rad, rad, rpm].
        ref: (N_REF,) reference (see :mod:`auvlab.control.base`).
        vw_meas: (3,) ADCP-measured NED water velocity [m/s].
        dt: control step [s].
        uc_out: (3,) output, commanded [rudder rad, stern plane rad, rpm].
    """
    phi, theta, psi = eta[3], eta[4], eta[5]
    depth_mode = ref[REF_DEPTH_MODE] > 0.5
    heading_mode = ref[REF_HEADING_MODE] > 0.5
    th_max = cp[CP_THMAX]
    if cs[CS_INIT] == 0.0:
        cs[CS_INIT] = 1.0
        cs[CS_PSI_D] = psi
        cs[CS_TH_X] = theta if depth_mode else clip(ref[REF_THETA], -th_max, th_max)
        cs[CS_N] = ua[2]
        cs[CS_VN], cs[CS_VE], cs[CS_VD] = vw_meas[0], vw_meas[1], vw_meas[2]
    # current in body axes (Fossen 2021 Eq. 10.7), only if Delta-u may use the ADCP; the ADCP
    # reading is low-pass filtered first (exact first-order discretisation)
    uc = vc = wc = 0.0
    if cp[CP_DU] > 0.5:
        a = 1.0 - math.exp(-dt / cp[CP_TADCP])
        cs[CS_VN] += a * (vw_meas[0] - cs[CS_VN])
        cs[CS_VE] += a * (vw_meas[1] - cs[CS_VE])
        cs[CS_VD] += a * (vw_meas[2] - cs[CS_VD])
        uc, vc, wc = water_in_body(eta, cs[CS_VN:CS_VD + 1], cp[CP_CFULL] > 0.5)
    ur, vr, wr = nu[0] - uc, nu[1] - vc, nu[2] - wc
    umin2 = cp[CP_UMIN] * cp[CP_UMIN]
    q_h = 0.5 * cp[CP_RHO] * max(ur * ur + vr * vr, umin2) * cp[CP_AFIN] * cp[CP_XFIN]
    q_v = 0.5 * cp[CP_RHO] * max(ur * ur + wr * wr, umin2) * cp[CP_AFIN] * cp[CP_XFIN]
    d_max = cp[CP_DMAX]
    cth = math.cos(theta)
    theta_dot, psi_dot = euler_rates(eta, nu)

    # ---- yaw channel: heading reference psi_d integrated from the rate reference ----
    r_max = cp[CP_RMAX]
    if heading_mode:
        r_d = clip(ref[REF_PSI_DOT] + wrap_angle(ref[REF_PSI] - cs[CS_PSI_D]) / cp[CP_TPSI],
                   -r_max, r_max)
    else:
        r_d = clip(ref[REF_PSI_DOT], -r_max, r_max)
    e_psi, psi_d_next = integrate_heading(cs[CS_PSI_D], psi, r_d, cp[CP_EPSIMAX], dt)
    u_yaw = s_surface(cp[CP_Z1Y], cp[CP_Z2Y], e_psi / cp[CP_ESY], (r_d - psi_dot) / cp[CP_EDSY])
    if cp[CP_FF] > 0.5:
        u_h = math.sqrt(max(ur * ur + vr * vr, umin2))
        n_need = (cp[CP_NR] + cp[CP_NRU] * u_h) * r_d + cp[CP_NRR] * r_d * abs(r_d)
        u_yaw += n_need / (q_h * cp[CP_CLR]) / d_max
    uc_out[0] = d_max * clip(u_yaw, -1.0, 1.0)
    cs[CS_PSI_D] = psi_d_next

    # ---- pitch channel (depth outer loop in depth mode) ----
    if depth_mode:
        u_r = math.sqrt(max(ur * ur + vr * vr + wr * wr, umin2))
        e_z = ref[REF_Z] - eta[2]
        s_gamma = ref[REF_Z_DOT] / u_r + e_z / math.sqrt(e_z * e_z + cp[CP_LA] * cp[CP_LA])
        # depth rate the current adds: z row of J_1(Theta) nu_c (Fossen 2021 Eq. 2.18)
        zdot_c = -math.sin(theta) * uc + cth * math.sin(phi) * vc + cth * math.cos(phi) * wc
        s_max = math.sin(th_max)
        theta_d = -math.asin(clip(s_gamma - zdot_c / u_r, -s_max, s_max))
    else:
        theta_d = clip(ref[REF_THETA], -th_max, th_max)
    tf = cp[CP_TF]
    theta_dot_d = (theta_d - cs[CS_TH_X]) / tf
    u_pitch = s_surface(cp[CP_Z1P], cp[CP_Z2P], (theta_d - theta) / cp[CP_ESP],
                        (theta_dot_d - theta_dot) / cp[CP_EDSP])
    if cp[CP_FF] > 0.5:
        u_pitch += cp[CP_BG] * math.sin(theta_d) / (q_v * cp[CP_CLS]) / d_max
    # positive stern plane gives a nose-down moment: a nose-up demand is a negative deflection
    uc_out[1] = -d_max * clip(u_pitch, -1.0, 1.0)
    # exact discretisation of x_dot = (theta_d - x) / tf (stable for any dt)
    cs[CS_TH_X] += (theta_d - cs[CS_TH_X]) * (1.0 - math.exp(-dt / tf))

    # ---- propeller: rpm reference through a rate limit ----
    cs[CS_N] = propeller_command(cs[CS_N], ref[REF_N], cp[CP_NMAX], cp[CP_NRATE], dt)
    uc_out[2] = cs[CS_N]


class SSurface(LawController):
    """S-surface controller (paper Eq. (8)), batched; see the module docstring for the design.

    Args:
        config: an :class:`SSurfaceConfig`; or give its fields as keyword arguments.
        batch: initial number of vehicles.
    """

    name: ClassVar[str] = "s-surface"
    n_state: ClassVar[int] = N_CS
    law: ClassVar = staticmethod(s_surface_law)
    config_type: ClassVar[type[StrictModel]] = SSurfaceConfig

    def packed(self) -> np.ndarray:
        """Gains packed for :func:`s_surface_law`."""
        return _pack(self.config)  # type: ignore[arg-type]

    def label(self) -> str:
        """Short gain label for plots (the LLM loop's vision model reads it)."""
        c = self.config
        return (f"S-surface yaw zeta=({c.yaw.zeta1:g},{c.yaw.zeta2:g}) "
                f"pitch zeta=({c.pitch.zeta1:g},{c.pitch.zeta2:g}) "
                f"du={'on' if c.feedforward and c.delta_u else 'off'}")
