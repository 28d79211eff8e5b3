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
    N_REF,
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
    "s_surface_lanes",
    "LANES",
    "N_LX",
    "N_LANE_ROW",
    "lanes_scratch",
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
# * the environment kernels run the law over lanes of LANES vehicles (s_surface_lanes), which
#   LLVM vectorises (8 float64 lanes on AVX-512): ~0.3x a sub-step, the same bits
#   (docs/performance-log.md, 2026-12-25).
@njit(cache=True, inline="always")
def _gains(cp):  # type: ignore[no-untyped-def]
    """The packed gains as a tuple, in ``CP_*`` order: read once, before the vehicles' loop of
    :func:`_law_core` (every lane shares them)."""
    return (cp[CP_Z1Y], cp[CP_Z2Y], cp[CP_IESY], cp[CP_IEDSY], cp[CP_Z1P], cp[CP_Z2P],
            cp[CP_IESP], cp[CP_IEDSP], cp[CP_RMAX], cp[CP_ITPSI], cp[CP_EPSIMAX], cp[CP_ITF],
            cp[CP_LA], cp[CP_THMAX], cp[CP_FF], cp[CP_DU], cp[CP_DMAX], cp[CP_NMAX],
            cp[CP_NRATE], cp[CP_QFIN], cp[CP_IRUD], cp[CP_ISTERN], cp[CP_BG], cp[CP_NR],
            cp[CP_NRR], cp[CP_UMIN], cp[CP_CFULL], cp[CP_ITADCP], cp[CP_NRU], cp[CP_STHMAX])


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def _law_core(g, cs, c0, eta, e0, nu, n0, ua, a0, ref, r0, vw_meas, w0, out, o0, st, n,  # type: ignore[no-untyped-def]
              lanes, dt):
    """The S-surface control step of ``n`` vehicles (gains ``g = _gains(cp)``), on arrays
    addressed as ``A[A0 + i + k * st]`` (element k of logical array A for vehicle i):
    :func:`s_surface_law` (n = 1, every base 0, stride 1) and :func:`_lanes_body` (structure of
    arrays, stride :data:`LANES`) inline this one body, so both compile the same arithmetic.

    ``lanes`` (a constant) shapes the loop for vectorisation, with the scalar law's bits for
    every lane not in depth mode and with |psi|, |psi_ref| below ~1e15: the filter constants'
    exp is computed once before the loop (every lane has the same argument), the angle wraps
    take :func:`~auvlab.control.base.mod_two_pi` instead of the fmod call, and the depth branch
    skips its asin (:func:`s_surface_lanes` runs such lanes through the scalar law).
    """
    # ---- read: gains, inputs and state into locals, before any branch ----
    (z1y, z2y, iesy, iedsy, z1p, z2p, iesp, iedsp, r_max, itpsi, e_psi_max, itf, la, th_max, ff,
     du, d_max, n_max, n_rate, q_fin, irud, istern, bg, n_r, n_rr, u_min, c_full, itadcp, n_ru,
     s_max) = g
    exp_adcp = math.exp(-dt * itadcp) if lanes else 0.0
    exp_tf = math.exp(-dt * itf) if lanes else 0.0
    i = 0
    while i < n:
        ei, ni, ri = e0 + i, n0 + i, r0 + i
        z, phi, theta, psi = eta[ei + 2 * st], eta[ei + 3 * st], eta[ei + 4 * st], eta[ei + 5 * st]
        u, v, w, q, r = nu[ni], nu[ni + st], nu[ni + 2 * st], nu[ni + 4 * st], nu[ni + 5 * st]
        n_actual = ua[a0 + i + 2 * st]
        ref_theta, ref_psi_dot = ref[ri + REF_THETA * st], ref[ri + REF_PSI_DOT * st]
        ref_n, ref_z, ref_psi = ref[ri + REF_N * st], ref[ri + REF_Z * st], ref[ri + REF_PSI * st]
        ref_z_dot = ref[ri + REF_Z_DOT * st]
        depth_mode = ref[ri + REF_DEPTH_MODE * st] > 0.5
        heading_mode = ref[ri + REF_HEADING_MODE * st] > 0.5
        vw_n, vw_e, vw_d = vw_meas[w0 + i], vw_meas[w0 + i + st], vw_meas[w0 + i + 2 * st]
        init, psi_d = cs[c0 + i + CS_INIT * st], cs[c0 + i + CS_PSI_D * st]
        th_x, n_c = cs[c0 + i + CS_TH_X * st], cs[c0 + i + CS_N * st]
        vn, ve, vd = cs[c0 + i + CS_VN * st], cs[c0 + i + CS_VE * st], cs[c0 + i + CS_VD * st]
        x_adcp, e_adcp = cs[c0 + i + CS_X_ADCP * st], cs[c0 + i + CS_E_ADCP * st]
        x_tf, e_tf = cs[c0 + i + CS_X_TF * st], cs[c0 + i + CS_E_TF * st]
        th_key, th_sin = cs[c0 + i + CS_TH_KEY * st], cs[c0 + i + CS_TH_SIN * st]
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
                x_adcp, e_adcp = x, exp_adcp if lanes else math.exp(x)
                # here, not at the end: exp_stale
                cs[c0 + i + CS_X_ADCP * st], cs[c0 + i + CS_E_ADCP * st] = x_adcp, e_adcp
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
            r_d = clip(ref_psi_dot + wrap_angle(ref_psi - psi_d, lanes) * itpsi, -r_max, r_max)
        else:
            r_d = clip(ref_psi_dot, -r_max, r_max)
        e_psi, psi_d = integrate_heading(psi_d, psi, r_d, e_psi_max, dt, lanes)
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
            # (lanes: these lanes' results are replaced, so no asin; the branch's arithmetic
            # stays, since dropping it changed how LLVM contracts the shared products)
            theta_d = s_theta_d if lanes else math.asin(s_theta_d)
        else:
            theta_d = clip(ref_theta, -th_max, th_max)
            if same_float(theta_d, th_key):
                s_theta_d = th_sin
            else:
                s_theta_d = sincos_poly(theta_d)[0]
                # here: see base.exp_stale
                cs[c0 + i + CS_TH_KEY * st], cs[c0 + i + CS_TH_SIN * st] = theta_d, s_theta_d
        theta_dot_d = (theta_d - th_x) * itf
        u_pitch = s_surface(z1p, z2p, (theta_d - theta) * iesp, (theta_dot_d - theta_dot) * iedsp)
        if ff > 0.5:
            u_pitch += bg * s_theta_d * istern / q_v
        # positive stern plane gives a nose-down moment: a nose-up demand is a negative deflection
        stern = -d_max * clip(u_pitch, -1.0, 1.0)
        # exact discretisation of x_dot = (theta_d - x) / tf (stable for any dt)
        x = -dt * itf
        if exp_stale(x, x_tf, e_tf):
            x_tf, e_tf = x, exp_tf if lanes else math.exp(x)
            cs[c0 + i + CS_X_TF * st], cs[c0 + i + CS_E_TF * st] = x_tf, e_tf  # here: see exp_stale
        th_x += (theta_d - th_x) * (1.0 - e_tf)

        # ---- propeller: rpm reference through a rate limit ----
        n_c = propeller_command(n_c, ref_n, n_max, n_rate, dt)

        # ---- write: state and commands ----
        cs[c0 + i + CS_INIT * st], cs[c0 + i + CS_PSI_D * st] = init, psi_d
        cs[c0 + i + CS_TH_X * st], cs[c0 + i + CS_N * st] = th_x, n_c
        cs[c0 + i + CS_VN * st], cs[c0 + i + CS_VE * st], cs[c0 + i + CS_VD * st] = vn, ve, vd
        out[o0 + i], out[o0 + i + st], out[o0 + i + 2 * st] = rudder, stern, n_c
        i += 1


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
    _law_core(_gains(cp), cs, 0, eta, 0, nu, 0, ua, 0, ref, 0, vw_meas, 0, uc_out, 0, 1, 1, False,
              dt)


