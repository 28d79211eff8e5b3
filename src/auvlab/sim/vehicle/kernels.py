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
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from auvlab.sim.vehicle.params import PACKED_INDEX as _I

__all__ = ["rates", "kinematics", "surface_fraction", "attitude_trig", "substep", "substep_trig",
           "step_batch", "step_batch_serial", "EULER", "RK4"]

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


@njit(cache=True, inline="always")
def _clip(x: float, lim: float) -> float:
    # PVS: if abs(x) >= lim: x = sign(x) * lim  (same value as a clip to [-lim, lim])
    if x >= lim:
        return lim
    if x <= -lim:
        return -lim
    return x


@njit(cache=True)
def surface_fraction(p: np.ndarray, z: float) -> float:
    """Submerged fraction of the hull cross-section at CO depth ``z`` [m] (1 when off or deep).

    Exact area fraction of a circle of radius ``r`` cut by the surface ``z = 0``:
    ``f = (acos(c) - c sqrt(1 - c^2)) / pi`` with ``c = clip(-z / r, -1, 1)``; ``f(0) = 1/2``.
    """
    if p[_SURF] == 0.0:
        return 1.0
    r = p[_RAD]
    if z >= r:
        return 1.0
    if z <= -r:
        return 0.0
    c = -z / r
    return (math.acos(c) - c * math.sqrt(1.0 - c * c)) / math.pi


@njit(cache=True, inline="always")
def _crossflow(p: np.ndarray, vr: float, r: float) -> tuple[float, float]:
    # Strip-theory cross-flow drag (Fossen 2021, Eq. 6.114; PVS crossFlowDrag, n+1 strips).
    s0 = vr + p[_XCF0] * r
    s1 = vr + p[_XCFN] * r
    if s0 * s1 >= 0.0:
        # no sign change along the hull: sum_i x_i^k (vr + x_i r)^2 in closed form
        sg = 1.0 if s0 + s1 > 0.0 else (-1.0 if s0 + s1 < 0.0 else 0.0)
        n, c1, c2, c3 = p[_NCF], p[_CFS1], p[_CFS2], p[_CFS3]
        vv, vrr, rr = vr * vr, 2.0 * vr * r, r * r
        sy = sg * (n * vv + c1 * vrr + c2 * rr)
        sn = sg * (c1 * vv + c2 * vrr + c3 * rr)
    else:
        sy = 0.0
        sn = 0.0
        x = p[_XCF0]
        dx = p[_DXCF]
        for _ in range(int(p[_NCF])):
            s = vr + x * r
            ucf = abs(s) * s
            sy += ucf
            sn += x * ucf
            x += dx
    return -p[_KCF] * sy, -p[_KCF] * sn


@njit(cache=True)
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
    return _rates_t(p, z, math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                    math.cos(psi), math.sin(psi), u, v, w, pr, q, r, d_r, d_s, n, c_r, c_s, c_n,
                    vn, ve, vd)


