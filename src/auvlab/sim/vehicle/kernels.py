"""Numba kernels of the REMUS 100: per-vehicle building blocks and a fused batched step.

The per-vehicle functions are meant to be called from *other* modules' ``@njit`` kernels, so that
one compiled call can run an RL step's sub-steps (water velocity -> control law -> vehicle):

* :func:`substep` - advance one vehicle by one sub-step, in place on its 1-D arrays;
* :func:`rates` - the right-hand side (``nu_dot``, actuator rates) from scalars;
* :func:`kinematics` - ``eta_dot = J(eta) nu`` from scalars;

and :func:`step_batch` / :func:`step_batch_serial` fuse ``n_sub`` sub-steps over a batch.

The model is the one of :mod:`auvlab.sim.vehicle.remus100` (Fossen 2021, Sec. 8.4.2; PVS
``remus100.py``, commit c717e07) written with the matrices' sparsity (the CG is on the body z-axis,
so ``M`` and ``M^-1`` split into the blocks {u, q}, {v, p}, {w}, {r}; the Coriolis terms are cross
products; PVS's zeroed added-mass Coriolis entries are left out) and with no allocation: all
intermediates are scalars. ``p`` is :meth:`~auvlab.sim.vehicle.params.Remus100Params.pack`'s array.

How it is compiled, for speed (a sub-step is the inner loop of every simulation; none of this
changes a bit of any result, ``tests/sim`` and the episodes before and after agree exactly):

* :func:`substep` and :func:`substep_trig` are inlined (numba ``inline="always"``) into the
  callers' sub-step loops: a call passes each array as seven words, and numba counted references
  on the state arrays inside it, two lock-prefixed atomic operations per array and sub-step.
* inside, the arrays are read before the first branch and written once at the end, and the
  packed constants are read once into a tuple of floats (:func:`_constants`; a tuple has no
  reference count) that the rates and their helpers take instead of the array, so numba's
  reference-count pruning removes every count from the sub-step. Together: ~1.25x on the
  vehicle sub-step alone (``auvlab bench sim``, ``dynamics_serial``) and ~1.2x on the sub-step
  with waves (``auvlab bench ab --workload in-sea``), 2026-12-18.
* the RK4 update and its stages stay calls: inlined into a ``prange`` kernel (the env kernels)
  their tuple unpacking trips numba's parfor array analysis ("Dimension mismatch").
* ``error_model="numpy"``: a float division by zero gives inf instead of raising. Every divisor
  is a validated positive constant, a floored speed or cos(theta), which is 0 only at a pitch of
  exactly +-90 deg, where the pose then turns non-finite (and an environment ends the episode)
  instead of the kernel raising; the checks' raise paths also kept reference counts alive.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from auvlab.sim.vehicle.params import PACKED_INDEX as _I

__all__ = ["rates", "kinematics", "surface_fraction", "attitude_trig", "body_to_ned_trig",
           "substep", "substep_trig", "step_batch", "step_batch_serial", "EULER", "RK4"]

#: ``method`` codes of :func:`substep` and :func:`step_batch`.
EULER = 0
RK4 = 1

# Packed-array positions as compile-time constants (numba freezes module-level ints).
_M, _MZG, _IXO, _IYO, _IZO = _I["m"], _I["m_zg"], _I["I_x_o"], _I["I_y_o"], _I["I_z_o"]
_A11, _A22, _A33, _A44, _A55, _A66 = (_I["A_11"], _I["A_22"], _I["A_33"], _I["A_44"],
                                      _I["A_55"], _I["A_66"])
_MI00, _MI04, _MI40, _MI44 = _I["Minv_00"], _I["Minv_04"], _I["Minv_40"], _I["Minv_44"]
_MI11, _MI13, _MI31, _MI33 = _I["Minv_11"], _I["Minv_13"], _I["Minv_31"], _I["Minv_33"]
_MI22, _MI55 = _I["Minv_22"], _I["Minv_55"]
_DSU, _DSW, _DHE, _DRO, _DPI, _DYA = (_I["D_surge"], _I["D_sway"], _I["D_heave"], _I["D_roll"],
                                      _I["D_pitch"], _I["D_yaw"])
_DDEC = _I["damp_decay"]
_KLD, _CD0, _CLA, _KIND = _I["K_ld"], _I["CD_0"], _I["CL_alpha"], _I["K_induced"]
_KCF, _XCF0, _XCFN = _I["K_cf"], _I["x_cf0"], _I["x_cfN"]
_NCF, _CFS1, _CFS2, _CFS3, _DXCF = _I["n_cf"], _I["cf_s1"], _I["cf_s2"], _I["cf_s3"], _I["dx_cf"]
_W, _B, _ZG, _ZB = _I["W"], _I["B"], _I["z_g"], _I["z_b"]
_KR, _KS, _XR, _XS = _I["K_r"], _I["K_s"], _I["x_r"], _I["x_s"]
_KT0, _KT1, _KQ0, _KQ1 = _I["K_T0"], _I["K_T1"], _I["K_Q0"], _I["K_Q1"]
_WAKE, _TPROP, _TQS = _I["wake_factor"], _I["t_prop"], _I["torque_scale"]
_DMR, _DMS, _NMAX, _TDEL, _TN = (_I["delta_max_r"], _I["delta_max_s"], _I["n_max"],
                                 _I["T_delta"], _I["T_n"])
_FRATE, _NRATE, _SATC = _I["fin_rate_max"], _I["rpm_rate_max"], _I["saturate_command"]
_CFULL, _SURF, _RAD = _I["current_full"], _I["surface"], _I["hull_radius"]


@njit(cache=True, inline="always", error_model="numpy")
def _clip(x: float, lim: float) -> float:
    # PVS: if abs(x) >= lim: x = sign(x) * lim  (same value as a clip to [-lim, lim])
    if x >= lim:
        return lim
    if x <= -lim:
        return -lim
    return x


@njit(cache=True, error_model="numpy")
def surface_fraction(p: np.ndarray, z: float) -> float:
    """Submerged fraction of the hull cross-section at CO depth ``z`` [m] (1 when off or deep).

    Exact area fraction of a circle of radius ``r`` cut by the surface ``z = 0``:
    ``f = (acos(c) - c sqrt(1 - c^2)) / pi`` with ``c = clip(-z / r, -1, 1)``; ``f(0) = 1/2``.
    """
    return _surface_fraction(p[_SURF], p[_RAD], z)


# The sub-step's helpers take scalars, not the packed array: an array passed into an inlined
# helper that reads it under a branch keeps numba's reference count on it alive across the
# sub-step, and blocks the pruning of the state arrays' counts with it (module docstring).
@njit(cache=True, inline="always", error_model="numpy")
def _surface_fraction(surface: float, r: float, z: float) -> float:
    if surface == 0.0:
        return 1.0
    if z >= r:
        return 1.0
    if z <= -r:
        return 0.0
    c = -z / r
    return (math.acos(c) - c * math.sqrt(1.0 - c * c)) / math.pi


@njit(cache=True, inline="always", error_model="numpy")
def _crossflow(x0: float, xn: float, n: float, c1: float, c2: float, c3: float, dx: float,
               k_cf: float, vr: float, r: float) -> tuple[float, float]:
    # Strip-theory cross-flow drag (Fossen 2021, Eq. 6.114; PVS crossFlowDrag, n+1 strips):
    # strips x0, x0 + dx, ..., n of them; c_k = sum_i x_i^k (the packed K_cf, x_cf0, x_cfN,
    # n_cf, cf_s1..3, dx_cf)
    s0 = vr + x0 * r
    s1 = vr + xn * r
    if s0 * s1 >= 0.0:
        # no sign change along the hull: sum_i x_i^k (vr + x_i r)^2 in closed form
        sg = 1.0 if s0 + s1 > 0.0 else (-1.0 if s0 + s1 < 0.0 else 0.0)
        vv, vrr, rr = vr * vr, 2.0 * vr * r, r * r
        sy = sg * (n * vv + c1 * vrr + c2 * rr)
        sn = sg * (c1 * vv + c2 * vrr + c3 * rr)
    else:
        sy = 0.0
        sn = 0.0
        x = x0
        for _ in range(int(n)):
            s = vr + x * r
            ucf = abs(s) * s
            sy += ucf
            sn += x * ucf
            x += dx
    return -k_cf * sy, -k_cf * sn


@njit(cache=True, error_model="numpy")
def rates(p: np.ndarray, z: float, phi: float, theta: float, psi: float,
          u: float, v: float, w: float, pr: float, q: float, r: float,
          d_r: float, d_s: float, n: float, c_r: float, c_s: float, c_n: float,
          vn: float, ve: float, vd: float) -> tuple[float, float, float, float, float, float,
                                                    float, float, float, float, float, float]:
    """Right-hand side of the REMUS 100 model for one vehicle.

    Fossen (2021) Eq. 8.4 in relative velocity, ``M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r +
    g(eta) = tau``, with ``nu_dot = nu_c_dot + nu_r_dot``; actuators are first order with
    saturation (PVS ``remus100.dynamics``).

    Args:
        p: packed constants.
        z, phi, theta, psi: depth [m] and Euler angles [rad] (``eta[2:6]``).
        u, v, w, pr, q, r: body velocities ``nu`` [m/s, rad/s].
        d_r, d_s, n: actual rudder [rad], stern plane [rad], propeller [rpm] (before saturation).
        c_r, c_s, c_n: commanded rudder, stern plane [rad], propeller [rpm].
        vn, ve, vd: water velocity in NED [m/s].

    Returns:
        ``(u_dot, v_dot, w_dot, p_dot, q_dot, r_dot, d_r_dot, d_s_dot, n_dot, d_r_sat, d_s_sat,
        n_sat)``: accelerations [m/s^2, rad/s^2], actuator rates [rad/s, rpm/s] and the
        saturated actual actuator values that the forces used (the base of the integration step).
    """
    return _rates_t(_constants(p), z, math.cos(phi), math.sin(phi), math.cos(theta),
                    math.sin(theta), math.cos(psi), math.sin(psi), u, v, w, pr, q, r, d_r, d_s, n,
                    c_r, c_s, c_n, vn, ve, vd)


# The packed constants the rates read, in the order of _constants' tuple (see the module docstring
# for why a tuple; tests/sim/test_remus100.py holds the two equal).
_CONSTANTS = (_A22, _A33, _A44, _A55, _A66, _B, _CD0, _CFS1, _CFS2, _CFS3, _CFULL, _CLA, _DDEC,
              _DHE, _DMR, _DMS, _DPI, _DRO, _DSU, _DSW, _DXCF, _DYA, _FRATE, _IXO, _IYO, _IZO,
              _KCF, _KIND, _KLD, _KQ0, _KQ1, _KR, _KS, _KT0, _KT1, _M, _MI00, _MI04, _MI11, _MI13,
              _MI22, _MI31, _MI33, _MI40, _MI44, _MI55, _MZG, _NCF, _NMAX, _NRATE, _RAD, _SATC,
              _SURF, _TDEL, _TN, _TPROP, _TQS, _W, _WAKE, _XCF0, _XCFN, _XR, _XS, _ZB, _ZG)


@njit(cache=True, inline="always", error_model="numpy")
def _constants(p: np.ndarray) -> tuple:
    """The packed constants that :func:`_rates_t` reads, in the order of ``_CONSTANTS``."""
    return (p[_A22], p[_A33], p[_A44], p[_A55], p[_A66], p[_B], p[_CD0], p[_CFS1], p[_CFS2],
            p[_CFS3], p[_CFULL], p[_CLA], p[_DDEC], p[_DHE], p[_DMR], p[_DMS], p[_DPI], p[_DRO],
            p[_DSU], p[_DSW], p[_DXCF], p[_DYA], p[_FRATE], p[_IXO], p[_IYO], p[_IZO], p[_KCF],
            p[_KIND], p[_KLD], p[_KQ0], p[_KQ1], p[_KR], p[_KS], p[_KT0], p[_KT1], p[_M], p[_MI00],
            p[_MI04], p[_MI11], p[_MI13], p[_MI22], p[_MI31], p[_MI33], p[_MI40], p[_MI44],
            p[_MI55], p[_MZG], p[_NCF], p[_NMAX], p[_NRATE], p[_RAD], p[_SATC], p[_SURF], p[_TDEL],
            p[_TN], p[_TPROP], p[_TQS], p[_W], p[_WAKE], p[_XCF0], p[_XCFN], p[_XR], p[_XS],
            p[_ZB], p[_ZG])


@njit(cache=True, inline="always", error_model="numpy")
def _rates_t(pc: tuple, z: float, cphi: float, sphi: float, cth: float, sth: float,
             cpsi: float, spsi: float, u: float, v: float, w: float, pr: float, q: float,
             r: float, d_r: float, d_s: float, n: float, c_r: float, c_s: float, c_n: float,
             vn: float, ve: float, vd: float) -> tuple[float, float, float, float, float, float,
                                                       float, float, float, float, float, float]:
    # rates() with the attitude given by its sines and cosines (shared with the kinematics) and
    # the packed constants as the tuple of :func:`_constants`
    (c_a22, c_a33, c_a44, c_a55, c_a66, c_b, c_cd0, c_cfs1, c_cfs2, c_cfs3, c_cfull, c_cla, c_ddec,
     c_dhe, c_dmr, c_dms, c_dpi, c_dro, c_dsu, c_dsw, c_dxcf, c_dya, c_frate, c_ixo, c_iyo, c_izo,
     c_kcf, c_kind, c_kld, c_kq0, c_kq1, c_kr, c_ks, c_kt0, c_kt1, c_m, c_mi00, c_mi04, c_mi11,
     c_mi13, c_mi22, c_mi31, c_mi33, c_mi40, c_mi44, c_mi55, c_mzg, c_ncf, c_nmax, c_nrate, c_rad,
     c_satc, c_surf, c_tdel, c_tn, c_tprop, c_tqs, c_w, c_wake, c_xcf0, c_xcfn, c_xr, c_xs, c_zb,
     c_zg) = pc
    f = _surface_fraction(c_surf, c_rad, z)
    # water velocity in the body frame and its derivative for a frame rotating with omega
    if c_cfull != 0.0:
        # nu_c = R(Theta)^T v_water (Fossen 2021, Eq. 2.18), scaled by the submerged fraction
        uc = f * (cpsi * cth * vn + spsi * cth * ve - sth * vd)
        vc = f * ((-spsi * cphi + cpsi * sth * sphi) * vn + (cpsi * cphi + sphi * sth * spsi) * ve
                  + cth * sphi * vd)
        wc = f * ((spsi * sphi + cpsi * cphi * sth) * vn + (-cpsi * sphi + sth * spsi * cphi) * ve
                  + cth * cphi * vd)
        dnu_u = vc * r - wc * q
        dnu_v = wc * pr - uc * r
        dnu_w = uc * q - vc * pr
    else:
        # PVS: the horizontal current rotated by yaw only, Dnu_c = [r v_c, -r u_c, 0]
        uc = f * (cpsi * vn + spsi * ve)
        vc = f * (-spsi * vn + cpsi * ve)
        wc = 0.0
        dnu_u = r * vc
        dnu_v = -r * uc
        dnu_w = 0.0
    ur, vr, wr = u - uc, v - vc, w - wc
    U = math.sqrt(u * u + v * v + w * w)
    ur2 = ur * ur
    Ur2 = ur2 + vr * vr + wr * wr
    Ur = math.sqrt(Ur2)

    # actuator amplitude saturation (the actual values; the command only when configured)
    dr = _clip(d_r, c_dmr)
    ds = _clip(d_s, c_dms)
    nn = _clip(n, c_nmax)
    if c_satc != 0.0:
        c_r = _clip(c_r, c_dmr)
        c_s = _clip(c_s, c_dms)
        c_n = _clip(c_n, c_nmax)

    # propeller thrust and roll moment, linear KT(Ja), KQ(Ja) (Allen et al. 2000; PVS)
    n_rps = nn / 60.0
    an = abs(n_rps)
    if n_rps > 0.0:
        va = c_wake * U
        X_prop = c_kt0 * an * n_rps + c_kt1 * va * an
        K_prop = c_kq0 * an * n_rps + c_kq1 * va * an
    else:
        X_prop = c_kt0 * an * n_rps
        K_prop = c_kq0 * an * n_rps

    # fin lift and drag
    Y_r = -c_kr * (ur2 + vr * vr) * dr
    Z_s = -c_ks * (ur2 + wr * wr) * ds
    tau_u = (1.0 - c_tprop) * X_prop + Y_r * dr + Z_s * ds
    tau_p = K_prop * c_tqs
    tau_q = -c_xs * Z_s
    tau_r = c_xr * Y_r

    # hull lift and drag in the flow frame, rotated by the angle of attack (Beard & McLain; PVS)
    alpha = math.atan2(wr, ur)
    CL = c_cla * alpha
    CD = c_cd0 + CL * CL * c_kind
    kU = c_kld * Ur2
    F_drag = kU * CD
    F_lift = kU * CL
    uxz = math.sqrt(ur2 + wr * wr)
    if uxz > 0.0:
        ca, sa = ur / uxz, wr / uxz
    else:
        ca, sa = 1.0, 0.0
    X_ld = -ca * F_drag + sa * F_lift
    Z_ld = -sa * F_drag - ca * F_lift

    Y_cf, N_cf = _crossflow(c_xcf0, c_xcfn, c_ncf, c_cfs1, c_cfs2, c_cfs3,
                            c_dxcf, c_kcf, vr, r)

    # linear damping, surge and sway fading with the relative speed
    ed = math.exp(-c_ddec * Ur)

    # Coriolis, rigid body C_RB(nu_r) nu_r = [w x a; nu1 x a + w x b] with a, b = M_RB nu_r
    m, mzg = c_m, c_mzg
    a0 = m * ur + mzg * q
    a1 = m * vr - mzg * pr
    a2 = m * wr
    b0 = -mzg * vr + c_ixo * pr
    b1 = mzg * ur + c_iyo * q
    b2 = c_izo * r
    crb0 = q * a2 - r * a1
    crb1 = r * a0 - pr * a2
    crb2 = pr * a1 - q * a0
    crb3 = vr * a2 - wr * a1 + q * b2 - r * b1
    crb4 = wr * a0 - ur * a2 + r * b0 - pr * b2
    crb5 = ur * a1 - vr * a0 + pr * b1 - q * b0
    # added mass C_A(nu_r) nu_r with PVS's zeroed entries (CA[0,4], CA[0,5], CA[1,5], CA[2,4]
    # and their transposes: Munk moment and pitch quadratic terms removed)
    aa1, aa2 = c_a22 * vr, c_a33 * wr
    ba0, ba1, ba2 = c_a44 * pr, c_a55 * q, c_a66 * r
    ca1 = -aa2 * pr
    ca2 = aa1 * pr
    ca3 = aa2 * vr - aa1 * wr + ba2 * q - ba1 * r
    ca4 = -ba2 * pr + ba0 * r
    ca5 = ba1 * pr - ba0 * q

    # restoring forces with the buoyancy of the submerged fraction (Fossen 2021, Eq. 4.6)
    Wt = c_w
    Bf = f * c_b
    wb = Wt - Bf
    mz = c_zg * Wt - c_zb * Bf
    g0 = wb * sth
    g1 = -wb * cth * sphi
    g2 = -wb * cth * cphi
    g3 = mz * cth * sphi
    g4 = mz * sth

    t0 = f * (tau_u + X_ld - c_dsu * ed * ur) - crb0 - g0
    t1 = f * (Y_r + Y_cf - c_dsw * ed * vr) - crb1 - ca1 - g1
    t2 = f * (Z_s + Z_ld - c_dhe * wr) - crb2 - ca2 - g2
    t3 = f * (tau_p - c_dro * pr) - crb3 - ca3 - g3
    t4 = f * (tau_q - c_dpi * q) - crb4 - ca4 - g4
    t5 = f * (tau_r + N_cf - c_dya * r) - crb5 - ca5

    u_dot = dnu_u + c_mi00 * t0 + c_mi04 * t4
    v_dot = dnu_v + c_mi11 * t1 + c_mi13 * t3
    w_dot = dnu_w + c_mi22 * t2
    p_dot = c_mi31 * t1 + c_mi33 * t3
    q_dot = c_mi40 * t0 + c_mi44 * t4
    r_dot = c_mi55 * t5

    fr, nr_ = c_frate, c_nrate
    dr_dot = _clip((c_r - dr) / c_tdel, fr)
    ds_dot = _clip((c_s - ds) / c_tdel, fr)
    n_dot = _clip((c_n - nn) / c_tn, nr_)
    return (u_dot, v_dot, w_dot, p_dot, q_dot, r_dot, dr_dot, ds_dot, n_dot, dr, ds, nn)


@njit(cache=True, error_model="numpy")
def kinematics(phi: float, theta: float, psi: float, u: float, v: float, w: float,
               pr: float, q: float, r: float) -> tuple[float, float, float, float, float, float]:
    """``eta_dot = J(eta) nu`` for one vehicle (Fossen 2021, Eq. 2.40).

    Returns:
        ``(N_dot, E_dot, D_dot, phi_dot, theta_dot, psi_dot)`` [m/s, rad/s].
    """
    return _kin_t(math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                  math.cos(psi), math.sin(psi), u, v, w, pr, q, r)


@njit(cache=True, inline="always", error_model="numpy")
def body_to_ned_trig(cphi: float, sphi: float, cth: float, sth: float, cpsi: float,
                     spsi: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """R(Theta) (x, y, z): a body-frame vector in NED, R = Rz(psi) Ry(theta) Rx(phi) = J_1
    (Fossen 2021 Eq. 2.18), from cos/sin of (phi, theta, psi). One operation order for the
    kinematics, the sonar's beams and the flow's knots."""
    return (cpsi * cth * x + (-spsi * cphi + cpsi * sth * sphi) * y
            + (spsi * sphi + cpsi * cphi * sth) * z,
            spsi * cth * x + (cpsi * cphi + sphi * sth * spsi) * y
            + (-cpsi * sphi + sth * spsi * cphi) * z,
            -sth * x + cth * sphi * y + cth * cphi * z)


@njit(cache=True, inline="always", error_model="numpy")
def _kin_t(cphi: float, sphi: float, cth: float, sth: float, cpsi: float, spsi: float,
           u: float, v: float, w: float, pr: float, q: float, r: float
           ) -> tuple[float, float, float, float, float, float]:
    xd, yd, zd = body_to_ned_trig(cphi, sphi, cth, sth, cpsi, spsi, u, v, w)
    qr = sphi * q + cphi * r
    phid = pr + sth / cth * qr
    thd = cphi * q - sphi * r
    psid = qr / cth
    return xd, yd, zd, phid, thd, psid


@njit(cache=True, inline="always", error_model="numpy")
def substep(p: np.ndarray, eta: np.ndarray, nu: np.ndarray, ua: np.ndarray, uc: np.ndarray,
            vw: np.ndarray, dt: float, method: int) -> None:
    """Advance ONE vehicle by one sub-step, in place.

    Args:
        p: packed constants (:meth:`Remus100Params.pack`).
        eta: (6,) NED position [m] and Euler angles [rad]; overwritten.
        nu: (6,) body velocities [m/s, rad/s]; overwritten.
        ua: (3,) actual [rudder rad, stern rad, rpm]; overwritten.
        uc: (3,) commanded [rudder rad, stern rad, rpm].
        vw: (3,) water velocity in NED [m/s].
        dt: sub-step [s].
        method: :data:`EULER` (0, PVS's order: Euler on nu and the actuators, then eta with the
            new nu) or :data:`RK4` (1, classical Runge-Kutta on the full state).
    """
    # one sin/cos per angle and stage, shared by the dynamics and the kinematics
    c1, s1, c2, s2, c3, s3 = attitude_trig(eta)
    substep_trig(p, eta, nu, ua, uc, vw, dt, method, c1, s1, c2, s2, c3, s3)


@njit(cache=True, inline="always", error_model="numpy")
def attitude_trig(eta: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """libm (cos phi, sin phi, cos theta, sin theta, cos psi, sin psi) of a pose ``eta`` (6,),
    in the order :func:`substep_trig` takes them."""
    return (math.cos(eta[3]), math.sin(eta[3]), math.cos(eta[4]), math.sin(eta[4]),
            math.cos(eta[5]), math.sin(eta[5]))


@njit(cache=True, inline="always", error_model="numpy")
def substep_trig(p: np.ndarray, eta: np.ndarray, nu: np.ndarray, ua: np.ndarray,
                 uc: np.ndarray, vw: np.ndarray, dt: float, method: int, c1: float, s1: float,
                 c2: float, s2: float, c3: float, s3: float) -> None:
    """:func:`substep` for a caller that has the attitude's cos and sin already: same bits.

    Args:
        p, eta, nu, ua, uc, vw, dt, method: as :func:`substep`.
        c1, s1, c2, s2, c3, s3: :func:`attitude_trig` of ``eta`` (libm cos and sin of phi,
            theta, psi [rad]); anything else gives a different sub-step.
    """
    # read - compute - write: every array is read before the first branch and written once at
    # the end, so numba prunes its reference counts on the arrays (when a branch wrote them, each
    # sub-step paid three lock-prefixed increments and decrements)
    x0, y0, z0, ph0, th0, ps0 = eta[0], eta[1], eta[2], eta[3], eta[4], eta[5]
    u0, v0, w0, p0, q0, r0 = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    d_r, d_s, n0 = ua[0], ua[1], ua[2]
    cr, cs, cn = uc[0], uc[1], uc[2]
    vn, ve, vd = vw[0], vw[1], vw[2]
    pc = _constants(p)
    k = _rates_t(pc, z0, c1, s1, c2, s2, c3, s3, u0, v0, w0, p0, q0, r0, d_r, d_s, n0,
                 cr, cs, cn, vn, ve, vd)
    if method == 0:
        out = _euler_update(dt, k, c1, s1, c2, s2, c3, s3, x0, y0, z0, ph0, th0, ps0,
                            u0, v0, w0, p0, q0, r0)
    else:
        out = _rk4_update(pc, dt, k, c1, s1, c2, s2, c3, s3, x0, y0, z0, ph0, th0, ps0,
                          u0, v0, w0, p0, q0, r0, cr, cs, cn, vn, ve, vd)
    eta[0], eta[1], eta[2], eta[3], eta[4], eta[5] = out[0], out[1], out[2], out[3], out[4], out[5]
    nu[0], nu[1], nu[2], nu[3], nu[4], nu[5] = out[6], out[7], out[8], out[9], out[10], out[11]
    ua[0], ua[1], ua[2] = out[12], out[13], out[14]


@njit(cache=True, inline="always", error_model="numpy")
def _euler_update(dt, k, c1, s1, c2, s2, c3, s3, x0, y0, z0, ph0, th0, ps0,  # type: ignore[no-untyped-def]
                  u0, v0, w0, p0, q0, r0):
    # PVS's order: Euler on nu and the actuators, then eta with the new nu
    u1 = u0 + dt * k[0]
    v1 = v0 + dt * k[1]
    w1 = w0 + dt * k[2]
    p1 = p0 + dt * k[3]
    q1 = q0 + dt * k[4]
    r1 = r0 + dt * k[5]
    e = _kin_t(c1, s1, c2, s2, c3, s3, u1, v1, w1, p1, q1, r1)
    return (x0 + dt * e[0], y0 + dt * e[1], z0 + dt * e[2], ph0 + dt * e[3], th0 + dt * e[4],
            ps0 + dt * e[5], u1, v1, w1, p1, q1, r1,
            k[9] + dt * k[6], k[10] + dt * k[7], k[11] + dt * k[8])


@njit(cache=True, error_model="numpy")
def _rk4_update(pc, dt, k, c1, s1, c2, s2, c3, s3, x0, y0, z0, ph0, th0, ps0,  # type: ignore[no-untyped-def]
                u0, v0, w0, p0, q0, r0, cr, cs, cn, vn, ve, vd):
    # RK4 on (eta, nu, u_actual); the actuator state starts from its saturated value
    a0, b0, g0 = k[9], k[10], k[11]
    e1 = _kin_t(c1, s1, c2, s2, c3, s3, u0, v0, w0, p0, q0, r0)
    h = 0.5 * dt
    k2, e2 = _stage(pc, h, k, e1, z0, ph0, th0, ps0, u0, v0, w0, p0, q0, r0, a0, b0, g0,
                    cr, cs, cn, vn, ve, vd)
    k3, e3 = _stage(pc, h, k2, e2, z0, ph0, th0, ps0, u0, v0, w0, p0, q0, r0, a0, b0, g0,
                    cr, cs, cn, vn, ve, vd)
    k4, e4 = _stage(pc, dt, k3, e3, z0, ph0, th0, ps0, u0, v0, w0, p0, q0, r0, a0, b0, g0,
                    cr, cs, cn, vn, ve, vd)
    s = dt / 6.0
    return (x0 + s * (e1[0] + 2.0 * e2[0] + 2.0 * e3[0] + e4[0]),
            y0 + s * (e1[1] + 2.0 * e2[1] + 2.0 * e3[1] + e4[1]),
            z0 + s * (e1[2] + 2.0 * e2[2] + 2.0 * e3[2] + e4[2]),
            ph0 + s * (e1[3] + 2.0 * e2[3] + 2.0 * e3[3] + e4[3]),
            th0 + s * (e1[4] + 2.0 * e2[4] + 2.0 * e3[4] + e4[4]),
            ps0 + s * (e1[5] + 2.0 * e2[5] + 2.0 * e3[5] + e4[5]),
            u0 + s * (k[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            v0 + s * (k[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            w0 + s * (k[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            p0 + s * (k[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            q0 + s * (k[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            r0 + s * (k[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            a0 + s * (k[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
            b0 + s * (k[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
            g0 + s * (k[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]))


@njit(cache=True, error_model="numpy")
def _stage(pc: tuple, h: float, k: tuple, e: tuple, z0: float, ph0: float, th0: float,
           ps0: float, u0: float, v0: float, w0: float, p0: float, q0: float, r0: float,
           a0: float, b0: float, g0: float, cr: float, cs: float, cn: float,
           vn: float, ve: float, vd: float) -> tuple[tuple, tuple]:
    # one RK4 stage at x0 + h * (e, k): its rates and kinematics share one set of sin/cos
    ph, th, ps = ph0 + h * e[3], th0 + h * e[4], ps0 + h * e[5]
    u, v, w = u0 + h * k[0], v0 + h * k[1], w0 + h * k[2]
    pr, q, r = p0 + h * k[3], q0 + h * k[4], r0 + h * k[5]
    c1, s1 = math.cos(ph), math.sin(ph)
    c2, s2 = math.cos(th), math.sin(th)
    c3, s3 = math.cos(ps), math.sin(ps)
    kn = _rates_t(pc, z0 + h * e[2], c1, s1, c2, s2, c3, s3, u, v, w, pr, q, r,
                  a0 + h * k[6], b0 + h * k[7], g0 + h * k[8], cr, cs, cn, vn, ve, vd)
    return kn, _kin_t(c1, s1, c2, s2, c3, s3, u, v, w, pr, q, r)


@njit(cache=True, error_model="numpy")
def _advance(p: np.ndarray, eta: np.ndarray, nu: np.ndarray, ua: np.ndarray, uc: np.ndarray,
             vw: np.ndarray, dt: float, n_sub: int, method: int, i: int) -> None:
    e, v, a = eta[i], nu[i], ua[i]
    c, w = uc[i], vw[i]
    for _ in range(n_sub):
        substep(p, e, v, a, c, w, dt, method)


@njit(cache=True, parallel=True, error_model="numpy")
def step_batch(p: np.ndarray, eta: np.ndarray, nu: np.ndarray, ua: np.ndarray, uc: np.ndarray,
               vw: np.ndarray, dt: float, n_sub: int, method: int
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance a batch by ``n_sub`` fused sub-steps (threads over the batch; inputs untouched).

    The command ``uc`` and the water velocity ``vw`` are held constant over the call.

    Args:
        p: packed constants.
        eta: (B, 6) [m, rad]. nu: (B, 6) [m/s, rad/s]. ua: (B, 3) [rad, rad, rpm].
        uc: (B, 3) commands [rad, rad, rpm]. vw: (B, 3) water velocity in NED [m/s].
        dt: sub-step [s]. n_sub: sub-steps per call. method: 0 Euler (PVS), 1 RK4.

    Returns:
        New ``(eta, nu, ua)`` arrays after ``n_sub * dt`` seconds.
    """
    eta_o, nu_o, ua_o = eta.copy(), nu.copy(), ua.copy()
    for i in prange(eta.shape[0]):
        _advance(p, eta_o, nu_o, ua_o, uc, vw, dt, n_sub, method, i)
    return eta_o, nu_o, ua_o


@njit(cache=True, error_model="numpy")
def step_batch_serial(p: np.ndarray, eta: np.ndarray, nu: np.ndarray, ua: np.ndarray,
                      uc: np.ndarray, vw: np.ndarray, dt: float, n_sub: int, method: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`step_batch` on one thread (faster for small batches, where threads only cost)."""
    eta_o, nu_o, ua_o = eta.copy(), nu.copy(), ua.copy()
    for i in range(eta.shape[0]):
        _advance(p, eta_o, nu_o, ua_o, uc, vw, dt, n_sub, method, i)
    return eta_o, nu_o, ua_o