# ---- the same law over LANES vehicles at once (structure of arrays), for the env kernel ----
#: Vehicles per :func:`s_surface_lanes` call. A constant, so every row of the lane arrays lies
#: at a constant offset and LLVM vectorises the loop without runtime alias checks (with rows at
#: a run-time stride it gave up beyond five stored rows); 16 is two AVX-512 vectors.
LANES = 16
#: Rows of the lane input array ``X`` (each LANES long): the pose (6), the velocity over ground
#: (6), the actuators (3), the reference (N_REF) and the ADCP-measured water velocity (3).
LX_ETA, LX_NU, LX_UA, LX_REF = 0, 6, 12, 15
LX_VW = LX_REF + N_REF
N_LX = LX_VW + 3
# headings beyond this (or NaN) take the scalar law, where mod_two_pi's exactness is not shown
_LANES_PSI_MAX = 1e6
#: Length of a row of :func:`s_surface_lanes`' scratch: a lane's state, inputs and commands.
N_LANE_ROW = N_CS + N_LX + 3


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _lanes_body(cp, X, S, U, dt):  # type: ignore[no-untyped-def]
    # the core's lane loop, which LLVM vectorises (branches become selects and masked stores)
    _law_core(_gains(cp), S, 0, X, LX_ETA * LANES, X, LX_NU * LANES, X, LX_UA * LANES,
              X, LX_REF * LANES, X, LX_VW * LANES, U, 0, LANES, LANES, True, dt)


