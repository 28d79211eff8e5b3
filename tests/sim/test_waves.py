"""JONSWAP components, dispersion, Airy velocity and its depth factor (paper Eqs. (2)-(5))."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvlab.errors import ConfigError
from auvlab.sim.sea.waves import (
    WaveConfig,
    WaveField,
    dispersion_residual,
    jonswap,
    make_wave_field,
    solve_dispersion,
    spectrum_m0,
    spreading,
)


def test_jonswap_peak_and_table_i_values() -> None:
    f = np.linspace(0.03, 0.5, 20001)
    s = jonswap(f)
    assert f[np.argmax(s)] == pytest.approx(0.1, abs=2e-4)
    # closed form at the peak: alpha g^2 (2 pi)^-4 f_p^-5 e^{-5/4} gamma
    peak = 0.01 * 9.81**2 / (2 * np.pi) ** 4 / 0.1**5 * np.exp(-1.25) * 3.3
    assert jonswap(np.array([0.1]))[0] == pytest.approx(peak, rel=1e-12)


def test_spreading_normalised() -> None:
    th = np.linspace(-np.pi, np.pi, 200001)
    assert np.trapezoid(spreading(th, 0.3), th) == pytest.approx(1.0, abs=1e-6)
    assert spreading(np.array([0.3 + np.pi / 2 + 0.1]), 0.3)[0] == 0.0


@pytest.mark.parametrize("h", [5.0, 40.0, 500.0])
def test_dispersion_residual(h: float) -> None:
    omega = 2 * np.pi * np.linspace(0.01, 2.0, 500)
    k = solve_dispersion(omega, h)
    assert dispersion_residual(k, omega, h).max() < 1e-10
    assert np.all(k > 0)


def test_dispersion_limits() -> None:
    w = np.array([3.0])
    assert solve_dispersion(w, 1000.0)[0] == pytest.approx(9.0 / 9.81, rel=1e-12)  # deep
    w = np.array([0.01])
    assert solve_dispersion(w, 10.0)[0] == pytest.approx(0.01 / np.sqrt(9.81 * 10), rel=1e-4)


def test_hs_from_components_matches_spectrum() -> None:
    cfg = WaveConfig()
    hs_spec = 4 * np.sqrt(spectrum_m0(cfg))
    assert hs_spec == pytest.approx(5.49, abs=0.02)
    for seed in range(3):
        w = make_wave_field(cfg, 45.0, np.random.default_rng(seed))
        assert w.significant_height() == pytest.approx(hs_spec, rel=0.02)
        assert w.n == 100


def test_hs_from_sampled_elevation() -> None:
    w = make_wave_field(WaveConfig(), 45.0, np.random.default_rng(1))
    rng = np.random.default_rng(2)
    xy = np.column_stack([rng.uniform(-1e4, 1e4, 20000), rng.uniform(-1e4, 1e4, 20000)])
    eta = w.elevation(xy, 3.0)
    assert 4 * eta.std() == pytest.approx(w.significant_height(), rel=0.05)


def test_components_in_bins_and_jittered() -> None:
    cfg = WaveConfig()
    w = make_wave_field(cfg, 45.0, np.random.default_rng(0))
    edges = np.linspace(cfg.f_min, cfg.f_max, cfg.n_freq + 1)
    fb = w.freq.reshape(cfg.n_freq, cfg.n_dir)
    assert np.all(fb >= edges[:-1, None]) and np.all(fb <= edges[1:, None])
    assert np.unique(w.freq).size == w.n  # no shared grid
    assert dispersion_residual(w.k, w.omega, 45.0).max() < 1e-10
    fixed = make_wave_field(cfg.model_copy(update={"jitter": False}), 45.0,
                            np.random.default_rng(0))
    assert np.allclose(fixed.freq.reshape(10, 10), 0.5 * (edges[:-1] + edges[1:])[:, None])


def test_reproducible_by_seed_and_differs_between_seeds() -> None:
    cfg = WaveConfig()
    a = make_wave_field(cfg, 45.0, np.random.default_rng(7))
    b = make_wave_field(cfg, 45.0, np.random.default_rng(7))
    c = make_wave_field(cfg, 45.0, np.random.default_rng(8))
    pos = np.array([[10.0, 20.0, 5.0], [100.0, 50.0, 30.0]])
    assert np.array_equal(a.velocity(pos, 12.0), b.velocity(pos, 12.0))
    assert not np.allclose(a.velocity(pos, 12.0), c.velocity(pos, 12.0))
    fixed = cfg.model_copy(update={"seed": 3})
    d = make_wave_field(fixed, 45.0, np.random.default_rng(1))
    e = make_wave_field(fixed, 45.0, np.random.default_rng(2))
    assert np.array_equal(d.phase, e.phase)


def test_velocity_depth_decay_exact() -> None:
    h = 40.0
    k = solve_dispersion(np.array([2 * np.pi * 0.12]), h)
    w = WaveField(freq=np.array([0.12]), omega=np.array([2 * np.pi * 0.12]), k=k,
                  theta=np.array([0.4]), amp=np.array([1.5]), phase=np.array([0.0]), h=h)
    z = np.linspace(0.0, h, 41)
    pos = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    v = w.velocity(pos, 0.0)  # phase 0: cos = 1
    expected = 1.5 * w.omega[0] * np.cosh(k[0] * (h - z)) / np.sinh(k[0] * h)
    assert np.allclose(np.hypot(v[:, 0], v[:, 1]), expected, rtol=1e-13, atol=0)
    assert np.allclose(v[:, 1] / v[:, 0], np.tan(0.4), rtol=1e-12)
    assert np.all(v[:, 2] == 0.0)
    # clamped outside the water column
    out = w.velocity(np.array([[0.0, 0.0, -3.0], [0.0, 0.0, h + 9.0]]), 0.0)
    assert np.allclose(out, v[[0, -1]], rtol=1e-14)


def test_velocity_multicomponent_depth_factor_and_direction() -> None:
    w = make_wave_field(WaveConfig(mean_direction_deg=90.0), 45.0, np.random.default_rng(0))
    assert np.abs(np.mean(np.cos(w.theta) * w.amp)) < 1e-12  # symmetric about east
    f = w.depth_factor(np.array([0.0, 20.0]))
    assert np.allclose(f[0], 1 / np.tanh(w.k * 45.0), rtol=1e-13)
    assert np.allclose(f[1], np.cosh(w.k * 25.0) / np.sinh(w.k * 45.0), rtol=1e-13)


def test_velocity_rms_matches_samples() -> None:
    w = make_wave_field(WaveConfig(), 40.0, np.random.default_rng(4))
    rng = np.random.default_rng(5)
    n = 20000
    pos = np.column_stack([rng.uniform(-5e3, 5e3, n), rng.uniform(-5e3, 5e3, n), np.full(n, 10.0)])
    v = w.velocity(pos, 0.0)
    assert np.sqrt(np.mean(np.sum(v**2, axis=1))) == pytest.approx(w.velocity_rms(10.0), rel=0.05)


def test_hold_error_bound_holds() -> None:
    w = make_wave_field(WaveConfig(), 45.0, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    p = np.column_stack([rng.uniform(0, 200, 200), rng.uniform(0, 200, 200), np.full(200, 2.0)])
    dt, speed = 0.5, 2.0
    step = np.array([speed * dt, 0.0, 0.0])
    err = np.abs(w.velocity(p + step, 10.0 + dt) - w.velocity(p, 10.0)).max()
    assert err <= w.hold_error_bound(dt, speed)


def test_config_errors() -> None:
    with pytest.raises(ValueError):
        WaveConfig(f_min=0.3, f_max=0.2)
    with pytest.raises(ConfigError, match="seed"):
        make_wave_field(WaveConfig(), 45.0, None)


# --- numba kernels equal the numpy path ---------------------------------------------------------
# The kernels sum in float32 after a float64 phase reduction (auvlab.sim.sea.kernels): within
# 1e-6 of the flow's largest speed (measured ~2e-7 of it), at any t.
def _f32_tol(ref: np.ndarray) -> float:
    return 1e-6 * max(1.0, float(np.abs(ref).max()))


def _sheared_sea(seed: int, n_freq: int = 10, n_dir: int = 10):
    from auvlab.sim.sea.states import SeaConfig, build_sea

    cfg = SeaConfig(waves={"n_freq": n_freq, "n_dir": n_dir, "mean_direction_deg": 25.0},
                    current={"speed": 0.3, "direction_deg": 120.0, "bottom_ratio": 0.4})
    return build_sea(cfg, 43.0, np.random.default_rng(seed))


@pytest.mark.parametrize("seed", [0, 1])
def test_numba_batch_equals_numpy(seed: int) -> None:
    sea = _sheared_sea(seed)
    rng = np.random.default_rng(seed + 10)
    pos = np.column_stack([rng.uniform(-50, 400, 2000), rng.uniform(-50, 400, 2000),
                           rng.uniform(-3.0, 60.0, 2000)])
    # up to a 1000-s episode and beyond: phases reach ~2e3 rad and more (reduced in float64)
    for t in (0.0, 0.05, 17.3, 99.95, 999.95, 5000.0):
        ref = sea.water_velocity(pos, t)
        err = np.abs(sea.water_velocity_fast(pos, t) - ref).max()
        assert 0.0 < err < _f32_tol(ref)  # > 0: the kernel is not the numpy path


def test_numba_batch_equals_numpy_in_ves() -> None:
    """VES (every velocity 2x ES, up to ~6 m/s): the same relative bound."""
    from auvlab.sim.sea.states import build_sea, sea_preset

    sea = build_sea(sea_preset("ves"), 45.0, np.random.default_rng(0))
    rng = np.random.default_rng(5)
    pos = np.column_stack([rng.uniform(-300, 300, 4000), rng.uniform(-300, 300, 4000),
                           rng.uniform(-5.0, 60.0, 4000)])
    for t in (0.0, 999.95):
        ref = sea.water_velocity(pos, t)
        assert np.abs(sea.water_velocity_fast(pos, t) - ref).max() < _f32_tol(ref)


def test_numba_point_propagates_nan() -> None:
    from auvlab.sim.sea.kernels import water_velocity_point, wave_work

    sea = _sheared_sea(0)
    work = wave_work(sea.packed)
    for x, z, t in ((math.nan, 5.0, 1.0), (1.0, math.nan, 1.0), (1.0, 5.0, math.nan)):
        vn, ve, _ = water_velocity_point(sea.packed, x, 2.0, z, t, work)
        assert math.isnan(vn) and math.isnan(ve)


def test_numba_point_equals_numpy_and_odd_sizes() -> None:
    from auvlab.sim.sea.kernels import water_velocity_point, wave_work

    for nf, nd in ((1, 1), (3, 7), (13, 5)):
        sea = _sheared_sea(3, nf, nd)
        p = np.array([[12.0, -7.0, 8.5]])
        ref = sea.water_velocity(p, 4.2)[0]
        got = water_velocity_point(sea.packed, 12.0, -7.0, 8.5, 4.2, wave_work(sea.packed))
        assert np.abs(np.array(got) - ref).max() < _f32_tol(ref)


def test_pack_layout() -> None:
    from auvlab.sim.sea import kernels as K

    sea = _sheared_sea(0)
    w = sea.waves
    n = w.n
    assert sea.packed.shape == (K.packed_size(n),) == (K.HEADER + 4 * n + 2 * n,)
    assert sea.packed[0] == n and sea.packed[1] == sea.h
    assert sea.packed[7] == K.LAYOUT_VERSION
    row = sea.packed[K.HEADER + K.ROW_W * n: K.HEADER + (K.ROW_W + 1) * n]
    assert np.array_equal(row, w.omega / 2)  # halved rows: exact
    f32 = sea.packed[K.HEADER + K.N_ROWS * n:].view(np.float32)
    assert np.array_equal(f32[K.F32_K * n: (K.F32_K + 1) * n], w.k.astype(np.float32))
    work = K.wave_work(sea.packed)
    assert work.dtype == np.float32 and np.array_equal(work[n:], f32[: 4 * n])
    odd = K.pack_sea(*(np.ones(3),) * 8, h=40.0)  # 3 components: 12 float32 values, 6 slots
    assert odd.shape == (K.packed_size(3),) == (8 + 12 + 6,)


def test_few_points_run_serially_with_the_same_bits() -> None:
    """Below SERIAL_BELOW points water_velocity_batch runs on one thread; each point's velocity
    must be the same bits either way (an environment's reset queries its few AUVs)."""
    from auvlab.sim.sea.kernels import water_velocity_batch
    from auvlab.sim.vehicle.remus100 import SERIAL_BELOW

    sea = _sheared_sea(3)
    rng = np.random.default_rng(7)
    n = 4 * SERIAL_BELOW
    pos = np.column_stack([rng.uniform(0, 200, n), rng.uniform(0, 200, n),
                           rng.uniform(0.0, 50.0, n)])
    many = water_velocity_batch(sea.packed, pos, 12.5)  # threaded
    few = np.concatenate([water_velocity_batch(sea.packed, np.ascontiguousarray(pos[i:i + 3]), 12.5)
                          for i in range(0, len(pos), 3)])  # serial, 3 points at a time
    np.testing.assert_array_equal(few, many)


def _newton_whole_array(omega: np.ndarray, h: float, g: float = 9.81) -> np.ndarray:
    """The dispersion solve as it ran before rows: the whole array iterates until every
    element has converged (the bits ``solve_dispersion`` must keep)."""
    w2 = omega**2
    k = (w2 / g) / np.sqrt(np.tanh(w2 * h / g))
    for _ in range(50):
        th = np.tanh(k * h)
        res = g * k * th - w2
        if (np.abs(res) <= 1e-13 * w2).all():
            break
        k = k - res / (g * th + g * k * h * (1.0 - th * th))
    return k


def test_dispersion_rows_each_solved_on_its_own() -> None:
    """Rows that converge after different numbers of Newton steps (deep and shallow water, low
    and high frequencies) get exactly what each row alone gets, and solve_dispersion keeps the
    whole-array iteration's bits."""
    from auvlab.sim.sea.waves import solve_dispersion_rows

    rng = np.random.default_rng(3)
    omega = np.stack([rng.uniform(0.05, 0.2, 12), rng.uniform(1.0, 6.0, 12),
                      rng.uniform(0.3, 0.9, 12), np.full(12, 0.6283)])
    for h in (5.0, 45.0, 400.0):
        rows = solve_dispersion_rows(omega, h)
        for r in range(omega.shape[0]):
            alone = solve_dispersion(omega[r], h)
            np.testing.assert_array_equal(rows[r], alone)
            np.testing.assert_array_equal(alone, _newton_whole_array(omega[r], h))
    np.testing.assert_array_equal(solve_dispersion(omega, 45.0), _newton_whole_array(omega, 45.0))


@pytest.mark.parametrize("preset", ["calm", "es", "ves"])
def test_seas_realised_together_equal_one_at_a_time(preset: str) -> None:
    """realise_seas of several draws: each sea (components and packed array) is build_sea's
    from the same generator, bit for bit, and the generators end where build_sea leaves them."""
    from auvlab.sim.sea.states import build_sea, draw_sea, realise_seas, sea_preset

    cfg = sea_preset(preset)
    gens = [np.random.default_rng(50 + i) for i in range(5)]
    together = realise_seas(cfg, 37.5, [draw_sea(cfg, g) for g in gens])
    for i, sea in enumerate(together):
        ref_gen = np.random.default_rng(50 + i)
        alone = build_sea(cfg, 37.5, ref_gen)
        np.testing.assert_array_equal(sea.packed, alone.packed)
        assert (sea.waves is None) == (alone.waves is None)
        if sea.waves is not None:
            for f in ("freq", "omega", "k", "theta", "amp", "phase"):
                np.testing.assert_array_equal(getattr(sea.waves, f), getattr(alone.waves, f))
        assert gens[i].random() == ref_gen.random()