@njit(cache=True, inline="always")
def _rates_t(p: np.ndarray, z: float, cphi: float, sphi: float, cth: float, sth: float,
             cpsi: float, spsi: float, u: float, v: float, w: float, pr: float, q: float,
             r: float, d_r: float, d_s: float, n: float, c_r: float, c_s: float, c_n: float,
             vn: float, ve: float, vd: float) -> tuple[float, float, float, float, float, float,
                                                       float, float, float, float, float, float]:
    # rates() with the attitude given by its sines and cosines (shared with the kinematics)
    f = surface_fraction(p, z)
    # water velocity in the body frame and its derivative for a frame rotating with omega
    if p[_CFULL] != 0.0:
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
    dr = _clip(d_r, p[_DMR])
    ds = _clip(d_s, p[_DMS])
    nn = _clip(n, p[_NMAX])
    if p[_SATC] != 0.0:
        c_r = _clip(c_r, p[_DMR])
        c_s = _clip(c_s, p[_DMS])
        c_n = _clip(c_n, p[_NMAX])

    # propeller thrust and roll moment, linear KT(Ja), KQ(Ja) (Allen et al. 2000; PVS)
    n_rps = nn / 60.0
    an = abs(n_rps)
    if n_rps > 0.0:
        va = p[_WAKE] * U
        X_prop = p[_KT0] * an * n_rps + p[_KT1] * va * an
        K_prop = p[_KQ0] * an * n_rps + p[_KQ1] * va * an
    else:
        X_prop = p[_KT0] * an * n_rps
        K_prop = p[_KQ0] * an * n_rps

    # fin lift and drag
    Y_r = -p[_KR] * (ur2 + vr * vr) * dr
    Z_s = -p[_KS] * (ur2 + wr * wr) * ds
    tau_u = (1.0 - p[_TPROP]) * X_prop + Y_r * dr + Z_s * ds
    tau_p = K_prop * p[_TQS]
    tau_q = -p[_XS] * Z_s
    tau_r = p[_XR] * Y_r

    # hull lift and drag in the flow frame, rotated by the angle of attack (Beard & McLain; PVS)
    alpha = math.atan2(wr, ur)
    CL = p[_CLA] * alpha
    CD = p[_CD0] + CL * CL * p[_KIND]
    kU = p[_KLD] * Ur2
    F_drag = kU * CD
    F_lift = kU * CL
    uxz = math.sqrt(ur2 + wr * wr)
    if uxz > 0.0:
        ca, sa = ur / uxz, wr / uxz
    else:
        ca, sa = 1.0, 0.0
    X_ld = -ca * F_drag + sa * F_lift
    Z_ld = -sa * F_drag - ca * F_lift

    Y_cf, N_cf = _crossflow(p, vr, r)

    # linear damping, surge and sway fading with the relative speed
    ed = math.exp(-p[_DDEC] * Ur)

    # Coriolis, rigid body C_RB(nu_r) nu_r = [w x a; nu1 x a + w x b] with a, b = M_RB nu_r
    m, mzg = p[_M], p[_MZG]
    a0 = m * ur + mzg * q
    a1 = m * vr - mzg * pr
    a2 = m * wr
    b0 = -mzg * vr + p[_IXO] * pr
    b1 = mzg * ur + p[_IYO] * q
    b2 = p[_IZO] * r
    crb0 = q * a2 - r * a1
    crb1 = r * a0 - pr * a2
    crb2 = pr * a1 - q * a0
    crb3 = vr * a2 - wr * a1 + q * b2 - r * b1
    crb4 = wr * a0 - ur * a2 + r * b0 - pr * b2
    crb5 = ur * a1 - vr * a0 + pr * b1 - q * b0
    # added mass C_A(nu_r) nu_r with PVS's zeroed entries (CA[0,4], CA[0,5], CA[1,5], CA[2,4]
    # and their transposes: Munk moment and pitch quadratic terms removed)
    aa1, aa2 = p[_A22] * vr, p[_A33] * wr
    ba0, ba1, ba2 = p[_A44] * pr, p[_A55] * q, p[_A66] * r
    ca1 = -aa2 * pr
    ca2 = aa1 * pr
    ca3 = aa2 * vr - aa1 * wr + ba2 * q - ba1 * r
    ca4 = -ba2 * pr + ba0 * r
    ca5 = ba1 * pr - ba0 * q

    # restoring forces with the buoyancy of the submerged fraction (Fossen 2021, Eq. 4.6)
    Wt = p[_W]
    Bf = f * p[_B]
    wb = Wt - Bf
    mz = p[_ZG] * Wt - p[_ZB] * Bf
    g0 = wb * sth
    g1 = -wb * cth * sphi
    g2 = -wb * cth * cphi
    g3 = mz * cth * sphi
    g4 = mz * sth

    t0 = f * (tau_u + X_ld - p[_DSU] * ed * ur) - crb0 - g0
    t1 = f * (Y_r + Y_cf - p[_DSW] * ed * vr) - crb1 - ca1 - g1
    t2 = f * (Z_s + Z_ld - p[_DHE] * wr) - crb2 - ca2 - g2
    t3 = f * (tau_p - p[_DRO] * pr) - crb3 - ca3 - g3
    t4 = f * (tau_q - p[_DPI] * q) - crb4 - ca4 - g4
    t5 = f * (tau_r + N_cf - p[_DYA] * r) - crb5 - ca5

    u_dot = dnu_u + p[_MI00] * t0 + p[_MI04] * t4
    v_dot = dnu_v + p[_MI11] * t1 + p[_MI13] * t3
    w_dot = dnu_w + p[_MI22] * t2
    p_dot = p[_MI31] * t1 + p[_MI33] * t3
    q_dot = p[_MI40] * t0 + p[_MI44] * t4
    r_dot = p[_MI55] * t5

    fr, nr_ = p[_FRATE], p[_NRATE]
    dr_dot = _clip((c_r - dr) / p[_TDEL], fr)
    ds_dot = _clip((c_s - ds) / p[_TDEL], fr)
    n_dot = _clip((c_n - nn) / p[_TN], nr_)
    return (u_dot, v_dot, w_dot, p_dot, q_dot, r_dot, dr_dot, ds_dot, n_dot, dr, ds, nn)


