"""The environments' compiled kernels equal their numpy references."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.control import base as cb
from auvlab.control import pack_reference
from auvlab.control.closed_loop import run_closed_loop
from auvlab.control.registry import make_controller
from auvlab.envs.kernels import env_kernels, lane_scratch, sonar_ranges
from auvlab.sim.sea.states import build_sea, sea_preset
from auvlab.sim.sensors.sonar import Sonar, SonarConfig
from auvlab.sim.terrain import (
    TRACKING_TERRAIN,
    CylinderConfig,
    TerrainConfig,
    make_bathymetry,
    make_obstacles,
)
from auvlab.sim.vehicle.params import Remus100Params
from auvlab.sim.vehicle.remus100 import VehicleState
from conftest import assert_libm_bits


@pytest.mark.parametrize("terrain", ["data-collection", "tracking"])
@pytest.mark.parametrize("step", [1.0, 0.3])
def test_sonar_kernel_equals_numpy_sonar(terrain: str, step: float) -> None:
    """The compiled march (which skips samples it can prove clear) finds the same echoes as the
    numpy march: poses over and off the grid, at the shallowest node, steep attitudes, beams
    looking up and down."""
    from auvlab.envs.kernels import seabed_bounds

    bathy = make_bathymetry(TerrainConfig() if terrain == "data-collection" else TRACKING_TERRAIN)
    cyl = make_obstacles((CylinderConfig(north=100.0, east=110.0, radius=8.0),))
    sonar = Sonar(SonarConfig(noiseless=True, step=step,
                              depression_deg=(-20.0, 0.0, 10.0, 30.0, 70.0)))
    rng = np.random.default_rng(0)
    n = 600
    eta = np.zeros((n, 6))
    eta[:, :2] = rng.uniform(-20.0, 320.0, (n, 2))
    eta[:, 2] = rng.uniform(-2.0, 62.0, n)
    eta[:, 3:5] = rng.uniform(-1.2, 1.2, (n, 2))
    eta[:, 5] = rng.uniform(-4.0, 4.0, n)
    eta[::7, 2] = bathy.depth.min() - 1e-12
    ref = sonar.ranges(eta, bathy, cyl)
    out = np.empty_like(ref)
    sonar_ranges(eta, sonar.beams, bathy.depth, bathy.x0, bathy.y0, bathy.dx, bathy.dy,
                 cyl.center, cyl.radius, sonar.cfg.max_range, sonar.cfg.step, out,
                 seabed_bounds(bathy.depth, bathy.dx, bathy.dy))
    np.testing.assert_allclose(out, ref, rtol=0.0, atol=1e-6)
    hit = ref < sonar.cfg.max_range
    assert hit.any() and (~hit).any() and ((ref > 0.0) & hit).any()
    # exactly the march without skipping, also for non-finite poses (which must not hang)
    eta[:4, 5] = np.nan
    eta[4, 4], eta[5, 2], eta[6, 0] = np.nan, np.nan, np.inf
    skip, full = np.empty_like(ref), np.empty_like(ref)
    for bounds, o in ((None, skip), ((-np.inf, np.inf), full)):
        sonar_ranges(eta, sonar.beams, bathy.depth, bathy.x0, bathy.y0, bathy.dx, bathy.dy,
                     cyl.center, cyl.radius, sonar.cfg.max_range, sonar.cfg.step, o, bounds)
    np.testing.assert_array_equal(skip, full)
    # the one-thread kernel (batches under 32) gives the threaded kernel's ranges, bit for bit
    from auvlab.envs.kernels import _sonar_serial

    serial = np.empty_like(ref)
    _sonar_serial(eta, sonar.beams, bathy.depth, bathy.x0, bathy.y0, bathy.dx, bathy.dy,
                  cyl.center, cyl.radius, sonar.cfg.max_range, sonar.cfg.step,
                  *seabed_bounds(bathy.depth, bathy.dx, bathy.dy), serial)
    np.testing.assert_array_equal(serial, skip)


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
    vw_meas, diverged = np.zeros((4, 3)), np.ones(4, dtype=bool)
    for kern in env_kernels(make_controller("s-surface").law):
        ctrl = make_controller("s-surface", batch=4)
        e, n, a = eta.copy(), nu.copy(), ua.copy()
        packed = np.stack([s.packed for s in seas])
        kern(ctrl.packed(), ctrl.state.data, params.pack(), packed, n_auvs, e, n, a, ref, noise,
             t0, 0.05, K, 0, *logs, *geo, speed, alt, vw_meas, diverged,
             lane_scratch(4, packed))
        np.testing.assert_array_equal(vw_meas, logs[3][:, -1] + noise[:, -1])
        assert not diverged.any()
        np.testing.assert_allclose(alt, bathy.depth_at(logs[0][..., :2]) - logs[0][..., 2],
                                   rtol=0, atol=1e-9)
        # the speed log is the speed through the water after each sub-step: nu minus the
        # current in body axes, both at the attitude the sub-step ended in
        from auvlab.sim.gnc import Rzyx

        ang = logs[0][..., 3:6]
        R = Rzyx(ang[..., 0], ang[..., 1], ang[..., 2])  # (4, K, 3, 3) body -> NED
        rel = logs[1][..., :3] - np.einsum("...ji,...j->...i", R, logs[3])
        np.testing.assert_allclose(speed, np.linalg.norm(rel, axis=-1), rtol=1e-13, atol=0)
        for env in range(2):
            rows = slice(2 * env, 2 * env + 2)
            c2 = make_controller("s-surface", batch=2)
            st, _ = run_closed_loop(c2, params, seas[env], VehicleState(eta[rows], nu[rows],
                                    ua[rows]), ref[rows], t0=t0[env], n_sub=K,
                                    noise=noise[rows])
            np.testing.assert_allclose(e[rows], st.eta, rtol=0, atol=1e-12)
            np.testing.assert_allclose(n[rows], st.nu, rtol=0, atol=1e-12)


@pytest.mark.parametrize("flow_every", [1, 3])
def test_lane_kernel_is_the_per_vehicle_kernel_bit_for_bit(flow_every: int) -> None:
    """The S-surface env kernel over lanes (``lanes=s_surface_lanes``) gives every state, log,
    controller-state and flag bit of the per-vehicle kernel: 3 environments of 13 AUVs (chunks
    of 16 and a partial one), depth-mode and heading-mode vehicles, a far heading, both
    threaded and one-thread kernels."""
    from auvlab.control.s_surface import s_surface_lanes

    params = Remus100Params.from_config()
    seas = [build_sea(sea_preset("ves"), 30.0, np.random.default_rng(s)) for s in (4, 5, 6)]
    packed = np.stack([s.packed for s in seas])
    n_auvs, K, B = 13, 20, 39
    rng = np.random.default_rng(8)
    eta = np.zeros((B, 6))
    eta[:, :2] = rng.uniform(20.0, 180.0, (B, 2))
    eta[:, 2] = rng.uniform(5.0, 40.0, B)
    eta[:, 3:5] = rng.uniform(-0.2, 0.2, (B, 2))
    eta[:, 5] = rng.uniform(-3.0, 3.0, B)
    eta[7, 5] = 2e6  # beyond the lanes' heading bound: the scalar law
    nu = np.zeros((B, 6))
    nu[:, 0] = rng.uniform(0.5, 2.0, B)
    ua = np.zeros((B, 3))
    ua[:, 2] = rng.uniform(0.0, 1500.0, B)
    ref = pack_reference(B, rng.uniform(0.0, 1500.0, B), theta=rng.uniform(-0.3, 0.3, B),
                         psi_dot=rng.uniform(-0.2, 0.2, B))
    ref[::5, cb.REF_DEPTH_MODE], ref[::5, cb.REF_Z] = 1.0, 25.0
    ref[1::4, cb.REF_HEADING_MODE], ref[1::4, cb.REF_PSI] = 1.0, 1.0
    noise = rng.normal(0.0, 0.02, (B, K, 3))
    t0 = np.array([3.0, 40.0, 700.0])
    bathy = make_bathymetry(TerrainConfig())
    geo = (bathy.depth, np.array([bathy.x0, bathy.y0, bathy.dx, bathy.dy]))
    law = make_controller("s-surface").law
    results = []
    for lanes in (None, s_surface_lanes):
        for kern in env_kernels(law, flow_every, lanes):
            ctrl = make_controller("s-surface", batch=B)
            e, n, a = eta.copy(), nu.copy(), ua.copy()
            out = [np.zeros((B, K, 6)), np.zeros((B, K, 6)), np.zeros((B, K, 3)),
                   np.zeros((B, K, 3))]
            speed, alt, vw_meas = np.zeros((B, K)), np.zeros((B, K)), np.zeros((B, 3))
            diverged = np.ones(B, dtype=bool)
            for _ in range(2):  # a second RL step: the lanes' state carried over
                kern(ctrl.packed(), ctrl.state.data, params.pack(), packed, n_auvs, e, n, a,
                     ref, noise, t0, 0.05, K, 0, *out, *geo, speed, alt, vw_meas, diverged,
                     lane_scratch(B, packed))
            results.append([e, n, a, *out, speed, alt, vw_meas, diverged, ctrl.state.data])
    for other in results[1:]:
        for x, y in zip(results[0], other, strict=True):
            assert x.tobytes() == y.tobytes()
    assert not results[0][-2].any()


@pytest.mark.parametrize("cls", ["data-collection", "target-tracking"])
@pytest.mark.parametrize("noise", [True, False])
def test_observation_kernel_equals_numpy_assembly(cls: str, noise: bool) -> None:
    """The compiled Eq. (5) assembly equals its numpy reference on the same measurements (USBL
    on, 3 AUVs, ES waves: every block, noise branch and other-AUV ordering is exercised)."""
    from auvlab.envs.vector import DataCollectionVectorEnv, TargetTrackingVectorEnv

    make = DataCollectionVectorEnv if cls == "data-collection" else TargetTrackingVectorEnv
    env = make(num_envs=3, sea="es", n_auvs=3, usbl=True, noise=noise, episode_s=40.0)
    core = env.core
    pairs = []
    fast = core._assemble_numba

    def both(m):  # type: ignore[no-untyped-def]
        a = fast(m)
        pairs.append((a, core._assemble_numpy(m)))
        return a

    core._assemble_numba = both
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(12):
        env.step(rng.uniform(-1.0, 1.0, (3, 9)))
    assert len(pairs) >= 13
    for a, b in pairs:
        assert a.dtype == b.dtype == np.float32 and a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=0.0, atol=2e-7)
    core.observation_backend = "numpy"  # the reference really is what the env can run
    obs, *_ = env.step(rng.uniform(-1.0, 1.0, (3, 9)))
    assert np.isfinite(obs).all() and np.abs(obs).max() <= 1.0


_NOISE_VARIANTS = {
    "all": {},
    "biased": {"sensors": {"depth": {"bias": 0.37}, "imu": {"gyro_bias": (0.01, -0.02, 0.003)},
                           "adcp": {"bias": (0.1, -0.05, 0.02)}}},
    "quiet": {"noise": False},
    "imu_off": {"sensors": {"imu": {"noiseless": True}}},
    "sonar_off": {"sensors": {"sonar": {"noiseless": True}}},
    "depth_off": {"sensors": {"depth": {"noiseless": True}, "adcp": {"noiseless": True}}},
}


@pytest.mark.parametrize("cls", ["data-collection", "target-tracking"])
@pytest.mark.parametrize("variant", sorted(_NOISE_VARIANTS))
def test_few_vehicle_observation_equals_the_general_path(cls: str, variant: str) -> None:
    """``observe_few`` (draws, measurement noise, sonar and assembly in one call, used below
    OBSERVE_FEW_BELOW vehicles without USBL) gives the general path's observations and
    generator states byte for byte: every sensor's noise on and off, both tasks (the tracked
    target broadcast as every AUV's goal), 3 AUVs, and resets of some environments only."""
    import auvlab.envs.core as core_mod
    from auvlab.envs.vector import DataCollectionVectorEnv, TargetTrackingVectorEnv

    make = DataCollectionVectorEnv if cls == "data-collection" else TargetTrackingVectorEnv
    kw = _NOISE_VARIANTS[variant]

    def run(few: bool) -> list[np.ndarray]:
        env = make(num_envs=3, sea="es", n_auvs=3, episode_s=6.0, **kw)
        if not few:
            env.core.observe_few_path = False
        calls = []
        kern = core_mod.observe_few
        core_mod.observe_few = lambda *a: calls.append(1) or kern(*a)
        try:
            obs, _ = env.reset(seed=11)
            out = [obs]
            rng = np.random.default_rng(2)
            for i in range(14):  # episodes of 6 steps: the VectorEnv resets all, then rows
                a = rng.uniform(-1.0, 1.0, (3, 9))
                if i == 3:
                    env.core.reset([1], [np.random.default_rng(5)])
                out.append(env.step(a)[0])
            out.extend(np.frombuffer(g.bit_generator.state["state"]["state"].to_bytes(
                16, "little"), np.uint8) for g in env.core.rngs)
        finally:
            core_mod.observe_few = kern
        assert bool(calls) is few
        return out

    for a, b in zip(run(True), run(False), strict=True):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_seabed_lookup_multiplies_only_where_that_is_the_division() -> None:
    """The lookups multiply by 1/dx when dx is a power of two (the grids' 2 m), which gives the
    division's bits; any other spacing divides."""
    from auvlab.envs.kernels import _exact_inverse, bilinear_depth

    assert _exact_inverse(2.0) == 0.5 and _exact_inverse(0.25) == 4.0
    assert _exact_inverse(3.0) == 0.0 and _exact_inverse(0.1) == 0.0
    rng = np.random.default_rng(0)
    v = rng.uniform(-1e3, 1e3, 10_000)
    for d in (2.0, 0.5, 1024.0):
        np.testing.assert_array_equal(v * _exact_inverse(d), v / d)
    depth = rng.uniform(30.0, 60.0, (40, 30))
    for d in (2.0, 3.0):
        inv = _exact_inverse(d)
        for x, y in rng.uniform(-20.0, 130.0, (500, 2)):
            assert bilinear_depth(depth, 1.0, -2.0, d, d, x, y, inv, inv) == bilinear_depth(
                depth, 1.0, -2.0, d, d, x, y)


