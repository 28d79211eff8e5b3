"""The environments' compiled kernels equal their numpy references."""

from __future__ import annotations

import numpy as np

from auvlab.control.closed_loop import run_closed_loop
from auvlab.control.registry import make_controller
from auvlab.envs.kernels import env_substeps, env_substeps_serial, sonar_ranges
from auvlab.sim.sea.states import build_sea, sea_preset
from auvlab.sim.sensors.sonar import Sonar, SonarConfig
from auvlab.sim.terrain import CylinderConfig, TerrainConfig, make_bathymetry, make_obstacles
from auvlab.sim.vehicle.params import Remus100Params
from auvlab.sim.vehicle.remus100 import VehicleState


def test_sonar_kernel_equals_numpy_sonar() -> None:
    bathy = make_bathymetry(TerrainConfig())
    cyl = make_obstacles((CylinderConfig(north=100.0, east=110.0, radius=8.0),))
    sonar = Sonar(SonarConfig(noiseless=True))
    rng = np.random.default_rng(0)
    eta = np.zeros((40, 6))
    eta[:, :2] = rng.uniform(60.0, 140.0, (40, 2))
    eta[:, 2] = rng.uniform(5.0, 45.0, 40)
    eta[:, 3:] = rng.uniform(-0.4, 0.4, (40, 3))
    eta[:, 5] *= 8.0
    ref = sonar.ranges(eta, bathy, cyl)
    out = np.empty_like(ref)
    sonar_ranges(eta, sonar.beams, bathy.depth, bathy.x0, bathy.y0, bathy.dx, bathy.dy,
                 cyl.center, cyl.radius, sonar.cfg.max_range, sonar.cfg.step, out)
    np.testing.assert_allclose(out, ref, rtol=0.0, atol=1e-6)
    assert (ref < sonar.cfg.max_range).any() and (ref == sonar.cfg.max_range).any()


def test_env_kernel_equals_closed_loop_per_environment() -> None:
    """Two environments with different seas: each equals run_closed_loop with its own sea."""
    params = Remus100Params.from_config()
    seas = [build_sea(sea_preset("es"), 45.0, np.random.default_rng(s)) for s in (1, 2)]
    n_auvs, K = 2, 20
    eta = np.zeros((4, 6))
    eta[:, 0] = [10.0, 30.0, 50.0, 70.0]
    eta[:, 2] = 20.0
    nu = np.zeros((4, 6))
    nu[:, 0] = 1.5
    ua = np.zeros((4, 3))
    ref = np.zeros((4, 8))
    ref[:, 0] = 0.1
    ref[:, 1] = 0.05
    ref[:, 2] = 1200.0
    noise = np.random.default_rng(3).normal(0.0, 0.02, (4, K, 3))
    t0 = np.array([5.0, 17.0])
    logs = [np.zeros((4, K, 6)), np.zeros((4, K, 6)), np.zeros((4, K, 3)), np.zeros((4, K, 3))]
    bathy = make_bathymetry(TerrainConfig())
    geo = (bathy.depth, np.array([bathy.x0, bathy.y0, bathy.dx, bathy.dy]))
    speed, alt = np.zeros((4, K)), np.zeros((4, K))
    for kern in (env_substeps, env_substeps_serial):
        ctrl = make_controller("s-surface", batch=4)
        e, n, a = eta.copy(), nu.copy(), ua.copy()
        kern(ctrl.law, ctrl.packed(), ctrl.state.data, params.pack(),
             np.stack([s.packed for s in seas]), n_auvs, e, n, a, ref, noise, t0, 0.05, K, 0,
             *logs, *geo, speed, alt)
        np.testing.assert_allclose(alt, bathy.depth_at(logs[0][..., :2]) - logs[0][..., 2],
                                   rtol=0, atol=1e-9)
        assert np.all(speed > 0.0)
        for env in range(2):
            rows = slice(2 * env, 2 * env + 2)
            c2 = make_controller("s-surface", batch=2)
            st, _ = run_closed_loop(c2, params, seas[env], VehicleState(eta[rows], nu[rows],
                                    ua[rows]), ref[rows], t0=t0[env], n_sub=K,
                                    noise=noise[rows])
            np.testing.assert_allclose(e[rows], st.eta, rtol=0, atol=1e-12)
            np.testing.assert_allclose(n[rows], st.nu, rtol=0, atol=1e-12)
