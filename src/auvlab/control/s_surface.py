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
    depth_rate_trig,
    euler_rates_trig,
    exp_stale,
    integrate_heading,
    propeller_command,
    same_float,
    water_in_body_trig,
    wrap_angle,
)
from auvlab.sim.polytrig import sincos_poly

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


# packed gains: the law multiplies, so every divisor is packed as its reciprocal (CP_I*), and
# CP_STHMAX = sin(theta_max) is precomputed for the depth loop
(CP_Z1Y, CP_Z2Y, CP_IESY, CP_IEDSY, CP_Z1P, CP_Z2P, CP_IESP, CP_IEDSP, CP_RMAX, CP_ITPSI,
 CP_EPSIMAX, CP_ITF, CP_LA, CP_THMAX, CP_FF, CP_DU, CP_DMAX, CP_NMAX, CP_NRATE, CP_QFIN,
 CP_IRUD, CP_ISTERN, CP_BG, CP_NR, CP_NRR, CP_UMIN, CP_CFULL, CP_ITADCP, CP_NRU, CP_STHMAX,
 N_CP) = range(31)
# state; CS_X_* / CS_E_* memoise the filters' exp(-dt / T) (see base.exp_stale), CS_TH_KEY /
# CS_TH_SIN the pitch mode's sin(theta_d) (held over an RL step's sub-steps; base.same_float)
(CS_INIT, CS_PSI_D, CS_TH_X, CS_N, CS_VN, CS_VE, CS_VD, CS_X_ADCP, CS_E_ADCP, CS_X_TF, CS_E_TF,
 CS_TH_KEY, CS_TH_SIN, N_CS) = range(14)


def _pack(cfg: SSurfaceConfig) -> np.ndarray:
    cp = np.zeros(N_CP, dtype=np.float64)
    y, p, m = cfg.yaw, cfg.pitch, cfg.model
    cp[[CP_Z1Y, CP_Z2Y, CP_IESY, CP_IEDSY]] = y.zeta1, y.zeta2, 1 / y.e_scale, 1 / y.e_dot_scale
    cp[[CP_Z1P, CP_Z2P, CP_IESP, CP_IEDSP]] = p.zeta1, p.zeta2, 1 / p.e_scale, 1 / p.e_dot_scale
    cp[CP_RMAX], cp[CP_ITPSI] = cfg.r_max, 1 / cfg.heading_time_constant
    cp[CP_EPSIMAX] = cfg.e_psi_max
    cp[CP_ITF] = 1 / cfg.derivative_time_constant
    cp[CP_LA], cp[CP_THMAX] = cfg.lookahead, cfg.theta_max
    cp[CP_FF], cp[CP_DU] = float(cfg.feedforward), float(cfg.delta_u)
    d_max = cfg.actuators.delta_max
    cp[CP_DMAX], cp[CP_NMAX] = d_max, cfg.actuators.n_max
    cp[CP_NRATE] = cfg.propeller.rpm_rate_max
    # fin moment per dynamic pressure x_fin (1/2) rho A_fin, and 1 / (CL delta_max) per channel
    cp[CP_QFIN] = 0.5 * m.rho * m.fin_area * m.x_fin
    cp[CP_IRUD], cp[CP_ISTERN] = 1 / (m.cl_rudder * d_max), 1 / (m.cl_stern * d_max)
    cp[[CP_BG, CP_NR, CP_NRR, CP_UMIN]] = (
        m.bg_moment, m.yaw_damping, m.yaw_quadratic_damping, m.u_min)
    cp[CP_CFULL] = float(m.current_frame == "full")
    cp[CP_ITADCP] = 1 / cfg.adcp_time_constant
    cp[CP_NRU] = m.yaw_damping_per_speed
    cp[CP_STHMAX] = math.sin(cfg.theta_max)  # libm's sin, as math.sin in the law
    return cp


@njit(cache=True, inline="always", error_model="numpy")
def s_surface(zeta1: float, zeta2: float, e: float, e_dot: float) -> float:
    """Paper Eq. (8) without Delta-u: 2/(1+exp(-zeta1 e - zeta2 e_dot)) - 1 (= tanh((.)/2)).

    Evaluated as written: one exp is ~5x cheaper than libm's tanh, and the result differs from
    tanh by at most 2 ulp of 1 (4.5e-16) absolute (the cancellation near 0 is absolute, not
    relative, error; tests/sim/test_polytrig.py). exp
    overflows to inf for a very negative argument, giving exactly -1; NaN stays NaN.
    """
    return 2.0 / (1.0 + math.exp(-(zeta1 * e + zeta2 * e_dot))) - 1.0