def _looked_up(s, ray, depth, x0, y0, dx, inv):  # type: ignore[no-untyped-def]
    """Clearance (ray depth - seabed depth) at ``s`` along ``ray`` = (ox, oy, oz, ex, ey, ez) by
    a plain seabed lookup, as the sonar computed it before ``halve_echo``."""
    from auvlab.envs.kernels import bilinear_depth

    ox, oy, oz, ex, ey, ez = ray
    return oz + s * ez - bilinear_depth(depth, x0, y0, dx, dx, ox + s * ex, oy + s * ey, inv, inv)


def _echo_brackets(depth, x0, y0, dx, n, rng):  # type: ignore[no-untyped-def]
    """Rays from random poses over and off the grid, each with its first 1 m bracket of the
    seabed (the march without skipping, by plain lookups): (lo, hi, ox, oy, oz, dx, dy, dz)."""
    from auvlab.envs.kernels import _exact_inverse

    inv = _exact_inverse(dx)
    nx, ny = depth.shape
    rows = []
    while len(rows) < n:
        o = np.array([rng.uniform(x0 - 30.0, x0 + dx * nx + 30.0),
                      rng.uniform(y0 - 30.0, y0 + dx * ny + 30.0), rng.uniform(0.0, depth.min())])
        d = rng.normal(0.0, 1.0, 3)
        d[2] = abs(d[2]) + 0.05 * rng.random()  # down, some of them nearly level
        d /= np.linalg.norm(d)
        for k in range(1, 120):
            s = float(k)
            if _looked_up(s, (*o, *d), depth, x0, y0, dx, inv) >= 0.0:
                rows.append((s - 1.0, s, *o, *d))
                break
    return np.array(rows), inv


