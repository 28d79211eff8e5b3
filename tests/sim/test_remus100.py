"""REMUS 100 model: fidelity to PVS (golden data), sanity, and the two backends held equal."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numba import njit

from auvlab.config import validate
from auvlab.errors import ConfigError
from auvlab.sim.vehicle import kernels
from auvlab.sim.vehicle.params import PACKED_FIELDS, Remus100Params, VehicleConfig, packed_index
from auvlab.sim.vehicle.remus100 import VehicleState, step

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden"
CASES = sorted(p.stem for p in GOLDEN.glob("*.npz"))
BACKENDS = ("numpy", "numba")
PVS = Remus100Params(config=VehicleConfig.pvs_exact())
DEFAULT = Remus100Params()


def load(case: str) -> dict[str, np.ndarray]:
    with np.load(GOLDEN / f"{case}.npz") as d:
        return {k: d[k] for k in d.files}


def water(d: dict[str, np.ndarray]) -> np.ndarray:
    V, beta = float(d["V_c"]), float(d["beta_c"])
    return np.array([V * np.cos(beta), V * np.sin(beta), 0.0])


def rel_err(a: np.ndarray, ref: np.ndarray, trajectory: np.ndarray) -> float:
    """Largest error relative to each component's magnitude over the golden trajectory.

    Components that PVS keeps at exactly zero or at rounding level (e.g. roll with no roll
    excitation) are measured against a floor of 1e-6 of their unit (m, rad, m/s, rad/s, rpm).
    """
    scale = np.maximum(np.abs(trajectory).max(axis=0), 1e-6)
    return float(np.max(np.abs(a - ref) / scale))


def test_golden_data_present() -> None:
    assert len(CASES) >= 4
    d = load(CASES[0])
    assert d["eta"].shape == (1201, 6) and d["u_control"].shape == (1200, 3)
    assert float(d["dt"]) == 0.05


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", CASES)
def test_each_euler_step_matches_pvs(case: str, backend: str) -> None:
    d = load(case)
    N = d["u_control"].shape[0]
    s = VehicleState(d["eta"][:-1], d["nu"][:-1], d["u_actual"][:-1])
    out = step(PVS, s, d["u_control"], np.broadcast_to(water(d), (N, 3)), backend=backend,
               dt=float(d["dt"]))
    for name, got in (("eta", out.eta), ("nu", out.nu), ("u_actual", out.u_actual)):
        assert rel_err(got, d[name][1:], d[name]) <= 1e-9, name


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", CASES)
def test_60s_rollout_matches_pvs(case: str, backend: str) -> None:
    d = load(case)
    vw = water(d)
    s = VehicleState(d["eta"][:1], d["nu"][:1], d["u_actual"][:1])
    worst = 0.0
    for k in range(d["u_control"].shape[0]):
        s = step(PVS, s, d["u_control"][k], vw, backend=backend)
        for name, got in (("eta", s.eta), ("nu", s.nu), ("u_actual", s.u_actual)):
            worst = max(worst, rel_err(got[0], d[name][k + 1], d[name]))
    assert worst <= 1e-6


@pytest.mark.parametrize("config", [VehicleConfig.pvs_exact(), VehicleConfig()],
                         ids=["pvs", "default"])
def test_still_water_top_speed(config: VehicleConfig) -> None:
    # The issue asks for 2.3-2.5 m/s; PVS's own model settles at 2.554 m/s at 1525 rpm (its
    # docstring quotes 2.5, the paper 2.3), and auvlab keeps PVS's coefficients, so the bound
    # checked is 2.3-2.6 with the PVS value pinned.
    p = Remus100Params(config=config)
    s = step(p, VehicleState.zeros(1, depth=20.0), [0.0, 0.0, 1525.0], n_sub=2400)
    U = float(np.linalg.norm(s.nu[0, :3]))
    assert 2.3 <= U <= 2.6
    assert U == pytest.approx(2.5536, abs=2e-3)


@pytest.mark.parametrize("frame", ["pvs", "full"])
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_propeller_off_vehicle_drifts_with_the_current(frame: str, integrator: str) -> None:
    p = Remus100Params(config=VehicleConfig(current_frame=frame, integrator=integrator))
    vw = np.array([[0.5, 0.0, 0.0], [0.0, -1.0, 0.0], [0.6, 0.8, 0.0], [-2.0, 1.0, 0.0]])
    if frame == "full":
        vw = np.vstack([vw, [[0.3, 0.2, 0.1]]])
    B = len(vw)
    eta = np.zeros((B, 6))
    eta[:, 2] = 30.0
    eta[:, 5] = np.linspace(-2.0, 2.0, B)
    s = VehicleState.create(eta)
    s = step(p, s, np.zeros((B, 3)), vw, n_sub=6000)  # 300 s
    from auvlab.sim.gnc import Rzyx

    R = Rzyx(s.eta[:, 3], s.eta[:, 4], s.eta[:, 5])
    v_ned = np.einsum("bij,bj->bi", R, s.nu[:, :3])
    np.testing.assert_allclose(v_ned, vw, atol=2e-3)
    np.testing.assert_allclose(s.nu[:, 3:], 0.0, atol=1e-6)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_no_nan_over_1e5_random_commands_in_4ms_currents(integrator: str) -> None:
    rng = np.random.default_rng(7)
    p = Remus100Params(config=VehicleConfig(integrator=integrator))
    B, N = 200, 500  # 10^5 random commands, 25 s each vehicle
    heading = rng.uniform(-np.pi, np.pi, B)
    vw = np.column_stack([4.0 * np.cos(heading), 4.0 * np.sin(heading), np.zeros(B)])
    s = VehicleState.zeros(B, depth=20.0)
    lo, hi = [-0.6, -0.6, -2500.0], [0.6, 0.6, 2500.0]  # beyond the limits on purpose
    for _ in range(N):
        s = step(p, s, rng.uniform(lo, hi, size=(B, 3)), vw)
        assert np.isfinite(s.eta).all() and np.isfinite(s.nu).all()
    assert np.abs(s.nu[:, :3]).max() < 10.0
    assert np.abs(s.u_actual[:, :2]).max() <= p.delta_max + 1e-12
    assert np.abs(s.u_actual[:, 2]).max() <= p.n_max + 1e-9


@pytest.mark.parametrize("rpm", [0.0, 1000.0])
def test_roll_and_pitch_return_after_a_disturbance(rpm: float) -> None:
    eta = np.zeros((2, 6))
    eta[:, 2] = 20.0
    eta[1, 3:5] = [0.4, 0.25]  # vehicle 1 is knocked to 23 deg roll and 14 deg pitch
    nu = np.zeros((2, 6))
    nu[1, 3:5] = [0.3, -0.2]
    s = VehicleState.create(eta, nu)
    s = step(DEFAULT, s, [0.0, 0.0, rpm], n_sub=1200)  # 60 s
    d_att = s.eta[1, 3:5] - s.eta[0, 3:5]
    assert np.abs(d_att).max() < 0.01 * 0.4
    assert np.abs(s.nu[:, 3:5]).max() < 1e-3


def test_broaching_vehicle_falls_back_and_stays_physical() -> None:
    # nose up 23 deg, rising at full thrust with the stern planes holding it nose-up
    start = VehicleState.create([0, 0, 1.0, 0, 0.4, 0], [2.0, 0, -0.5, 0, 0, 0], [0, 0, 1525])
    cmd = [0.0, -0.26, 1525.0]
    s, z = start, []
    for _ in range(1200):
        s = step(DEFAULT, s, cmd, n_sub=2)
        z.append(s.eta[0, 2])
        assert np.isfinite(s.eta).all() and np.isfinite(s.nu).all()
    assert min(z) > -0.5  # never leaves the water by more than a few hull radii
    assert abs(s.eta[0, 4]) < 1.0 and np.linalg.norm(s.nu[0, :3]) < 3.0
    # PVS has no surface: the same vehicle flies out of the water
    s_pvs = step(PVS, start, cmd, n_sub=2400)
    assert s_pvs.eta[0, 2] < -50.0


def test_vehicle_in_air_falls_and_settles_in_the_water() -> None:
    s = VehicleState.create([0, 0, -2.0, 0, 0, 0])
    s1 = step(DEFAULT, s, [0, 0, 0], n_sub=5)
    assert 0.0 < s1.nu[0, 2] <= 9.81 * 0.25 + 1e-12  # accelerating down, at most g
    s2 = step(DEFAULT, s, [0, 0, 0], n_sub=2000)
    assert s2.eta[0, 2] > DEFAULT.diam / 2 - 1e-3  # fully submerged again (neutral buoyancy)
    assert np.abs(s2.nu[0]).max() < 0.3


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_numba_equals_numpy_over_1e4_steps(integrator: str) -> None:
    rng = np.random.default_rng(3)
    p = Remus100Params(config=VehicleConfig(integrator=integrator, fin_rate_max=1.0))
    B, N = 6, 10_000 if integrator == "euler" else 2_000
    eta = np.zeros((B, 6))
    eta[:, 2] = rng.uniform(5, 30, B)
    eta[:, 3:] = rng.normal(scale=0.2, size=(B, 3))
    s0 = VehicleState.create(eta, rng.normal(scale=0.3, size=(B, 6)))
    vw = np.column_stack([rng.uniform(-2, 2, (B, 2)), rng.uniform(-0.2, 0.2, B)])
    a = b = s0
    for k in range(N):
        if k % 500 == 0:
            uc = rng.uniform([-0.3, -0.1, -200.0], [0.3, 0.1, 1600.0], size=(B, 3))
        a = step(p, a, uc, vw, backend="numpy")
        b = step(p, b, uc, vw, backend="numba")
    for x, y in ((a.eta, b.eta), (a.nu, b.nu), (a.u_actual, b.u_actual)):
        scale = np.maximum(np.abs(x).max(axis=0), 1e-3)
        assert np.max(np.abs(x - y) / scale) <= 1e-10


@pytest.mark.parametrize("backend", BACKENDS)
def test_batch_of_one_equals_batch_of_n(backend: str) -> None:
    rng = np.random.default_rng(5)
    B = 100  # above the numba backend's serial threshold: the threaded kernel runs
    eta = np.zeros((B, 6))
    eta[:, 2] = 10.0 + rng.uniform(0, 10, B)
    s = VehicleState.create(eta, rng.normal(scale=0.2, size=(B, 6)))
    uc = rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 1525.0], size=(B, 3))
    vw = rng.normal(size=(B, 3))
    big = step(DEFAULT, s, uc, vw, n_sub=40, backend=backend)
    for i in (0, 37, 99):
        one = step(DEFAULT, VehicleState(s.eta[i:i + 1], s.nu[i:i + 1], s.u_actual[i:i + 1]),
                   uc[i], vw[i], n_sub=40, backend=backend)
        np.testing.assert_allclose(one.eta[0], big.eta[i], rtol=0, atol=1e-14)
        np.testing.assert_allclose(one.nu[0], big.nu[i], rtol=0, atol=1e-14)
        np.testing.assert_array_equal(one.u_actual[0], big.u_actual[i])


@pytest.mark.parametrize("backend", BACKENDS)
def test_inputs_are_not_mutated(backend: str) -> None:
    s = VehicleState.create([1, 2, 3, 0.1, 0.2, 0.3], [1, 0.1, 0.1, 0.01, 0.01, 0.01], [0, 0, 9])
    uc, vw = np.array([0.1, 0.1, 1000.0]), np.array([0.5, 0.2, 0.0])
    copies = [x.copy() for x in (s.eta, s.nu, s.u_actual, uc, vw)]
    step(DEFAULT, s, uc, vw, n_sub=3, backend=backend)
    for orig, c in zip((s.eta, s.nu, s.u_actual, uc, vw), copies, strict=True):
        np.testing.assert_array_equal(orig, c)


def test_rpm_and_fin_rate_limits() -> None:
    p = Remus100Params(config=VehicleConfig(rpm_rate_max=400.0, fin_rate_max=0.5))
    s = VehicleState.zeros(1, depth=10.0)
    prev = s.u_actual[0].copy()
    for _ in range(40):
        s = step(p, s, [0.26, -0.26, 1525.0])
        d = s.u_actual[0] - prev
        prev = s.u_actual[0].copy()
        assert abs(d[0]) <= 0.5 * 0.05 + 1e-12 and abs(d[1]) <= 0.5 * 0.05 + 1e-12
        assert abs(d[2]) <= 400.0 * 0.05 + 1e-9
    assert s.u_actual[0, 2] == pytest.approx(40 * 400.0 * 0.05)
    # command saturation keeps the actual value inside the limits
    s = step(DEFAULT, VehicleState.zeros(1, 10.0), [1.0, -1.0, 5000.0], n_sub=400)
    assert s.u_actual[0, 0] == pytest.approx(DEFAULT.delta_max)
    assert s.u_actual[0, 2] == pytest.approx(DEFAULT.n_max)


def test_rk4_is_more_accurate_than_euler() -> None:
    s0 = VehicleState.create([0, 0, 20, 0.2, 0.1, 0], [1.5, 0, 0, 0, 0, 0], [0, 0, 1000])
    cmd = [0.2, -0.1, 1200.0]

    def run(integrator: str, dt: float) -> np.ndarray:
        p = Remus100Params(config=VehicleConfig(integrator=integrator, dt=dt))
        return step(p, s0, cmd, n_sub=round(10.0 / dt)).eta[0]

    ref = run("rk4", 0.0025)
    err_rk4 = np.abs(run("rk4", 0.05) - ref).max()
    err_euler = np.abs(run("euler", 0.05) - ref).max()
    assert err_rk4 < 1e-3 and err_rk4 < 0.05 * err_euler


def test_quaternion_property() -> None:
    s = VehicleState.create([[0, 0, 0, 0, 0, 0], [0, 0, 0, 0.1, -0.2, 3.0]])
    q = s.quaternion
    assert q.shape == (2, 4)
    np.testing.assert_allclose(q[0], [1, 0, 0, 0])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)


def test_errors_name_the_field() -> None:
    s = VehicleState.zeros(2)
    with pytest.raises(ConfigError, match="backend.*numba"):
        step(DEFAULT, s, np.zeros((2, 3)), backend="jax")
    with pytest.raises(ConfigError, match="u_control"):
        step(DEFAULT, s, np.zeros((3, 3)))
    with pytest.raises(ConfigError, match="n_sub"):
        step(DEFAULT, s, np.zeros(3), n_sub=0)
    with pytest.raises(ConfigError, match="dt"):
        validate(VehicleConfig, {"dt": 0.5})
    with pytest.raises(ConfigError, match="current_frame"):
        validate(VehicleConfig, {"current_frame": "ned"})
    with pytest.raises(ConfigError, match="vehicle.mass"):
        Remus100Params.from_config(mass=3.0)
    with pytest.raises(ConfigError, match="unknown constant"):
        packed_index("nope")
    with pytest.raises(ConfigError, match="state.nu"):
        VehicleState.create(np.zeros((2, 6)), np.zeros((3, 6)))


def test_packed_layout_and_mass_matrix() -> None:
    p = DEFAULT.pack()
    assert p.shape == (len(PACKED_FIELDS),) and not p.flags.writeable
    assert p[packed_index("n_max")] == 1525.0
    assert DEFAULT.M_RB[0, 0] == pytest.approx(31.03, abs=0.01)  # spheroid mass (PVS)
    np.testing.assert_allclose(DEFAULT.M @ DEFAULT.M_inv, np.eye(6), atol=1e-12)


def test_constants_tuple_is_the_packed_entries_in_its_index_order() -> None:
    """The rates read the packed constants as a tuple (no reference count): the tuple must be
    exactly the packed entries that ``_CONSTANTS`` names, in that order."""
    packed = np.arange(DEFAULT.pack().size) + 0.5  # every entry distinct
    got = kernels._constants(packed)
    assert got == tuple(packed[list(kernels._CONSTANTS)])
    assert len(set(kernels._CONSTANTS)) == len(kernels._CONSTANTS)


@njit(cache=True)
def _closed_loop(p, eta, nu, ua, vw, dt, n):  # type: ignore[no-untyped-def]
    # a toy fused kernel in the way the controller helper will build one: per sub-step,
    # water velocity -> control law -> vehicle sub-step, all compiled
    uc = np.empty(3)
    for i in range(eta.shape[0]):
        for _ in range(n):
            uc[0] = -0.5 * eta[i, 5]
            uc[1] = 0.0
            uc[2] = 1000.0
            kernels.substep(p, eta[i], nu[i], ua[i], uc, vw[i], dt, 0)


def test_substep_is_callable_from_another_kernel() -> None:
    B = 3
    eta = np.zeros((B, 6))
    eta[:, 2] = 15.0
    eta[:, 5] = [0.3, -0.2, 0.1]
    nu, ua, vw = np.zeros((B, 6)), np.zeros((B, 3)), np.full((B, 3), 0.2)
    e, n, a = eta.copy(), nu.copy(), ua.copy()
    _closed_loop(DEFAULT.pack(), e, n, a, vw, 0.05, 50)
    s = VehicleState.create(eta, nu, ua)
    for _ in range(50):
        uc = np.column_stack([-0.5 * s.eta[:, 5], np.zeros(B), np.full(B, 1000.0)])
        s = step(DEFAULT, s, uc, vw, backend="numba")
    np.testing.assert_array_equal(e, s.eta)
    np.testing.assert_array_equal(n, s.nu)