@njit(cache=True)
def kinematics(phi: float, theta: float, psi: float, u: float, v: float, w: float,
               pr: float, q: float, r: float) -> tuple[float, float, float, float, float, float]:
    """``eta_dot = J(eta) nu`` for one vehicle (Fossen 2021, Eq. 2.40).

    Returns:
        ``(N_dot, E_dot, D_dot, phi_dot, theta_dot, psi_dot)`` [m/s, rad/s].
    """
    return _kin_t(math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                  math.cos(psi), math.sin(psi), u, v, w, pr, q, r)


@njit(cache=True, inline="always")
def _kin_t(cphi: float, sphi: float, cth: float, sth: float, cpsi: float, spsi: float,
           u: float, v: float, w: float, pr: float, q: float, r: float
           ) -> tuple[float, float, float, float, float, float]:
    xd = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * v + (
        spsi * sphi + cpsi * cphi * sth) * w
    yd = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * v + (
        -cpsi * sphi + sth * spsi * cphi) * w
    zd = -sth * u + cth * sphi * v + cth * cphi * w
    qr = sphi * q + cphi * r
    phid = pr + sth / cth * qr
    thd = cphi * q - sphi * r
    psid = qr / cth
    return xd, yd, zd, phid, thd, psid


@njit(cache=True)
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