def _bisect_by_lookups(row, depth, x0, y0, dx, inv):  # type: ignore[no-untyped-def]
    """The sonar's 24 halvings as they were: a seabed lookup at every midpoint."""
    lo, hi, *ray = (float(v) for v in row)
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        if _looked_up(mid, ray, depth, x0, y0, dx, inv) >= 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


_GRIDS = {  # (depth, x0, y0, spacing): the shipped terrains, a rough grid far from the origin
    "data-collection": lambda rng: (make_bathymetry(TerrainConfig()), None),
    "tracking": lambda rng: (make_bathymetry(TRACKING_TERRAIN), None),
    "rough-3m": lambda rng: (None, (rng.uniform(30.0, 60.0, (30, 40)), 1.0e4, -2.0e4, 3.0)),
}


@pytest.mark.parametrize("grid", sorted(_GRIDS))
def test_sonar_halvings_by_cell_polynomial_are_the_lookups_bit_for_bit(grid: str) -> None:
    """``halve_echo`` decides most halvings from the seabed cell's quadratic or its root, not a
    lookup: its ranges have the bytes of 24 looked-up halvings, and of its own lookup-only
    mode (``margin=inf``). A wrong coefficient, root band or certificate fails here."""
    from auvlab.envs.kernels import _SIGN_MARGIN, _cell_polynomial, halve_echo

    rng = np.random.default_rng(7)
    bathy, raw = _GRIDS[grid](rng)
    depth, x0, y0, dx = raw if raw else (bathy.depth, bathy.x0, bathy.y0, bathy.dx)
    rows, inv = _echo_brackets(depth, x0, y0, dx, 1500, rng)
    in_cell = 0
    for row in rows:
        args = (*row, depth, x0, y0, dx, dx, inv, inv)
        ref = _bisect_by_lookups(row, depth, x0, y0, dx, inv)
        assert halve_echo(*args, _SIGN_MARGIN) == ref and halve_echo(*args, np.inf) == ref, row
        in_cell += _cell_polynomial(*row, depth, x0, y0, dx, dx, inv, inv)[0]
    assert in_cell > 0.3 * len(rows)  # the polynomial path is taken, not only the lookups


