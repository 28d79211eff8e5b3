"""Vehicles in the sea under held commands: the fused kernel against the numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.errors import ConfigError
from auvlab.sim.in_sea import step_in_sea, step_in_sea_reference
from auvlab.sim.sea.states import build_sea, sea_preset
from auvlab.sim.vehicle.params import Remus100Params, VehicleConfig
from auvlab.sim.vehicle.remus100 import VehicleState, step


def _state(batch: int) -> VehicleState:
    rng = np.random.default_rng(3)
    eta = np.column_stack([rng.uniform(0, 200, (batch, 2)), rng.uniform(3, 30, batch),
                           rng.uniform(-0.1, 0.1, (batch, 2)), rng.uniform(-3, 3, batch)])
    nu = np.zeros((batch, 6))
    nu[:, 0] = rng.uniform(0.5, 2.0, batch)
    return VehicleState.create(eta, nu, np.tile([0.0, 0.0, 1000.0], (batch, 1)))


def _commands(batch: int) -> np.ndarray:
    rng = np.random.default_rng(4)
    return np.column_stack([rng.uniform(-0.2, 0.2, (batch, 2)), rng.uniform(600, 1500, batch)])


@pytest.mark.parametrize("batch", [3, 70])  # the serial and the threaded kernel
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_kernel_equals_numpy_reference_in_ves(batch: int, integrator: str) -> None:
    params = Remus100Params(VehicleConfig(integrator=integrator))
    sea = build_sea(sea_preset("ves"), 45.0, np.random.default_rng(0))
    st, uc = _state(batch), _commands(batch)
    fast = step_in_sea(params, sea, st, uc, t0=12.5, n_sub=40)
    ref = step_in_sea_reference(params, sea, st, uc, t0=12.5, n_sub=40)
    for a, b in ((fast.eta, ref.eta), (fast.nu, ref.nu), (fast.u_actual, ref.u_actual)):
        # the kernel's water velocity is a float32 sum (~1e-6 m/s, auvlab.sim.sea.kernels)
        assert np.abs(a - b).max() < 3e-6  # measured up to 7.8e-7 after 2 s (70 vehicles)
    assert np.abs(fast.eta - st.eta).max() > 1.0  # it moved


def test_the_sea_changes_every_sub_step() -> None:
    """Against the same sea held at its t0 value for the whole call, the path differs."""
    params = Remus100Params()
    sea = build_sea(sea_preset("es"), 45.0, np.random.default_rng(0))
    st, uc = _state(4), _commands(4)
    moving = step_in_sea(params, sea, st, uc, t0=0.0, n_sub=100)
    held = step(params, st, uc, sea.water_velocity(st.eta[:, :3], 0.0), n_sub=100)
    assert np.abs(moving.eta[:, :2] - held.eta[:, :2]).max() > 0.05


def test_calm_sea_is_still_water_bit_for_bit() -> None:
    params = Remus100Params()
    calm = build_sea(sea_preset("calm"), 45.0, None)
    st, uc = _state(5), _commands(5)
    a = step_in_sea(params, calm, st, uc, n_sub=20)
    b = step(params, st, uc, None, n_sub=20)
    assert np.array_equal(a.eta, b.eta) and np.array_equal(a.nu, b.nu)


def test_bad_inputs_name_their_field() -> None:
    params = Remus100Params()
    calm = build_sea(sea_preset("calm"), 45.0, None)
    for bad in (0, 1.5, None, float("nan"), True):
        with pytest.raises(ConfigError, match="n_sub"):
            step_in_sea(params, calm, _state(2), _commands(2), n_sub=bad)
    with pytest.raises(ConfigError, match="u_control"):
        step_in_sea(params, calm, _state(2), np.zeros((3, 3)))


def test_one_command_row_is_every_vehicles_command() -> None:
    params = Remus100Params()
    sea = build_sea(sea_preset("es"), 45.0, np.random.default_rng(0))
    st = _state(3)
    row = np.array([0.05, -0.02, 1100.0])
    a = step_in_sea(params, sea, st, row, n_sub=10)
    b = step_in_sea(params, sea, st, np.tile(row, (3, 1)), n_sub=10)
    assert np.array_equal(a.eta, b.eta)
