"""H-ADCP, sonar, USBL/USV, IMU and depth sensor: exact in noiseless mode, seeded noise."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.errors import ConfigError
from auvlab.sim.gnc import Rzyx
from auvlab.sim.sensors.adcp import Adcp, AdcpConfig
from auvlab.sim.sensors.imu import DepthSensor, DepthSensorConfig, Imu, ImuConfig
from auvlab.sim.sensors.sonar import Sonar, SonarConfig
from auvlab.sim.sensors.usbl import Usbl, UsblConfig, slant_range, usv_step, usv_target
from auvlab.sim.terrain import Bathymetry, CylinderConfig, make_obstacles


def _eta(n: int = 4, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0, 100, (n, 3)), rng.uniform(-0.3, 0.3, (n, 2)),
                            rng.uniform(-np.pi, np.pi, n)])


def test_adcp_body_frame_and_noise() -> None:
    eta = _eta()
    v = np.random.default_rng(1).normal(size=(4, 3))
    exact = Adcp(AdcpConfig(noiseless=True)).measure(v, eta)
    R = Rzyx(eta[:, 3], eta[:, 4], eta[:, 5])
    assert np.allclose(np.einsum("bij,bj->bi", R, exact), v, atol=1e-14)
    ned = Adcp(AdcpConfig(noiseless=True, frame="ned")).measure(v, eta)
    assert np.array_equal(ned, v)
    cfg = AdcpConfig(noise_std=0.05, bias=(0.1, 0.0, -0.1), frame="ned")
    big = np.repeat(v[:1], 20000, axis=0)
    m = Adcp(cfg).measure(big, np.repeat(eta[:1], 20000, axis=0), np.random.default_rng(2))
    assert np.allclose((m - big).mean(axis=0), [0.1, 0.0, -0.1], atol=3e-3)
    assert np.allclose((m - big).std(axis=0), 0.05, rtol=0.05)
    a = Adcp(cfg).measure(v, eta, np.random.default_rng(3))
    b = Adcp(cfg).measure(v, eta, np.random.default_rng(3))
    assert np.array_equal(a, b)
    with pytest.raises(ConfigError, match="adcp"):
        Adcp(cfg).measure(v, eta, None)


def test_imu_quaternion_and_rates() -> None:
    eta = _eta()
    nu = np.random.default_rng(4).normal(size=(4, 6))
    q, w = Imu(ImuConfig(noiseless=True)).measure(eta, nu)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    assert np.all(q[:, 0] >= 0)
    # R(q) equals Rzyx (Fossen 2021 Eq. 2.72)
    e0, e1, e2, e3 = q.T
    Rq = np.array([[1 - 2 * (e2**2 + e3**2), 2 * (e1 * e2 - e3 * e0), 2 * (e1 * e3 + e2 * e0)],
                   [2 * (e1 * e2 + e3 * e0), 1 - 2 * (e1**2 + e3**2), 2 * (e2 * e3 - e1 * e0)],
                   [2 * (e1 * e3 - e2 * e0), 2 * (e2 * e3 + e1 * e0), 1 - 2 * (e1**2 + e2**2)]])
    assert np.allclose(np.moveaxis(Rq, -1, 0), Rzyx(eta[:, 3], eta[:, 4], eta[:, 5]), atol=1e-13)
    assert np.array_equal(w, nu[:, 3:6])
    qn, wn = Imu(ImuConfig(attitude_noise_deg=0.5)).measure(eta, nu, np.random.default_rng(5))
    ang = 2 * np.arccos(np.clip(np.abs(np.sum(q * qn, axis=1)), 0, 1))
    assert np.all(ang > 0) and np.all(ang < np.deg2rad(5.0))
    assert np.allclose(np.linalg.norm(qn, axis=1), 1.0)


def test_depth_sensor() -> None:
    eta = _eta()
    assert np.array_equal(DepthSensor(DepthSensorConfig(noiseless=True)).measure(eta), eta[:, 2])
    d = DepthSensor(DepthSensorConfig(noise_std=0.1, bias=0.5)).measure(
        np.repeat(eta[:1], 10000, axis=0), np.random.default_rng(0))
    assert d.mean() - eta[0, 2] == pytest.approx(0.5, abs=0.01)


def _flat(depth: float = 50.0) -> Bathymetry:
    return Bathymetry(depth=np.full((11, 11), depth), x0=-100.0, y0=-100.0, dx=20.0, dy=20.0)


def test_sonar_flat_seabed_geometry() -> None:
    cfg = SonarConfig(noiseless=True, azimuth_deg=(0.0, 90.0), depression_deg=(0.0, 30.0),
                      max_range=80.0)
    s = Sonar(cfg)
    assert s.n_beams == 5
    eta = np.array([[0.0, 0.0, 30.0, 0.0, 0.0, 0.3]])
    r = s.measure(eta, _flat())[0]
    # horizontal beams see nothing; 30-deg beams hit at 20/sin(30deg) = 40 m; down beam 20 m
    assert np.allclose(r, [80.0, 40.0, 80.0, 40.0, 20.0], atol=1e-5)
    pitched = np.array([[0.0, 0.0, 30.0, 0.0, np.deg2rad(-30.0), 0.0]])  # nose down 30 deg
    r = s.measure(pitched, _flat())[0]
    assert r[0] == pytest.approx(40.0, abs=1e-5)  # the forward beam now looks 30 deg down


def test_sonar_sloped_seabed_and_obstacle() -> None:
    x = np.linspace(-100, 100, 11)
    bathy = Bathymetry(depth=np.repeat((50.0 - 0.2 * x)[:, None], 11, axis=1), x0=-100.0,
                       y0=-100.0, dx=20.0, dy=20.0)
    cfg = SonarConfig(noiseless=True, azimuth_deg=(0.0,), depression_deg=(0.0,), down_beam=True,
                      max_range=100.0, step=0.5)
    s = Sonar(cfg)
    eta = np.array([[0.0, 0.0, 30.0, 0.0, 0.0, 0.0]])
    r = s.measure(eta, bathy)[0]
    assert r[0] == pytest.approx(100.0)  # seabed rises to 30 m at x = 100: just no hit
    assert r[1] == pytest.approx(20.0, abs=1e-5)
    eta = np.array([[0.0, 0.0, 35.0, 0.0, 0.0, 0.0]])  # the forward beam meets the slope at 75 m
    assert s.measure(eta, bathy)[0, 0] == pytest.approx(75.0, abs=1e-4)
    obs = make_obstacles([CylinderConfig(north=30.0, east=0.0, radius=4.0)])
    assert s.measure(eta, bathy, obs)[0, 0] == pytest.approx(26.0, abs=1e-9)
    noisy = Sonar(cfg.model_copy(update={"noiseless": False}))
    a = noisy.measure(eta, bathy, obs, np.random.default_rng(0))
    assert np.abs(a - s.measure(eta, bathy, obs)).max() < 1.0
    assert np.array_equal(a, noisy.measure(eta, bathy, obs, np.random.default_rng(0)))


def test_usv_moves_bounded_towards_centroid() -> None:
    auv = np.array([[[100.0, 0.0, 30.0], [100.0, 40.0, 20.0]]])
    usv = np.zeros((1, 2))
    assert np.allclose(usv_target(auv), [[100.0, 20.0]])
    new = usv_step(usv, auv, 1.0, 2.0)
    assert np.linalg.norm(new - usv) == pytest.approx(2.0)
    assert np.allclose(new / np.linalg.norm(new), np.array([[100.0, 20.0]]) / np.hypot(100, 20))
    near = usv_step(np.array([[99.5, 20.0]]), auv, 1.0, 2.0)
    assert np.allclose(near, [[100.0, 20.0]])  # arrives without overshoot
    assert np.array_equal(usv, np.zeros((1, 2)))  # input untouched


def test_usbl_error_grows_with_slant_range() -> None:
    usbl = Usbl(UsblConfig(range_error_frac=0.003, floor_std=0.0, max_range=500.0))
    usv = np.zeros((1, 2))
    n = 20000
    for dist in (50.0, 300.0):
        auv = np.tile([dist, 0.0, 40.0], (1, n, 1))
        fix, ok = usbl.measure(usv, auv, np.random.default_rng(1))
        assert ok.all()
        r = np.hypot(dist, 40.0)
        assert slant_range(usv, auv)[0, 0] == pytest.approx(r)
        assert np.std(fix - auv, axis=1).mean() == pytest.approx(0.003 * r, rel=0.03)
    far = np.array([[[600.0, 0.0, 40.0], [10.0, 0.0, 10.0]]])
    fix, ok = usbl.measure(usv, far, np.random.default_rng(1))
    assert ok.tolist() == [[False, True]] and np.isnan(fix[0, 0]).all()
    exact, _ = Usbl(UsblConfig(noiseless=True)).measure(usv, far[:, 1:])
    assert np.array_equal(exact, far[:, 1:])  # z keeps its sign (positive down)