def _extreme_brackets():  # type: ignore[no-untyped-def]
    """(lo, hi, ox, oy, oz, dx_ray, dy_ray, dz_ray, depth, x0, y0, spacing) cases a review
    found where an earlier halve_echo differed from the lookups: a cell polynomial that
    overflows (spacing 2^-520 and 1e-157), subnormal depths (the margin underflowed), and a
    direction of norm 1e9 far from the origin (the margin assumed unit beams)."""
    import math

    out = []
    for d in (2.0**-520, 1e-157):
        e = math.sqrt(1.0 - 0.72)
        out.append((0.05 * d / 0.6, 0.45 * d / 0.6, 0.25 * d, 0.25 * d, 0.75, 0.6, 0.6, e,
                    np.array([[1.0, 1.0], [1.0, 0.0]]), 0.0, 0.0, d))
    rng = np.random.default_rng(3)
    for _ in range(100):
        depth = rng.integers(1000, 3000, (2, 2)).astype(float) * 5e-324
        out.append((0.0, 4000 * 5e-324, float(rng.random()), float(rng.random()), 0.0, 0.0, 0.0,
                    1.0, depth, 0.0, 0.0, 1.0))
    depth = np.array([[3.0] * 2, [2.0] * 2, [1.0] * 2, [0.0] * 2])
    for k in range(200):
        out.append(((1e9 + 1.2) / 1e9, (1e9 + 1.8) / 1e9, 0.0, 0.5, 1.5 + k * 3.3e-8, 1e9, 0.0,
                    0.0, depth, 1e9, 0.0, 1.0))
    return out


