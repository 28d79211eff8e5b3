"""The World: batched queries over sea, seabed and obstacles; the vehicle feels the waves."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.config import validate
from auvlab.errors import ConfigError
from auvlab.sim.world import World, WorldConfig


def _world(preset: str = "es", seed: int = 0, **extra) -> World:
    cfg = validate(WorldConfig, {"sea": {"preset": preset},
                                 "obstacles": [{"north": 100.0, "east": 100.0, "radius": 5.0}],
                                 **extra})
    return World(cfg, np.random.default_rng(seed))


def test_reference_depth_is_terrain_mean_unless_set() -> None:
    w = _world()
    assert w.reference_depth == pytest.approx(45.8, abs=1e-6)
    assert w.sea.waves is not None and w.sea.waves.h == w.reference_depth
    w2 = _world(sea={"preset": "es", "waves": {"reference_depth": 40.0}})
    assert w2.reference_depth == 40.0


def test_queries_shapes_and_values() -> None:
    w = _world()
    rng = np.random.default_rng(1)
    pos = np.column_stack([rng.uniform(0, 200, 64), rng.uniform(0, 200, 64),
                           rng.uniform(0, 40, 64)])
    v = w.water_velocity(pos, 3.0)
    assert v.shape == (64, 3)
    assert np.array_equal(v, w.sea.water_velocity_fast(pos, 3.0))
    assert np.abs(v - w.sea.water_velocity(pos, 3.0)).max() < 3e-6  # float32 kernel sum
    assert w.seabed_depth(pos[:, :2]).shape == (64,)
    assert np.allclose(w.altitude(pos), w.seabed_depth(pos[:, :2]) - pos[:, 2])
    assert w.seabed_gradient(pos[:, :2]).shape == (64, 2)
    assert w.obstacle_distance(pos).shape == (64, 1)
    assert w.nearest_obstacle_distance(np.array([[100.0, 90.0, 5.0]]))[0] == pytest.approx(5.0)
    assert w.elevation(pos[:, :2], 3.0).shape == (64,)
    assert w.extent == (0.0, 200.0, 0.0, 200.0)


def test_sonar_sees_obstacle_and_seabed() -> None:
    w = _world(sensors={"sonar": {"noiseless": True}})
    eta = np.array([[100.0, 80.0, 20.0, 0.0, 0.0, np.pi / 2]])  # heading east, at the cylinder
    r = w.sonar(eta)
    assert r.shape == (1, w.sonar_beams)
    fwd = 2 * 2  # azimuth 0 is the third azimuth, depression 0 the first
    assert r[0, fwd] == pytest.approx(15.0, abs=1e-9)
    assert r[0, -1] == pytest.approx(w.altitude(eta[:, :3])[0], abs=1e-4)


def test_reset_redraws_sea_keeps_seabed() -> None:
    w = _world()
    pos = np.array([[50.0, 50.0, 5.0]])
    v0 = w.water_velocity(pos, 1.0)
    depth = w.bathymetry.depth.copy()
    w.reset(np.random.default_rng(99))
    assert not np.allclose(w.water_velocity(pos, 1.0), v0)
    assert np.array_equal(w.bathymetry.depth, depth)
    w.reset(np.random.default_rng(0))
    assert np.array_equal(w.water_velocity(pos, 1.0), v0)


def test_waves_need_a_generator() -> None:
    with pytest.raises(ConfigError):
        World(WorldConfig(), None)
    World(validate(WorldConfig, {"sea": {"preset": "calm"}}), None)


def test_unknown_key_is_config_error() -> None:
    with pytest.raises(ConfigError, match="sea.bogus"):
        validate(WorldConfig, {"sea": {"bogus": 1}})


def test_vehicle_is_pushed_by_es_waves() -> None:
    kernels = pytest.importorskip("auvlab.sim.vehicle.kernels")
    params = pytest.importorskip("auvlab.sim.vehicle.params")
    p = params.Remus100Params().pack()
    es, calm = _world("es"), _world("calm")
    dt, n_sub, steps = 0.05, 20, 60  # 60 s, water velocity held per 1-s step as in the paper
    track = {}
    for name, w in (("es", es), ("calm", calm)):
        eta = np.array([[100.0, 100.0, 5.0, 0.0, 0.0, 0.0]])
        nu = np.zeros((1, 6))
        ua = np.zeros((1, 3))
        uc = np.zeros((1, 3))
        xs = []
        for k in range(steps):
            vw = w.water_velocity(eta[:, :3], k * n_sub * dt)
            eta, nu, ua = kernels.step_batch_serial(p, eta, nu, ua, uc, vw, dt, n_sub, 0)
            xs.append(eta[0, :2].copy())
        track[name] = np.array(xs)
    assert np.all(np.isfinite(track["es"]))
    drift = np.linalg.norm(track["es"] - track["calm"], axis=1)
    assert drift.max() > 0.5  # metres: the ES flow at 5 m depth moves the vehicle