# Why the laws look the way they do (the same in pid_law and pvs_law), for speed - a law runs
# every vehicle sub-step, next to the vehicle dynamics, and must cost well under it:
#
# * read-compute-write: every gain, input and state value is read into a local before the first
#   branch, and the state and commands are written once at the end. An array read inside a
#   branch, or reads and writes interleaved across branches, made numba keep its reference counts
#   on the argument arrays (~a dozen lock-prefixed atomic increments and decrements per call, each
#   a pipeline barrier, >40% of the law's time); in this shape numba prunes them all.
# * error_model="numpy": a float division by zero gives inf instead of raising. Every divisor is
#   a validated positive gain, a floored speed or the cos(theta) floor, so no result changes; it
#   removes the zero checks and their raise paths, which also kept reference counts alive.
# The last two points are the S-surface law's own (PID and PVS cost ~0.3x a sub-step already):
# * the attitude's sines and cosines are computed once, by the inline polynomial of
#   :mod:`auvlab.sim.polytrig` (libm's sin and cos are calls, ~17 ns each for an angle away from
#   0), and passed to the ``*_trig`` helpers; sin(theta_d) in depth mode is the asin argument.
# * every divisor that is a gain is packed as its reciprocal, and fastmath 'contract' (FMA
#   formation only: no reassociation, NaN and inf propagate) fuses the multiply-adds; together
#   with the polynomial trig this cut the S-surface law from ~0.7x to ~0.55x a vehicle sub-step
#   (``auvlab bench sim``, controller_cost records).
# * the pitch mode's sin(theta_d) is memoised in the state row, keyed bit for bit
#   (``base.same_float``): the reference is held over an RL step's sub-steps, so the polynomial
#   runs once per RL step (0.65x -> 0.61x a sub-step on 2026-12-18).
@njit(cache=True, error_model="numpy", fastmath={"contract"})
def s_surface_law(cp, cs, eta, nu, ua, ref, vw_meas, dt, uc_out):  # type: ignore[no-untyped-def]
    """One control step of the S-surface controller for one vehicle (paper Eq. (8)).

    Args:
        cp: packed gains (``CP_*``).
        cs: (N_CS,) state row, mutated: [initialised, psi_d rad, reference-filter state rad, rpm,
            filtered ADCP current NED m/s, the memos of ``CS_X_*`` ... ``CS_TH_SIN``].
        eta: (6,) pose [m, rad]; nu: (6,) velocity over ground [m/s, rad/s].
        ua: (3,) actual actuators [rad, rad, rpm].
        ref: (N_REF,) reference (see :mod:`auvlab.control.base`).
        vw_meas: (3,) ADCP-measured NED water velocity [m/s].
        dt: control step [s].
        uc_out: (3,) output, commanded [rudder rad, stern plane rad, rpm].
    """
    # ---- read: gains, inputs and state into locals, before any branch ----
    (z1y, z2y, iesy, iedsy, z1p, z2p, iesp, iedsp, r_max, itpsi, e_psi_max, itf, la, th_max, ff,
     du, d_max, n_max, n_rate, q_fin, irud, istern, bg, n_r, n_rr, u_min, c_full, itadcp, n_ru,
     s_max) = (cp[CP_Z1Y], cp[CP_Z2Y], cp[CP_IESY], cp[CP_IEDSY], cp[CP_Z1P], cp[CP_Z2P],
               cp[CP_IESP], cp[CP_IEDSP], cp[CP_RMAX], cp[CP_ITPSI], cp[CP_EPSIMAX], cp[CP_ITF],
               cp[CP_LA], cp[CP_THMAX], cp[CP_FF], cp[CP_DU], cp[CP_DMAX], cp[CP_NMAX],
               cp[CP_NRATE], cp[CP_QFIN], cp[CP_IRUD], cp[CP_ISTERN], cp[CP_BG], cp[CP_NR],
               cp[CP_NRR], cp[CP_UMIN], cp[CP_CFULL], cp[CP_ITADCP], cp[CP_NRU], cp[CP_STHMAX])
    z, phi, theta, psi = eta[2], eta[3], eta[4], eta[5]
    u, v, w, q, r = nu[0], nu[1], nu[2], nu[4], nu[5]
    n_actual = ua[2]
    ref_theta, ref_psi_dot, ref_n = ref[REF_THETA], ref[REF_PSI_DOT], ref[REF_N]
    ref_z, ref_psi, ref_z_dot = ref[REF_Z], ref[REF_PSI], ref[REF_Z_DOT]
    depth_mode = ref[REF_DEPTH_MODE] > 0.5
    heading_mode = ref[REF_HEADING_MODE] > 0.5
    vw_n, vw_e, vw_d = vw_meas[0], vw_meas[1], vw_meas[2]
    init, psi_d, th_x, n_c = cs[CS_INIT], cs[CS_PSI_D], cs[CS_TH_X], cs[CS_N]
    vn, ve, vd = cs[CS_VN], cs[CS_VE], cs[CS_VD]
    x_adcp, e_adcp, x_tf, e_tf = cs[CS_X_ADCP], cs[CS_E_ADCP], cs[CS_X_TF], cs[CS_E_TF]
    th_key, th_sin = cs[CS_TH_KEY], cs[CS_TH_SIN]
    if init == 0.0:
        init = 1.0
        psi_d = psi
        th_x = theta if depth_mode else clip(ref_theta, -th_max, th_max)
        n_c = n_actual
        vn, ve, vd = vw_n, vw_e, vw_d
        th_key = math.nan  # no memoised sin(theta_d) yet
    # attitude trigonometry once (current rotation, Euler rates, depth rate of the current)
    sphi, cphi = sincos_poly(phi)
    sth, cth = sincos_poly(theta)
    # current in body axes (Fossen 2021 Eq. 10.7), only if Delta-u may use the ADCP; the ADCP
    # reading is low-pass filtered first (exact first-order discretisation)
    uc = vc = wc = 0.0
    if du > 0.5:
        x = -dt * itadcp
        if exp_stale(x, x_adcp, e_adcp):
            x_adcp, e_adcp = x, math.exp(x)
            cs[CS_X_ADCP], cs[CS_E_ADCP] = x_adcp, e_adcp  # here, not at the end: exp_stale
        a = 1.0 - e_adcp
        vn += a * (vw_n - vn)
        ve += a * (vw_e - ve)
        vd += a * (vw_d - vd)
        spsi, cpsi = sincos_poly(psi)
        uc, vc, wc = water_in_body_trig(cphi, sphi, cth, sth, cpsi, spsi, vn, ve, vd,
                                        c_full > 0.5)
    ur, vr, wr = u - uc, v - vc, w - wc
    umin2 = u_min * u_min
    uh2 = ur * ur + vr * vr  # horizontal relative speed squared (reused by u_h and U_r)
    q_h = q_fin * max(uh2, umin2)
    q_v = q_fin * max(ur * ur + wr * wr, umin2)
    theta_dot, psi_dot = euler_rates_trig(cphi, sphi, cth, q, r)

    # ---- yaw channel: heading reference psi_d integrated from the rate reference ----
    if heading_mode:
        r_d = clip(ref_psi_dot + wrap_angle(ref_psi - psi_d) * itpsi, -r_max, r_max)
    else:
        r_d = clip(ref_psi_dot, -r_max, r_max)
    e_psi, psi_d = integrate_heading(psi_d, psi, r_d, e_psi_max, dt)
    u_yaw = s_surface(z1y, z2y, e_psi * iesy, (r_d - psi_dot) * iedsy)
    if ff > 0.5:
        u_h = math.sqrt(max(uh2, umin2))
        n_need = (n_r + n_ru * u_h) * r_d + n_rr * r_d * abs(r_d)
        u_yaw += n_need * irud / q_h
    rudder = d_max * clip(u_yaw, -1.0, 1.0)

    # ---- pitch channel (depth outer loop in depth mode) ----
    if depth_mode:
        iu_r = 1.0 / math.sqrt(max(uh2 + wr * wr, umin2))  # 1 / U_r
        e_z = ref_z - z
        s_gamma = ref_z_dot * iu_r + e_z / math.sqrt(e_z * e_z + la * la)
        # depth rate the current adds: z row of J_1(Theta) nu_c (Fossen 2021 Eq. 2.18)
        zdot_c = depth_rate_trig(cphi, sphi, cth, sth, uc, vc, wc)
        s_theta_d = -clip(s_gamma - zdot_c * iu_r, -s_max, s_max)  # sin(theta_d), exactly
        theta_d = math.asin(s_theta_d)
    else:
        theta_d = clip(ref_theta, -th_max, th_max)
        if same_float(theta_d, th_key):
            s_theta_d = th_sin
        else:
            s_theta_d = sincos_poly(theta_d)[0]
            cs[CS_TH_KEY], cs[CS_TH_SIN] = theta_d, s_theta_d  # here: see base.exp_stale
    theta_dot_d = (theta_d - th_x) * itf
    u_pitch = s_surface(z1p, z2p, (theta_d - theta) * iesp, (theta_dot_d - theta_dot) * iedsp)
    if ff > 0.5:
        u_pitch += bg * s_theta_d * istern / q_v
    # positive stern plane gives a nose-down moment: a nose-up demand is a negative deflection
    stern = -d_max * clip(u_pitch, -1.0, 1.0)
    # exact discretisation of x_dot = (theta_d - x) / tf (stable for any dt)
    x = -dt * itf
    if exp_stale(x, x_tf, e_tf):
        x_tf, e_tf = x, math.exp(x)
        cs[CS_X_TF], cs[CS_E_TF] = x_tf, e_tf  # here, not at the end: see exp_stale
    th_x += (theta_d - th_x) * (1.0 - e_tf)

    # ---- propeller: rpm reference through a rate limit ----
    n_c = propeller_command(n_c, ref_n, n_max, n_rate, dt)

    # ---- write: state and commands ----
    cs[CS_INIT], cs[CS_PSI_D], cs[CS_TH_X], cs[CS_N] = init, psi_d, th_x, n_c
    cs[CS_VN], cs[CS_VE], cs[CS_VD] = vn, ve, vd
    uc_out[0], uc_out[1], uc_out[2] = rudder, stern, n_c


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