def test_sonar_halvings_bit_for_bit_on_extreme_grids() -> None:
    """Overflowing polynomials, subnormal depths and non-unit directions: ``halve_echo`` still
    gives the looked-up halvings' bytes (there it falls back to the lookups or widens its
    margin), with the default margin and with ``margin=inf``."""
    from auvlab.envs.kernels import _SIGN_MARGIN, _exact_inverse, halve_echo

    n_bracketed = 0
    for lo, hi, ox, oy, oz, ex, ey, ez, depth, x0, y0, d in _extreme_brackets():
        inv = _exact_inverse(d)
        ray = (ox, oy, oz, ex, ey, ez)
        if not (_looked_up(lo, ray, depth, x0, y0, d, inv) < 0.0
                <= _looked_up(hi, ray, depth, x0, y0, d, inv)):
            continue
        n_bracketed += 1
        row = np.array([lo, hi, ox, oy, oz, ex, ey, ez])
        ref = _bisect_by_lookups(row, depth, x0, y0, d, inv)
        args = (lo, hi, ox, oy, oz, ex, ey, ez, depth, x0, y0, d, d, inv, inv)
        assert halve_echo(*args, _SIGN_MARGIN) == ref and halve_echo(*args, np.inf) == ref, args
    assert n_bracketed > 100


