"""Batched kinematics of auvlab.sim.gnc (Fossen 2021, Ch. 2-3)."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.sim import gnc


@pytest.fixture
def angles() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi], size=(50, 3))


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_rzyx_is_the_zyx_composition_and_a_rotation(angles: np.ndarray) -> None:
    R = gnc.Rzyx(angles[:, 0], angles[:, 1], angles[:, 2])
    assert R.shape == (50, 3, 3)
    for k, (phi, th, psi) in enumerate(angles):
        np.testing.assert_allclose(R[k], _rz(psi) @ _ry(th) @ _rx(phi), atol=1e-15)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)


def test_tzyx_maps_body_rates_to_euler_rates(angles: np.ndarray) -> None:
    # Theta_dot = T omega  <=>  omega = T^-1 Theta_dot with T^-1 from Fossen (2021) Eq. 2.28
    T = gnc.Tzyx(angles[:, 0], angles[:, 1])
    phi, th = angles[:, 0], angles[:, 1]
    Tinv = np.zeros_like(T)
    Tinv[:, 0, 0] = 1.0
    Tinv[:, 0, 2] = -np.sin(th)
    Tinv[:, 1, 1] = np.cos(phi)
    Tinv[:, 1, 2] = np.cos(th) * np.sin(phi)
    Tinv[:, 2, 1] = -np.sin(phi)
    Tinv[:, 2, 2] = np.cos(th) * np.cos(phi)
    np.testing.assert_allclose(T @ Tinv, np.broadcast_to(np.eye(3), T.shape), atol=1e-12)


def test_smtrx_hmtrx_properties() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(10, 3)), rng.normal(size=(10, 3))
    S = gnc.Smtrx(a)
    np.testing.assert_allclose(np.einsum("bij,bj->bi", S, b), np.cross(a, b), atol=1e-15)
    np.testing.assert_array_equal(S, -np.swapaxes(S, 1, 2))
    H = gnc.Hmtrx(a)
    np.testing.assert_allclose(H @ gnc.Hmtrx(-a), np.broadcast_to(np.eye(6), H.shape),
                               atol=1e-15)


def test_m2c_is_skew_symmetric_and_does_no_work() -> None:
    rng = np.random.default_rng(2)
    A = rng.normal(size=(6, 6))
    M = A @ A.T + 6 * np.eye(6)
    nu = rng.normal(size=(20, 6))
    C = gnc.m2c(M, nu)
    np.testing.assert_allclose(C, -np.swapaxes(C, 1, 2), atol=1e-13)
    np.testing.assert_allclose(np.einsum("bi,bij,bj->b", nu, C, nu), 0.0, atol=1e-12)


def test_ssa_range() -> None:
    a = np.linspace(-20, 20, 1001)
    s = gnc.ssa(a)
    assert np.all(s >= -np.pi) and np.all(s < np.pi)
    np.testing.assert_allclose(np.cos(s), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(s), np.sin(a), atol=1e-12)


def test_quaternion_matches_rotation_matrix(angles: np.ndarray) -> None:
    eta = np.zeros((50, 6))
    eta[:, 3:] = angles
    q = gnc.euler_to_quaternion(eta)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    assert np.all(q[:, 0] >= 0.0)
    np.testing.assert_allclose(q, gnc.euler_to_quaternion(angles), atol=0)
    # R(q) = I + 2 eta S(eps) + 2 S(eps)^2 (Fossen 2021, Eq. 2.64)
    S = gnc.Smtrx(q[:, 1:])
    Rq = np.eye(3) + 2 * q[:, 0, None, None] * S + 2 * S @ S
    np.testing.assert_allclose(Rq, gnc.Rzyx(*angles.T), atol=1e-14)


def test_eta_dot_and_inputs_untouched(angles: np.ndarray) -> None:
    rng = np.random.default_rng(3)
    eta = np.concatenate([rng.normal(size=(50, 3)), angles], axis=1)
    nu = rng.normal(size=(50, 6))
    e0, n0 = eta.copy(), nu.copy()
    ed = gnc.eta_dot(eta, nu)
    R = gnc.Rzyx(*angles.T)
    np.testing.assert_allclose(ed[:, :3], np.einsum("bij,bj->bi", R, nu[:, :3]), atol=1e-15)
    np.testing.assert_array_equal(eta, e0)
    np.testing.assert_array_equal(nu, n0)
