"""The calm / ES / VES presets and the statistic that defines them (see states.py)."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.config import validate
from auvlab.errors import ConfigError
from auvlab.sim.sea.states import SeaConfig, build_sea, max_speed_statistic, sea_preset


def _sea(name: str, seed: int):
    return build_sea(sea_preset(name, waves={"reference_depth": 40.0}), 40.0,
                     np.random.default_rng(seed))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_es_maximum_about_two(seed: int) -> None:
    mx, p99 = max_speed_statistic(_sea("es", seed), np.random.default_rng(100 + seed))
    assert 1.8 <= mx <= 2.5
    assert 1.1 <= p99 <= 1.5


def test_ves_maximum_about_four() -> None:
    mx, _ = max_speed_statistic(_sea("ves", 0), np.random.default_rng(100))
    assert 3.6 <= mx <= 5.0


def test_ves_exactly_twice_es() -> None:
    es, ves = _sea("es", 5), _sea("ves", 5)
    rng = np.random.default_rng(0)
    pos = np.column_stack([rng.uniform(0, 200, 300), rng.uniform(0, 200, 300),
                           rng.uniform(-1, 45, 300)])
    for t in (0.0, 13.7, 900.0):
        assert np.array_equal(ves.water_velocity(pos, t), 2.0 * es.water_velocity(pos, t))
        assert np.array_equal(ves.water_velocity_fast(pos, t), 2.0 * es.water_velocity_fast(pos, t))
    cur = {"current": {"speed": 0.4, "direction_deg": 30.0, "bottom_ratio": 0.5}}
    a = build_sea(sea_preset("es", **cur), 40.0, np.random.default_rng(1))
    b = build_sea(sea_preset("ves", **cur), 40.0, np.random.default_rng(1))
    assert np.array_equal(b.water_velocity(pos, 3.0), 2.0 * a.water_velocity(pos, 3.0))


def test_calm_is_still() -> None:
    sea = build_sea(sea_preset("calm"), 40.0, None)
    pos = np.array([[1.0, 2.0, 3.0]])
    assert np.array_equal(sea.water_velocity(pos, 5.0), np.zeros((1, 3)))
    assert np.array_equal(sea.water_velocity_fast(pos, 5.0), np.zeros((1, 3)))
    assert sea.waves is None


def test_preset_from_toml_like_dict_with_override() -> None:
    cfg = validate(SeaConfig, {"preset": "ves", "waves": {"n_dir": 6}})
    assert cfg.scale == 2.0 and cfg.waves.n_dir == 6 and cfg.waves.alpha == 0.01
    with pytest.raises(ConfigError, match="preset"):
        validate(SeaConfig, {"preset": "storm"}, prefix="sea")
    with pytest.raises(ConfigError, match="preset"):
        sea_preset("storm")