def test_cell_polynomial_matches_the_lookup_to_rounding() -> None:
    """Inside one cell the polynomial and the lookup differ by rounding only: over random rays
    and points of three grids the difference stays 1,000 times below the margin that lets the
    polynomial's sign stand in for the lookup's."""
    from auvlab.envs.kernels import _SIGN_MARGIN, _cell_polynomial

    rng = np.random.default_rng(8)
    worst = 0.0
    for grid in sorted(_GRIDS):
        bathy, raw = _GRIDS[grid](rng)
        depth, x0, y0, dx = raw if raw else (bathy.depth, bathy.x0, bathy.y0, bathy.dx)
        rows, inv = _echo_brackets(depth, x0, y0, dx, 400, rng)
        for lo, hi, *ray in rows:
            ok, c0, c1, c2, scale = _cell_polynomial(lo, hi, *ray, depth, x0, y0, dx, dx, inv,
                                                     inv)
            if not ok:
                continue
            for s in rng.uniform(lo, hi, 8):
                look = _looked_up(s, ray, depth, x0, y0, dx, inv)
                u = s - lo
                worst = max(worst, abs(c0 + u * (c1 + u * c2) - look) / (_SIGN_MARGIN * scale))
    assert 0.0 < worst < 1e-3


@pytest.mark.parametrize("spacing", [2.0, 3.0])  # multiply by 1/dx, and divide
def test_sonar_bisection_resolves_the_echo_to_a_step_over_2_to_the_25(spacing: float) -> None:
    """Over a flat seabed the first echo of a beam going down at bz is at (D - z) / bz exactly.
    The march brackets it within one ``step``, and the 24 halvings that follow leave the reported
    midpoint within step / 2^25 of it: fewer halvings, or a lost bracket, fail here."""
    from auvlab.envs.kernels import _sonar_parallel, _sonar_serial, seabed_bounds

    sonar = Sonar(SonarConfig(noiseless=True))
    depth = np.full((60, 60), 40.0)
    rng = np.random.default_rng(2)
    n = 64
    eta = np.zeros((n, 6))
    eta[:, :2] = rng.uniform(20.0, 80.0, (n, 2))
    eta[:, 2] = rng.uniform(5.0, 35.0, n)
    eta[:, 5] = rng.uniform(-3.0, 3.0, n)  # heading turns the fan, not its depression
    bz = sonar.beams[:, 2]
    exact = (40.0 - eta[:, 2:3]) / np.where(bz > 0.0, bz, np.nan)
    hit = exact <= sonar.cfg.max_range
    assert hit.sum() > 3 * n
    for kern in (_sonar_parallel, _sonar_serial):
        out = np.empty((n, sonar.n_beams))
        kern(eta, sonar.beams, depth, 0.0, 0.0, spacing, spacing, np.zeros((0, 2)), np.zeros(0),
             sonar.cfg.max_range, sonar.cfg.step, *seabed_bounds(depth, spacing, spacing), out)
        err = np.abs(out[hit] - exact[hit])
        assert err.max() <= sonar.cfg.step / 2**25 + 1e-12
        np.testing.assert_array_equal(out[~hit], sonar.cfg.max_range)  # no echo