@njit(cache=True, inline="always")
def attitude_trig(eta: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """libm (cos phi, sin phi, cos theta, sin theta, cos psi, sin psi) of a pose ``eta`` (6,),
    in the order :func:`substep_trig` takes them."""
    return (math.cos(eta[3]), math.sin(eta[3]), math.cos(eta[4]), math.sin(eta[4]),
            math.cos(eta[5]), math.sin(eta[5]))


@njit(cache=True)
def substep_trig(p: np.ndarray, eta: np.ndarray, nu: np.ndarray, ua: np.ndarray,
                 uc: np.ndarray, vw: np.ndarray, dt: float, method: int, c1: float, s1: float,
                 c2: float, s2: float, c3: float, s3: float) -> None:
    """:func:`substep` for a caller that has the attitude's cos and sin already: same bits.

    Args:
        p, eta, nu, ua, uc, vw, dt, method: as :func:`substep`.
        c1, s1, c2, s2, c3, s3: :func:`attitude_trig` of ``eta`` (libm cos and sin of phi,
            theta, psi [rad]); anything else gives a different sub-step.
    """
    x0, y0, z0, ph0, th0, ps0 = eta[0], eta[1], eta[2], eta[3], eta[4], eta[5]
    u0, v0, w0, p0, q0, r0 = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    cr, cs, cn = uc[0], uc[1], uc[2]
    vn, ve, vd = vw[0], vw[1], vw[2]
    k = _rates_t(p, z0, c1, s1, c2, s2, c3, s3, u0, v0, w0, p0, q0, r0, ua[0], ua[1], ua[2],
                 cr, cs, cn, vn, ve, vd)
    if method == 0:
        u1 = u0 + dt * k[0]
        v1 = v0 + dt * k[1]
        w1 = w0 + dt * k[2]
        p1 = p0 + dt * k[3]
        q1 = q0 + dt * k[4]
        r1 = r0 + dt * k[5]
        e = _kin_t(c1, s1, c2, s2, c3, s3, u1, v1, w1, p1, q1, r1)
        eta[0] = x0 + dt * e[0]
        eta[1] = y0 + dt * e[1]
        eta[2] = z0 + dt * e[2]
        eta[3] = ph0 + dt * e[3]
        eta[4] = th0 + dt * e[4]
        eta[5] = ps0 + dt * e[5]
        nu[0], nu[1], nu[2], nu[3], nu[4], nu[5] = u1, v1, w1, p1, q1, r1
        ua[0] = k[9] + dt * k[6]
        ua[1] = k[10] + dt * k[7]
        ua[2] = k[11] + dt * k[8]
        return
    # RK4 on (eta, nu, u_actual); the actuator state starts from its saturated value
    a0, b0, g0 = k[9], k[10], k[11]
    e1 = _kin_t(c1, s1, c2, s2, c3, s3, u0, v0, w0, p0, q0, r0)
    h = 0.5 * dt
    k2, e2 = _stage(p, h, k, e1, z0, ph0, th0, ps0, u0, v0, w0, p0, q0, r0, a0, b0, g0,
                    cr, cs, cn, vn, ve, vd)
    k3, e3 = _stage(p, h, k2, e2, z0, ph0, th0, ps0, u0, v0, w0, p0, q0, r0, a0, b0, g0,
                    cr, cs, cn, vn, ve, vd)
    k4, e4 = _stage(p, dt, k3, e3, z0, ph0, th0, ps0, u0, v0, w0, p0, q0, r0, a0, b0, g0,
                    cr, cs, cn, vn, ve, vd)
    s = dt / 6.0
    eta[0] = x0 + s * (e1[0] + 2.0 * e2[0] + 2.0 * e3[0] + e4[0])
    eta[1] = y0 + s * (e1[1] + 2.0 * e2[1] + 2.0 * e3[1] + e4[1])
    eta[2] = z0 + s * (e1[2] + 2.0 * e2[2] + 2.0 * e3[2] + e4[2])
    eta[3] = ph0 + s * (e1[3] + 2.0 * e2[3] + 2.0 * e3[3] + e4[3])
    eta[4] = th0 + s * (e1[4] + 2.0 * e2[4] + 2.0 * e3[4] + e4[4])
    eta[5] = ps0 + s * (e1[5] + 2.0 * e2[5] + 2.0 * e3[5] + e4[5])
    nu[0] = u0 + s * (k[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    nu[1] = v0 + s * (k[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    nu[2] = w0 + s * (k[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
    nu[3] = p0 + s * (k[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
    nu[4] = q0 + s * (k[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
    nu[5] = r0 + s * (k[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
    ua[0] = a0 + s * (k[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6])
    ua[1] = b0 + s * (k[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7])
    ua[2] = g0 + s * (k[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8])


@njit(cache=True)
def _stage(p: np.ndarray, h: float, k: tuple, e: tuple, z0: float, ph0: float, th0: float,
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
    kn = _rates_t(p, z0 + h * e[2], c1, s1, c2, s2, c3, s3, u, v, w, pr, q, r,
                  a0 + h * k[6], b0 + h * k[7], g0 + h * k[8], cr, cs, cn, vn, ve, vd)
    return kn, _kin_t(c1, s1, c2, s2, c3, s3, u, v, w, pr, q, r)


@njit(cache=True)
def _advance(p: np.ndarray, eta: np.ndarray, nu: np.ndarray, ua: np.ndarray, uc: np.ndarray,
             vw: np.ndarray, dt: float, n_sub: int, method: int, i: int) -> None:
    e, v, a = eta[i], nu[i], ua[i]
    c, w = uc[i], vw[i]
    for _ in range(n_sub):
        substep(p, e, v, a, c, w, dt, method)


@njit(cache=True, parallel=True)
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


@njit(cache=True)
def step_batch_serial(p: np.ndarray, eta: np.ndarray, nu: np.ndarray, ua: np.ndarray,
                      uc: np.ndarray, vw: np.ndarray, dt: float, n_sub: int, method: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`step_batch` on one thread (faster for small batches, where threads only cost)."""
    eta_o, nu_o, ua_o = eta.copy(), nu.copy(), ua.copy()
    for i in range(eta.shape[0]):
        _advance(p, eta_o, nu_o, ua_o, uc, vw, dt, n_sub, method, i)
    return eta_o, nu_o, ua_o
