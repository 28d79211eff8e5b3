"""auvlab.pvs_compat: PVS's remus100.dynamics and attitudeEuler, argument for argument."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from auvlab.errors import ConfigError
from auvlab.pvs_compat import attitude_euler, dynamics

GOLDEN = Path(__file__).resolve().parent / "data" / "golden"
CASES = sorted(p.stem for p in GOLDEN.glob("*.npz"))


def load(case: str) -> dict[str, np.ndarray]:
    with np.load(GOLDEN / f"{case}.npz") as d:
        return {k: d[k] for k in d.files}


def scale(x: np.ndarray) -> np.ndarray:
    return np.maximum(np.abs(x).max(axis=0), 1e-6)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("case", CASES)
def test_dynamics_steps_match_pvs(case: str, backend: str) -> None:
    d = load(case)
    V_c, beta_c, dt = float(d["V_c"]), float(d["beta_c"]), float(d["dt"])
    for k in range(0, d["u_control"].shape[0], 37):
        nu, ua = dynamics(d["eta"][k], d["nu"][k], d["u_actual"][k], d["u_control"][k], dt,
                          V_c, beta_c, backend=backend)
        assert nu.shape == (6,) and ua.shape == (3,)
        assert np.max(np.abs(nu - d["nu"][k + 1]) / scale(d["nu"])) <= 1e-9
        assert np.max(np.abs(ua - d["u_actual"][k + 1]) / scale(d["u_actual"])) <= 1e-9


@pytest.mark.parametrize("case", CASES)
def test_pvs_main_loop_rollout(case: str) -> None:
    # PVS mainLoop.simulate: [nu, u_actual] = dynamics(...); eta = attitudeEuler(eta, nu, dt)
    d = load(case)
    V_c, beta_c, dt = float(d["V_c"]), float(d["beta_c"]), float(d["dt"])
    eta, nu, ua = d["eta"][0], d["nu"][0], d["u_actual"][0]
    for k in range(d["u_control"].shape[0]):
        nu, ua = dynamics(eta, nu, ua, d["u_control"][k], dt, V_c, beta_c)
        eta = attitude_euler(eta, nu, dt)
    assert np.max(np.abs(eta - d["eta"][-1]) / scale(d["eta"])) <= 1e-6
    assert np.max(np.abs(nu - d["nu"][-1]) / scale(d["nu"])) <= 1e-6
    assert np.max(np.abs(ua - d["u_actual"][-1]) / scale(d["u_actual"])) <= 1e-6


def test_inputs_not_mutated_and_lists_accepted() -> None:
    eta, nu = np.array([0, 0, 5, 0.1, 0, 1.0]), np.array([1.0, 0, 0, 0, 0, 0.1])
    ua, uc = np.array([0.1, 0.0, 800.0]), np.array([0.2, -0.1, 1200.0])
    before = [x.copy() for x in (eta, nu, ua, uc)]
    nu1, ua1 = dynamics(eta, nu, ua, uc, 0.05, 0.5, 0.3)
    for x, b in zip((eta, nu, ua, uc), before, strict=True):
        np.testing.assert_array_equal(x, b)
    nu2, ua2 = dynamics(list(eta), list(nu), list(ua), list(uc), 0.05, 0.5, 0.3)
    np.testing.assert_array_equal(nu1, nu2)
    np.testing.assert_array_equal(ua1, ua2)
    e1 = attitude_euler(eta, nu1, 0.05)
    np.testing.assert_array_equal(eta, before[0])
    assert e1.shape == (6,)


def test_bad_arguments_raise_config_error() -> None:
    with pytest.raises(ConfigError, match="eta"):
        dynamics(np.zeros(5), np.zeros(6), np.zeros(3), np.zeros(3), 0.05)
    with pytest.raises(ConfigError, match="sample_time"):
        dynamics(np.zeros(6), np.zeros(6), np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ConfigError, match="backend"):
        dynamics(np.zeros(6), np.zeros(6), np.zeros(3), np.zeros(3), 0.05, backend="c")