def test_reference_kernel_equals_numpy_references() -> None:
    """Actions in and out of [-1, 1], NaN and ±inf, hovering AUVs far from, near and exactly on
    their hold points: the compiled references have the numpy version's bytes.
    (``hold`` and ``eta`` are set directly: this compares the two functions, not a run.)"""
    from auvlab.envs.vector import DataCollectionVectorEnv

    core = DataCollectionVectorEnv(num_envs=50, n_auvs=3).core
    rng = np.random.default_rng(3)
    partial = 0
    for trial in range(20):
        action = rng.uniform(-1.5, 1.5, (50, 3, 3))
        action.reshape(-1)[rng.integers(0, action.size, 20)] = rng.choice(
            [np.nan, np.inf, -np.inf, 0.0, -0.0, 1.0, -1.0], 20)
        hovering = rng.random((50, 3)) < (0.0 if trial == 0 else 0.4)
        core.eta = rng.normal(0.0, 30.0, core.eta.shape)
        core.hold = core.eta[:, :3].reshape(50, 3, 3) + rng.normal(0.0, 9.0, (50, 3, 3))
        core.hold.reshape(-1, 3)[::7, :2] = core.eta[::7, :2]  # on the hold point: heading kept
        ref = core._references_numpy(action, hovering)
        assert_libm_bits(core.references(action, hovering), ref)  # atan2, hypot
        rpm = ref[hovering.reshape(-1), 2]
        partial += int(((rpm > 0.0) & (rpm < core.opts.station.rpm_max)).sum())
    assert partial > 100  # station rpm between its bounds: the distance's bits count


@pytest.mark.parametrize("n_auvs", [1, 2, 5, 16])
def test_usv_kernel_equals_usv_step(n_auvs: int) -> None:
    """The compiled USV move has :func:`~auvlab.sim.sensors.usbl.usv_step`'s bytes, farther
    than one step's reach, within it, and exactly on the centroid."""
    from auvlab.envs.kernels import usv_follow
    from auvlab.sim.sensors.usbl import usv_step

    rng = np.random.default_rng(n_auvs)
    log = rng.normal(0.0, 200.0, (400, n_auvs, 20, 6))
    end = log[:, :, -1, :3]  # a view, as the environment passes it
    usv = end[:, :, :2].mean(axis=1) + rng.normal(0.0, 3.0, (400, 2)) * rng.integers(0, 3, (400, 1))
    out = np.empty_like(usv)
    usv_follow(usv, end, 2.5 * 1.0, out)
    assert out.tobytes() == usv_step(usv, end, 1.0, 2.5).tobytes()


@pytest.mark.parametrize("limits", [
    {},  # the defaults: seabed contact and collisions
    {"seabed": False, "collision": False},
    {"outside_m": 0.0, "surface": True},
    {"outside_m": 25.0, "surface": True, "seabed_contact_m": 2.0},
])
def test_limit_kernel_equals_numpy_limits(limits: dict) -> None:
    """Sub-steps on both sides of every bound (the seabed contact altitude, the outside box,
    the surface), NaN positions and altitudes, diverged and colliding AUVs: the compiled limits
    give the numpy version's terminations, reasons (same names, same order) and culprits."""
    from auvlab.envs.vector import TargetTrackingVectorEnv

    core = TargetTrackingVectorEnv(num_envs=60, n_auvs=3, limits=limits).core
    rng = np.random.default_rng(len(limits))
    ax, ay = core._area()
    m, c = core.opts.limits.outside_m or 0.0, core.opts.limits.seabed_contact_m
    eps = 1e-9
    hits = np.zeros((60, 3), dtype=int)
    for _ in range(10):
        log = np.empty((60, 3, 20, 6))  # inside every bound, then a few samples on them
        log[..., 0] = rng.uniform(10.0, ax - 10.0, (60, 3, 20))
        log[..., 1] = rng.uniform(10.0, ay - 10.0, (60, 3, 20))
        log[..., 2] = rng.uniform(1.0, 40.0, (60, 3, 20))
        alt = rng.uniform(c + 1.0, 30.0, (60, 3, 20))
        for a, values in ((log[..., 0], [-m - eps, -m, ax + m, ax + m + eps]),
                          (log[..., 1], [-m - eps, -m + eps, ay + m, ay + m + eps]),
                          (log[..., 2], [-eps, -0.0, 0.0]), (alt, [c - eps, c, c + eps]),
                          (log[..., 0], [np.nan]), (alt, [np.nan])):
            a[rng.integers(0, 60, 8), rng.integers(0, 3, 8), rng.integers(0, 20, 8)] = (
                rng.choice(values, 8))  # (a is a view of log or alt: written through)
        pos = log[..., :3]  # a view, as the environment passes it
        diverged = rng.random((60, 3)) < 0.03
        contact = rng.random((60, 3)) < 0.05
        got, ref = core._limits(pos, alt, diverged, contact), core._limits_numpy(
            pos, alt, diverged, contact)
        assert got[0].tobytes() == ref[0].tobytes() and got[2].tobytes() == ref[2].tobytes()
        assert list(got[1]) == list(ref[1])
        for k in ref[1]:
            assert got[1][k].tobytes() == ref[1][k].tobytes(), k
        hits += ref[2]
    assert 0 < ref[0].sum() < 60
    assert limits.get("surface") is None or hits.sum() > 30


