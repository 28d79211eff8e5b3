"""Batched guidance-navigation-control kinematics after Fossen (2021).

Every function takes arrays with a leading batch axis ``B`` (one vehicle is ``B = 1``) and returns
new arrays; inputs are never modified. The conventions are those of Fossen (2021), *Handbook of
Marine Craft Hydrodynamics and Motion Control*, 2nd ed., Wiley, Ch. 2-3: NED world frame with ``z``
positive down, body frame ``x`` forward, ``y`` starboard, ``z`` down, Euler angles
``(phi, theta, psi)`` in the zyx convention, all angles in radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ssa",
    "Smtrx",
    "Hmtrx",
    "Rzyx",
    "Tzyx",
    "J_eta",
    "eta_dot",
    "m2c",
    "euler_to_quaternion",
]

FloatArray = NDArray[np.float64]


def ssa(angle: ArrayLike) -> FloatArray:
    """Smallest signed angle, mapped to ``[-pi, pi)``.

    Args:
        angle: angles of any shape [rad].

    Returns:
        Array of the same shape [rad], ``(angle + pi) mod 2 pi - pi``.
    """
    a = np.asarray(angle, dtype=np.float64)
    return np.mod(a + np.pi, 2.0 * np.pi) - np.pi


def Smtrx(a: ArrayLike) -> FloatArray:
    """Skew-symmetric cross-product matrix, ``S(a) b = a x b`` (Fossen 2021, Eq. 2.10).

    Args:
        a: vectors, shape (B, 3).

    Returns:
        Matrices, shape (B, 3, 3), with ``S(a) = -S(a)^T``.
    """
    a = np.asarray(a, dtype=np.float64)
    S = np.zeros(a.shape[:-1] + (3, 3))
    S[..., 0, 1] = -a[..., 2]
    S[..., 0, 2] = a[..., 1]
    S[..., 1, 0] = a[..., 2]
    S[..., 1, 2] = -a[..., 0]
    S[..., 2, 0] = -a[..., 1]
    S[..., 2, 1] = a[..., 0]
    return S


def Hmtrx(r: ArrayLike) -> FloatArray:
    """System transformation matrix ``H(r) = [[I, S(r)^T], [0, I]]`` (Fossen 2021, Eq. 3.29).

    For ``r = r_bg`` (CG relative to CO), ``M_CO = H^T M_CG H``. Property: ``H(r)^-1 = H(-r)``.

    Args:
        r: lever arms, shape (B, 3) [m].

    Returns:
        Matrices, shape (B, 6, 6).
    """
    r = np.asarray(r, dtype=np.float64)
    H = np.broadcast_to(np.eye(6), r.shape[:-1] + (6, 6)).copy()
    H[..., 0:3, 3:6] = np.swapaxes(Smtrx(r), -1, -2)
    return H


def Rzyx(phi: ArrayLike, theta: ArrayLike, psi: ArrayLike) -> FloatArray:
    """Body-to-NED rotation matrix in the zyx convention (Fossen 2021, Eq. 2.18).

    Args:
        phi: roll, shape (B,) [rad].
        theta: pitch, shape (B,) [rad].
        psi: yaw, shape (B,) [rad].

    Returns:
        Rotation matrices in SO(3), shape (B, 3, 3): ``p_dot^n = R v^b``.
    """
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    R = np.empty(np.shape(cphi) + (3, 3))
    R[..., 0, 0] = cpsi * cth
    R[..., 0, 1] = -spsi * cphi + cpsi * sth * sphi
    R[..., 0, 2] = spsi * sphi + cpsi * cphi * sth
    R[..., 1, 0] = spsi * cth
    R[..., 1, 1] = cpsi * cphi + sphi * sth * spsi
    R[..., 1, 2] = -cpsi * sphi + sth * spsi * cphi
    R[..., 2, 0] = -sth
    R[..., 2, 1] = cth * sphi
    R[..., 2, 2] = cth * cphi
    return R


def Tzyx(phi: ArrayLike, theta: ArrayLike) -> FloatArray:
    """Euler-angle rate transformation, ``Theta_dot = T(Theta) omega`` (Fossen 2021, Eq. 2.29).

    Singular at ``theta = +-pi/2`` (the division by ``cos(theta)`` then yields inf, as in PVS).

    Args:
        phi: roll, shape (B,) [rad].
        theta: pitch, shape (B,) [rad].

    Returns:
        Matrices, shape (B, 3, 3).
    """
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    T = np.zeros(np.shape(cphi) + (3, 3))
    T[..., 0, 0] = 1.0
    T[..., 0, 1] = sphi * sth / cth
    T[..., 0, 2] = cphi * sth / cth
    T[..., 1, 1] = cphi
    T[..., 1, 2] = -sphi
    T[..., 2, 1] = sphi / cth
    T[..., 2, 2] = cphi / cth
    return T


def J_eta(eta: ArrayLike) -> FloatArray:
    """Kinematic transformation ``J(eta) = diag(R(Theta), T(Theta))`` (Fossen 2021, Eq. 2.40).

    Args:
        eta: NED position and Euler angles, shape (B, 6) [m, rad].

    Returns:
        Matrices, shape (B, 6, 6), with ``eta_dot = J(eta) nu``.
    """
    eta = np.asarray(eta, dtype=np.float64)
    J = np.zeros(eta.shape[:-1] + (6, 6))
    J[..., 0:3, 0:3] = Rzyx(eta[..., 3], eta[..., 4], eta[..., 5])
    J[..., 3:6, 3:6] = Tzyx(eta[..., 3], eta[..., 4])
    return J


def eta_dot(eta: ArrayLike, nu: ArrayLike) -> FloatArray:
    """Kinematic equations ``eta_dot = J(eta) nu`` (Fossen 2021, Eq. 2.40).

    Args:
        eta: NED position and Euler angles, shape (B, 6) [m, rad].
        nu: body velocities ``[u, v, w, p, q, r]``, shape (B, 6) [m/s, rad/s].

    Returns:
        ``eta_dot``, shape (B, 6) [m/s, rad/s].
    """
    return np.einsum("bij,bj->bi", J_eta(eta), np.asarray(nu, dtype=np.float64))


def m2c(M: ArrayLike, nu: ArrayLike) -> FloatArray:
    """Coriolis-centripetal matrix from a 6x6 mass matrix (Fossen 2021, Eq. 3.46).

    ``C(nu) = [[0, -S(M11 nu1 + M12 nu2)], [-S(M11 nu1 + M12 nu2), -S(M21 nu1 + M22 nu2)]]``
    with ``M`` symmetrised first, so ``C`` is skew-symmetric.

    Args:
        M: mass matrix, shape (6, 6) or (B, 6, 6) [kg, kg m, kg m^2].
        nu: velocities, shape (B, 6) [m/s, rad/s].

    Returns:
        Matrices, shape (B, 6, 6).
    """
    M = np.asarray(M, dtype=np.float64)
    nu = np.asarray(nu, dtype=np.float64)
    M = 0.5 * (M + np.swapaxes(M, -1, -2))
    Mnu = np.einsum("...ij,...j->...i", M, nu)  # [dT/dnu1, dT/dnu2], (B, 6)
    C = np.zeros(nu.shape[:-1] + (6, 6))
    S1 = Smtrx(Mnu[..., 0:3])
    C[..., 0:3, 3:6] = -S1
    C[..., 3:6, 0:3] = -S1
    C[..., 3:6, 3:6] = -Smtrx(Mnu[..., 3:6])
    return C


def euler_to_quaternion(eta_or_angles: ArrayLike) -> FloatArray:
    """Unit quaternion ``[eta, eps1, eps2, eps3]`` (scalar first) from zyx Euler angles.

    Fossen (2021), Eq. 2.63 (the rotation ``R(q) = Rzyx(phi, theta, psi)``); the sign is chosen
    so that the scalar part is non-negative, which makes the map single-valued for RL
    observations.

    Args:
        eta_or_angles: shape (B, 6) generalized position (angles in columns 3:6) or (B, 3)
            Euler angles ``[phi, theta, psi]`` [rad].

    Returns:
        Unit quaternions, shape (B, 4).
    """
    a = np.asarray(eta_or_angles, dtype=np.float64)
    ang = a[..., 3:6] if a.shape[-1] == 6 else a
    h = 0.5 * ang
    cr, sr = np.cos(h[..., 0]), np.sin(h[..., 0])
    cp, sp = np.cos(h[..., 1]), np.sin(h[..., 1])
    cy, sy = np.cos(h[..., 2]), np.sin(h[..., 2])
    q = np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )
    q = np.where(q[..., :1] < 0.0, -q, q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
