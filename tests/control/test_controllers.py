"""Controllers: calm-water step response, Delta-u, input validation, numba == numpy loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvlab.control import CONTROLLERS, make_controller, pack_reference
from auvlab.control.closed_loop import draw_adcp_noise, run_closed_loop, run_closed_loop_reference
from auvlab.control.metrics import channel_metrics, oscillation_index
from auvlab.control.s_surface import SSurfaceConfig
from auvlab.errors import ConfigError
from auvlab.sim.sea.currents import CurrentConfig
from auvlab.sim.sea.states import SeaConfig, build_sea, sea_preset
from auvlab.sim.vehicle.params import Remus100Params
from auvlab.sim.vehicle.remus100 import VehicleState

PARAMS = Remus100Params.from_config()
DT = PARAMS.config.dt
# Oscillation threshold: a damped step response crosses zero (with hysteresis 0.1 m / 1 deg) at
# most about once per reference change, i.e. <= 0.75 /min over the 80-s window; a limit cycle of
# period P gives 120/P /min (the demo's 5.6-s depth cycle: ~21 /min). 3 /min separates the two.
OSC_MAX = 3.0


def _start(z0: float = 10.0) -> VehicleState:
    eta = np.zeros((1, 6))
    eta[0, 2] = z0
    nu = np.zeros((1, 6))
    nu[0, 0] = 2.0
    return VehicleState(eta, nu, np.array([[0.0, 0.0, 1200.0]]))


def _run(ctrl, sea, state, ref, seconds, t0=0.0):  # type: ignore[no-untyped-def]
    return run_closed_loop(ctrl, PARAMS, sea, state, ref, t0, int(seconds / DT), log=True)


def test_s_surface_calm_step_settles_without_limit_cycle() -> None:
    sea = build_sea(sea_preset("calm"), depth=40.0)
    ctrl = make_controller("s-surface")
    state, _ = _run(ctrl, sea, _start(), pack_reference(1, 1200.0, z=10.0, psi=0.0), 30.0)
    ref = pack_reference(1, 1200.0, z=15.0, psi=math.radians(45.0))
    _, log = _run(ctrl, sea, state, ref, 80.0, t0=30.0)
    z = log.eta[0, :, 2]
    psi = np.degrees(log.eta[0, :, 5])
    t = log.t
    zm = channel_metrics(t, np.full_like(z, 15.0), z, log.u_command[0, :, 1], math.radians(15))
    pm = channel_metrics(t, np.full_like(psi, 45.0), psi, log.u_command[0, :, 0],
                         math.radians(15), angle=True, band=1.0)
    last = t > t[-1] - 20.0
    assert np.ptp(z[last]) < 0.02 and abs(z[-1] - 15.0) < 0.05
    assert np.ptp(psi[last]) < 0.2 and abs(psi[-1] - 45.0) < 0.5
    assert np.ptp(np.degrees(log.eta[0, last, 4])) < 0.2  # no pitch limit cycle (demo: +-21 deg)
    assert zm["oscillation_index"] < OSC_MAX and pm["oscillation_index"] < OSC_MAX
    assert zm["saturation"] < 0.10 and pm["saturation"] < 0.10


def test_delta_u_reduces_error_under_steady_current() -> None:
    sea = build_sea(SeaConfig(preset="calm", current=CurrentConfig(speed=1.0)), depth=40.0)
    errs = {}
    for du in (True, False):
        ctrl = make_controller("s-surface", SSurfaceConfig(delta_u=du))
        state, _ = _run(ctrl, sea, _start(), pack_reference(1, 1200.0, z=10.0, psi=0.0), 20.0)
        ref = pack_reference(1, 1200.0, z=16.0, psi=math.radians(90.0))
        _, log = _run(ctrl, sea, state, ref, 60.0, t0=20.0)
        ez = 16.0 - log.eta[0, :, 2]
        ep = np.degrees(np.angle(np.exp(1j * (math.radians(90.0) - log.eta[0, :, 5]))))
        errs[du] = (float(np.sqrt(np.mean(ez**2))), float(np.sqrt(np.mean(ep**2))))
    assert errs[True][0] + errs[True][1] / 10.0 < errs[False][0] + errs[False][1] / 10.0, errs


def test_nan_reference_and_bad_gains_raise() -> None:
    with pytest.raises(ConfigError, match="finite"):
        pack_reference(1, 1200.0, theta=float("nan"), psi_dot=0.0)
    ctrl = make_controller("s-surface")
    ref = pack_reference(1, 1200.0, theta=0.0, psi_dot=0.0)
    ref[0, 1] = np.nan
    st = _start()
    with pytest.raises(ConfigError, match="finite"):
        ctrl(st.eta, st.nu, st.u_actual, ref)
    with pytest.raises(ConfigError, match="zeta1"):
        make_controller("s-surface", yaw={"zeta1": -1.0, "zeta2": 1.0, "e_scale": 0.5,
                                          "e_dot_scale": 0.26})
    with pytest.raises(ConfigError, match="kp"):
        make_controller("pid", depth={"kp": 1e3, "ki": 0.0, "kd": 0.1})
    with pytest.raises(ConfigError, match="unknown controller"):
        make_controller("lqr")


@pytest.mark.parametrize("name", ["s-surface", "pid", "pvs"])
def test_numba_closed_loop_equals_numpy(name: str) -> None:
    sea = build_sea(sea_preset("es"), depth=40.0, rng=np.random.default_rng(3))
    st = VehicleState(np.array([[0.0, 0.0, 10.0, 0.0, 0.0, 0.3], [5.0, 2.0, 8.0, 0.0, 0.05, -1.0]]),
                      np.array([[1.8, 0.0, 0.0, 0.0, 0.0, 0.0], [1.5, 0.1, 0.0, 0.0, 0.0, 0.0]]),
                      np.array([[0.0, 0.0, 1000.0], [0.0, 0.0, 1200.0]]))
    ref = pack_reference(2, 1300.0, theta=np.array([-0.1, 0.15]), psi_dot=np.array([0.1, -0.2]))
    noise = draw_adcp_noise(np.random.default_rng(1), 2, 40, 0.05)
    a, b = make_controller(name, batch=2), make_controller(name, batch=2)
    s1, l1 = run_closed_loop(a, PARAMS, sea, st, ref, 5.0, 40, noise=noise, log=True)
    s2, l2 = run_closed_loop_reference(b, PARAMS, sea, st, ref, 5.0, 40, noise=noise)
    assert l1 is not None
    # the kernels' water velocity is a float32 sum, ~1e-6 m/s off the reference's float64 one
    # (auvlab.sim.sea.kernels); over these 2 s that moves commands and states by <= 5.3e-8
    np.testing.assert_allclose(l1.u_command, l2.u_command, atol=5e-7)
    np.testing.assert_allclose(s1.eta, s2.eta, atol=5e-7)
    np.testing.assert_allclose(s1.nu, s2.nu, atol=5e-7)
    np.testing.assert_allclose(a.state.data, b.state.data, atol=5e-7)


def test_batch_call_matches_law_and_reset() -> None:
    ctrl = make_controller("pvs", batch=1)
    st = _start()
    ref = pack_reference(1, 1200.0, z=12.0, psi=0.5)
    u1 = ctrl(st.eta, st.nu, st.u_actual, ref)
    ctrl.reset()
    u2 = ctrl(st.eta, st.nu, st.u_actual, ref)
    np.testing.assert_array_equal(u1, u2)
    assert set(CONTROLLERS) >= {"s-surface", "pid", "pvs", "ideal"}


def test_same_float_is_bitwise() -> None:
    from auvlab.control.base import same_float

    assert same_float(1.5, 1.5) and same_float(-0.0, -0.0)
    assert not same_float(0.0, -0.0) and not same_float(math.nan, math.nan)
    assert not same_float(1.0, math.nextafter(1.0, 2.0))


def test_s_surface_memo_of_sin_theta_d_is_exact() -> None:
    """The pitch mode's memoised sin(theta_d) leaves the law's commands and state row those of
    a law that recomputes it every call: references held, changed, and +0.0 / -0.0."""
    from auvlab.control.s_surface import CS_TH_KEY, s_surface_law

    ctrl = make_controller("s-surface", batch=1)
    st = _start()
    eta, nu, ua = st.eta[0].copy(), st.nu[0].copy(), st.u_actual[0].copy()
    vw = np.array([0.2, -0.1, 0.05])
    kept, fresh = ctrl.state.data[0].copy(), ctrl.state.data[0].copy()
    for theta in (0.1, 0.1, 0.1, -0.2, -0.2, 0.0, -0.0, -0.0, 0.0, 0.3, 0.1):
        ref = pack_reference(1, 1200.0, theta=theta, psi_dot=0.05)[0]
        u_kept, u_fresh = np.empty(3), np.empty(3)
        s_surface_law(ctrl._cp, kept, eta, nu, ua, ref, vw, 0.05, u_kept)
        fresh[CS_TH_KEY] = math.nan  # forget the memo
        s_surface_law(ctrl._cp, fresh, eta, nu, ua, ref, vw, 0.05, u_fresh)
        assert u_kept.tobytes() == u_fresh.tobytes()
        assert kept.tobytes() == fresh.tobytes(), theta


def test_ideal_moves_within_limits() -> None:
    ideal = make_controller("ideal")
    eta, nu = np.zeros((1, 6)), np.zeros((1, 6))
    ref = pack_reference(1, 1525.0, theta=-0.2, psi_dot=1.0)
    eta2, nu2 = ideal.step(eta, nu, ref, 0.05, 20)
    assert nu2[0, 0] == pytest.approx(2.3)
    assert nu2[0, 5] == pytest.approx(math.radians(15.0))
    assert np.hypot(eta2[0, 0], eta2[0, 1]) <= 2.3 * 1.0 + 1e-9
    assert eta2[0, 2] > 0.0  # nose down -> deeper


def test_oscillation_index_counts_limit_cycle() -> None:
    t = np.arange(0, 80, DT)
    assert oscillation_index(0.5 * np.sin(2 * np.pi * t / 5.6), DT, 0.1) == pytest.approx(
        120 / 5.6, rel=0.1)
    assert oscillation_index(np.exp(-t / 5.0), DT, 0.1) == 0.0