def test_a_vehicle_that_diverges_ends_its_episode_and_only_its() -> None:
    """The env kernel flags a vehicle whose pose is no longer finite (a NaN velocity here):
    its environment terminates with the 'diverged' reason, its state is reset to finite values,
    and the other environment steps on."""
    from auvlab.envs.vector import DataCollectionVectorEnv

    env = DataCollectionVectorEnv(num_envs=2, sea="es", n_auvs=2)
    env.reset(seed=1)
    env.core.nu[1, 0] = np.nan  # env 0, AUV 1
    r = env.core.step(np.zeros((2, 2, 3)))
    assert r.terminated.tolist() == [True, False]
    assert r.info["terminated_by"]["diverged"].tolist() == [True, False]
    assert np.isfinite(env.core.eta).all() and np.isfinite(env.core.nu).all()
    assert np.isfinite(r.obs).all()


def test_core_reset_rows_and_sensors_are_checked() -> None:
    """Resetting a row twice or a row that does not exist is refused with the rows named; the
    sensors and task constants the kernels' constants were packed from cannot be replaced
    afterwards."""
    from auvlab.envs.vector import DataCollectionVectorEnv

    core = DataCollectionVectorEnv(num_envs=2, sea="calm", n_auvs=1).core
    for rows in ([0, 0], [2], [-1]):
        with pytest.raises(ValueError, match="distinct environment indices"):
            core.reset(rows, [np.random.default_rng(0)] * len(rows))
    with pytest.raises(AttributeError):
        core.sensors = core.sensors  # type: ignore[misc]
    with pytest.raises(AttributeError):
        core.cfg = core.cfg  # type: ignore[misc]


def test_core_seabed_is_the_numpy_lookup_bit_for_bit() -> None:
    """The cores' compiled seabed lookup (used at every reset) gives ``Bathymetry.depth_at``'s
    bits inside and outside the grid, keeps the points' shape, and hands points that are not
    finite to the numpy lookup."""
    from auvlab.envs.vector import DataCollectionVectorEnv, TargetTrackingVectorEnv

    rng = np.random.default_rng(4)
    for cls in (DataCollectionVectorEnv, TargetTrackingVectorEnv):
        core = cls(num_envs=1, sea="calm", n_auvs=1).core
        xy = rng.uniform(-40.0, 260.0, (7, 60, 2))
        xy[0, 0] = core.bathy.x0, core.bathy.y0  # a node, and the far corner
        xy[0, 1] = core.bathy.extent[1], core.bathy.extent[3]
        got, want = core.seabed(xy), core.bathy.depth_at(xy)
        assert got.shape == (7, 60) and got.tobytes() == want.tobytes()
        bad = xy[:2].copy()
        bad[1, 3, 0] = np.nan
        with np.errstate(invalid="ignore"), pytest.raises(IndexError):
            core.seabed(bad)  # the numpy lookup's own answer to NaN (an invalid cell index)
