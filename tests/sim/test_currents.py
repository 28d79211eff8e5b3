"""Steady, optionally depth-sheared current added to the wave flow."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.sim.sea.currents import CurrentConfig, make_current
from auvlab.sim.sea.states import SeaConfig, build_sea


def test_uniform_current_direction() -> None:
    c = make_current(CurrentConfig(speed=0.5, direction_deg=90.0), 40.0)
    v = c.velocity(np.array([[0.0, 0.0, 0.0], [5.0, 5.0, 35.0]]))
    assert np.allclose(v, [[0.0, 0.5, 0.0], [0.0, 0.5, 0.0]], atol=1e-15)


def test_linear_shear_and_clamp() -> None:
    c = make_current(CurrentConfig(speed=1.0, direction_deg=0.0, bottom_ratio=0.0), 40.0)
    z = np.array([-2.0, 0.0, 10.0, 20.0, 40.0, 55.0])
    v = c.velocity(np.column_stack([np.zeros(6), np.zeros(6), z]))
    assert np.allclose(v[:, 0], [1.0, 1.0, 0.75, 0.5, 0.0, 0.0], atol=1e-15)


def test_current_adds_to_waves() -> None:
    rng = np.random.default_rng(0)
    waves = build_sea(SeaConfig(), 40.0, np.random.default_rng(1))
    both = build_sea(SeaConfig(current=CurrentConfig(speed=0.3, direction_deg=45.0)), 40.0,
                     np.random.default_rng(1))
    pos = np.column_stack([rng.uniform(0, 200, 50), rng.uniform(0, 200, 50),
                           rng.uniform(0, 40, 50)])
    diff = both.water_velocity(pos, 7.0) - waves.water_velocity(pos, 7.0)
    assert np.allclose(diff[:, :2], 0.3 / np.sqrt(2), atol=1e-12)
    # the float32 kernel sum (auvlab.sim.sea.kernels) against the float64 numpy path
    assert np.allclose(both.water_velocity_fast(pos, 7.0), both.water_velocity(pos, 7.0),
                       atol=3e-6, rtol=0)


def test_bounds() -> None:
    with pytest.raises(ValueError):
        CurrentConfig(speed=-1.0)
