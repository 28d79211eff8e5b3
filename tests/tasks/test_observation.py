"""Paper Eq. (5) observation: body-frame rotations by hand, normalisation bounds, layout."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.tasks import observation as ob

S = ob.ObservationScales()


def eta_of(
    x: float, y: float, z: float, phi: float = 0.0, th: float = 0.0, psi: float = 0.0
) -> np.ndarray:
    return np.array([x, y, z, phi, th, psi])


def test_goal_offset_in_body_frame() -> None:
    e = eta_of(0, 0, 20, psi=np.pi / 2)  # heading east
    np.testing.assert_allclose(ob.goal_offset(e, [0, 30, 20], S), [0.1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(ob.goal_offset(e, [30, 0, 20], S), [0, -0.1, 0], atol=1e-15)
    e = eta_of(0, 0, 20, th=np.deg2rad(30))  # nose up 30°: a point below lies behind-below
    np.testing.assert_allclose(
        ob.goal_offset(e, [0, 0, 50], S), [-15 / 300, 0, 30 * np.cos(np.deg2rad(30)) / 300]
    )


def test_water_velocity_body_frame() -> None:
    e = eta_of(0, 0, 20, psi=np.pi / 2)
    np.testing.assert_allclose(ob.water_velocity(e, [1.0, 0, 0], S), [0, -0.25, 0], atol=1e-15)
    np.testing.assert_allclose(ob.water_velocity(e, [1.0, 0, 0], S, "body"), [0.25, 0, 0])


def test_depth_attitude_rates_sonar() -> None:
    np.testing.assert_allclose(ob.depth_features(30.0, 45.0, S), [0.0, -0.5])
    np.testing.assert_allclose(ob.attitude(eta_of(0, 0, 0)), [1, 0, 0, 0])
    q = ob.attitude(eta_of(0, 0, 0, psi=np.pi / 2))
    np.testing.assert_allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    nu = np.array([1.0, 0, 0, 0.1, -0.25, 1.0])
    np.testing.assert_allclose(ob.angular_rates(nu, S), [0.2, -0.5, 1.0])
    np.testing.assert_allclose(ob.sonar_features([0.0, 25.0, 50.0, 80.0], S), [-1, 0, 1, 1])


def test_other_auvs_order_and_rotation() -> None:
    eta = np.array([eta_of(0, 0, 20, psi=np.pi / 2), eta_of(30, 0, 20), eta_of(0, 60, 26)])
    rel = ob.other_auvs(eta, eta[:, :3], S)
    assert rel.shape == (3, 6)
    # AUV 0 heads east: AUV 1 (30 m north) is 30 m to port; AUV 2 (60 m east, 6 m deeper)
    np.testing.assert_allclose(rel[0], np.array([0, -30, 0, 60, 0, 6]) / 300, atol=1e-15)
    np.testing.assert_allclose(rel[1], np.array([-30, 0, 0, -30, 60, 6]) / 300, atol=1e-15)


def test_full_vector_bounds_and_layout() -> None:
    rng = np.random.default_rng(0)
    n_envs, n, n_sonar, n_task = 5, 3, 4, 2
    eta = np.concatenate(
        [rng.uniform(-500, 500, (n_envs, n, 3)), rng.uniform(-np.pi, np.pi, (n_envs, n, 3))], -1
    )
    nu = rng.normal(0, 3, (n_envs, n, 6))
    o = ob.observation(
        eta, nu, rng.uniform(-500, 500, (n_envs, n, 3)), rng.normal(0, 5, (n_envs, n, 3)),
        rng.uniform(0, 100, (n_envs, n)), rng.uniform(0, 100, (n_envs, n, n_sonar)),
        rng.normal(0, 3, (n_envs, n, n_task)), S,
    )
    d = ob.observation_size(n, n_sonar, n_task)
    assert o.shape == (n_envs, n, d) and d == 15 + 4 + 6 + 2
    assert o.min() >= -1.0 and o.max() <= 1.0 and np.isfinite(o).all()
    layout = dict(ob.observation_layout(n, n_sonar, n_task))
    assert layout["task"].stop == d and layout["quaternion"] == slice(8, 12)
    np.testing.assert_allclose(np.linalg.norm(o[..., layout["quaternion"]], axis=-1), 1.0)
    assert (o[..., 8] >= 0).all()


def test_inputs_not_mutated() -> None:
    eta = eta_of(1, 2, 3, 0.1, 0.2, 0.3)
    keep = eta.copy()
    ob.goal_offset(eta, [0, 0, 0], S)
    np.testing.assert_array_equal(eta, keep)


@pytest.mark.parametrize("n", [1, 2])
def test_single_and_pair(n: int) -> None:
    eta = np.zeros((n, 6))
    assert ob.other_auvs(eta, eta[:, :3], S).shape == (n, 3 * (n - 1))