@njit(cache=True, error_model="numpy")
def s_surface_lanes(cp, X, S, U, dt, n, R):  # type: ignore[no-untyped-def]
    """:func:`s_surface_law` for ``n`` <= :data:`LANES` vehicles at once, bit for bit.

    Args:
        cp: packed gains. dt: control step [s].
        X: (N_LX * LANES,) inputs, row r of lane i at ``r * LANES + i`` (rows ``LX_*``).
        S: (N_CS * LANES,) state, mutated; U: (3 * LANES,) commands, written (same layout).
        n: lanes in use (the others are computed and ignored; keep them finite).
        R: (LANES, N_LANE_ROW) scratch (:func:`lanes_scratch`).

    The lanes loop is vectorised (8 lanes a vector on AVX-512). Its arithmetic is the scalar
    law's (one inline body, :func:`_law_core`), and its results equal the scalar law's bit for
    bit, except in depth mode: with that branch merged into the loop body LLVM contracts the
    depth loop's products into FMAs differently (1-ulp differences). So a lane in depth mode,
    or with a heading or heading reference beyond 1e6 rad or NaN, runs the compiled scalar law
    itself, on its pre-call state, and its results replace the loop's
    (tests/control/test_s_surface_lanes.py holds every output and state bit).
    """
    for i in range(n):
        if _scalar_lane(X, i):
            row = R[i]  # the lane as contiguous rows (the scalar law's argument types)
            for k in range(N_CS):
                row[k] = S[k * LANES + i]
            for k in range(N_LX):
                row[N_CS + k] = X[k * LANES + i]
            x = row[N_CS:]
            s_surface_law(cp, row[:N_CS], x[LX_ETA:LX_ETA + 6], x[LX_NU:LX_NU + 6],
                          x[LX_UA:LX_UA + 3], x[LX_REF:LX_REF + N_REF], x[LX_VW:LX_VW + 3], dt,
                          x[N_LX:])
    _lanes_body(cp, X, S, U, dt)
    for i in range(n):
        if _scalar_lane(X, i):
            for k in range(N_CS):
                S[k * LANES + i] = R[i, k]
            for k in range(3):
                U[k * LANES + i] = R[i, N_CS + N_LX + k]


@njit(cache=True, inline="always")
def _scalar_lane(X, i):  # type: ignore[no-untyped-def]
    """Whether lane i takes the scalar law (see :func:`s_surface_lanes`)."""
    psi, psi_ref = X[(LX_ETA + 5) * LANES + i], X[(LX_REF + REF_PSI) * LANES + i]
    return (X[(LX_REF + REF_DEPTH_MODE) * LANES + i] > 0.5
            or not (abs(psi) <= _LANES_PSI_MAX and abs(psi_ref) <= _LANES_PSI_MAX))


@njit(cache=True)
def lanes_scratch():  # type: ignore[no-untyped-def]
    """The scratch array :func:`s_surface_lanes` takes (one per thread)."""
    return np.empty((LANES, N_LANE_ROW))


class SSurface(LawController):
    """S-surface controller (paper Eq. (8)), batched; see the module docstring for the design.

    Args:
        config: an :class:`SSurfaceConfig`; or give its fields as keyword arguments.
        batch: initial number of vehicles.
    """

    name: ClassVar[str] = "s-surface"
    n_state: ClassVar[int] = N_CS
    law: ClassVar = staticmethod(s_surface_law)
    lanes: ClassVar = staticmethod(s_surface_lanes)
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
