"""EC power model: the FACTS values, hovering, and the propeller option."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.config import validate
from auvlab.errors import ConfigError
from auvlab.tasks.energy import (
    EnergyParams,
    drag_fit_power,
    electrical_power,
    shaft_power_from_thrust,
    shaft_power_from_torque,
)


@pytest.mark.parametrize(
    ("speed", "watts"), [(1.0, 47.0), (1.5, 111.0), (2.0, 244.0), (2.3, 397.0)]
)
def test_drag_fit_matches_facts(speed: float, watts: float) -> None:
    assert float(drag_fit_power(EnergyParams(), speed)) == pytest.approx(watts, abs=1.0)


def test_hand_value_at_1_5() -> None:
    eta = -0.081 * 1.5**3 + 0.215 * 1.5**2 - 0.01 * 1.5 + 0.541  # 0.737125
    expected = 0.5 * 0.7 * 60 * 1.5**3 / eta + 15  # 111.2485 W
    assert float(drag_fit_power(EnergyParams(), 1.5)) == pytest.approx(expected, rel=1e-12)


def test_hovering_and_floor() -> None:
    p = drag_fit_power(EnergyParams(), np.array([1.5, 1.5, 0.0]), np.array([True, False, False]))
    assert p[0] == 105.0 and p[1] == pytest.approx(111.25, abs=0.01) and p[2] == 15.0
    assert np.all(np.diff(drag_fit_power(EnergyParams(), np.linspace(0, 5, 51))) >= 0)


def test_propeller_option() -> None:
    # 2 N m at 600 rpm = 2 * 2π * 10 rev/s = 125.66 W shaft
    assert float(shaft_power_from_torque(2.0, 600.0)) == pytest.approx(40 * np.pi)
    assert float(shaft_power_from_thrust(10.0, 1.5, 0.5)) == pytest.approx(30.0)
    params = EnergyParams(model="propeller", motor_efficiency=0.8, hotel_power_w=15.0)
    p = electrical_power(params, torque_nm=2.0, n_rpm=-600.0)
    assert float(p) == pytest.approx(40 * np.pi / 0.8 + 15.0)
    with pytest.raises(ConfigError, match="energy.model"):
        electrical_power(params, speed_mps=1.0)


def test_invalid_params() -> None:
    with pytest.raises(ConfigError, match="motor_efficiency"):
        validate(EnergyParams, {"motor_efficiency": 1.5})
    with pytest.raises(ConfigError, match="model"):
        validate(EnergyParams, {"model": "battery"})
