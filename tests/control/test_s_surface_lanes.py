"""The S-surface law over lanes (``s_surface_lanes``) is the scalar law bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from auvlab.control import base as cb
from auvlab.control.s_surface import (
    CS_TH_KEY,
    LANES,
    LX_ETA,
    LX_NU,
    LX_REF,
    LX_UA,
    LX_VW,
    N_CS,
    N_LX,
    SSurfaceConfig,
    _pack,
    lanes_scratch,
    s_surface_lanes,
    s_surface_law,
)

DT = 0.05


@njit
def _scalar(cp, cs, eta, nu, ua, ref, vw, dt, out):  # type: ignore[no-untyped-def]
    for b in range(eta.shape[0]):
        s_surface_law(cp, cs[b], eta[b], nu[b], ua[b], ref[b], vw[b], dt, out[b])


def _inputs(rng: np.random.Generator, n: int, depth: float, heading: float, big_psi: bool
            ) -> tuple[np.ndarray, ...]:
    eta = np.zeros((n, 6))
    eta[:, 2] = rng.uniform(0.0, 60.0, n)
    eta[:, 3], eta[:, 4] = rng.uniform(-0.6, 0.6, n), rng.uniform(-0.9, 0.9, n)
    eta[:, 5] = rng.uniform(-40.0, 40.0, n) if big_psi else rng.uniform(-3.5, 3.5, n)
    nu = rng.uniform(-0.3, 0.3, (n, 6))
    nu[:, 0] = rng.uniform(-0.5, 2.5, n)
    ua = np.zeros((n, 3))
    ua[:, 2] = rng.uniform(0.0, 1500.0, n)
    ref = np.zeros((n, cb.N_REF))
    ref[:, cb.REF_THETA] = rng.choice([0.1, -0.2], n) if rng.random() < 0.4 else rng.uniform(
        -0.8, 0.8, n)  # repeated references hit the sin(theta_d) memo
    ref[:, cb.REF_PSI_DOT] = rng.uniform(-0.4, 0.4, n)
    ref[:, cb.REF_N] = rng.uniform(-100.0, 1700.0, n)
    ref[:, cb.REF_Z] = rng.uniform(0.0, 60.0, n)
    ref[:, cb.REF_PSI] = rng.uniform(-3.5, 3.5, n)
    ref[:, cb.REF_Z_DOT] = rng.uniform(-0.5, 0.5, n)
    ref[:, cb.REF_DEPTH_MODE] = rng.random(n) < depth
    ref[:, cb.REF_HEADING_MODE] = rng.random(n) < heading
    vw = rng.uniform(-1.0, 1.0, (n, 3))
    return eta, nu, ua, ref, vw


def _lanes_x(eta: np.ndarray, nu: np.ndarray, ua: np.ndarray, ref: np.ndarray, vw: np.ndarray
             ) -> np.ndarray:
    n = eta.shape[0]
    x = np.ones((N_LX, LANES))  # unused lanes: finite filler
    for row, a in ((LX_ETA, eta), (LX_NU, nu), (LX_UA, ua), (LX_REF, ref), (LX_VW, vw)):
        x[row:row + a.shape[1], :n] = a.T
    return x.reshape(-1)


def _same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a.view(np.int64) == b.view(np.int64)) | (np.isnan(a) & np.isnan(b))


@pytest.mark.parametrize("feedforward", [True, False])
@pytest.mark.parametrize("delta_u", [True, False])
def test_lanes_equal_the_scalar_law_bit_for_bit(feedforward: bool, delta_u: bool) -> None:
    """Every command and state value, over 40 episodes of 12 calls: fresh (init) and running
    states, rate, heading and depth modes mixed in one call, memo hits and misses, headings
    far outside [-pi, pi), and calls with fewer than LANES vehicles."""
    rng = np.random.default_rng(int(feedforward) + 2 * int(delta_u))
    cp = _pack(SSurfaceConfig(feedforward=feedforward, delta_u=delta_u))
    compared = 0
    for episode in range(40):
        n = LANES if episode % 4 else int(rng.integers(1, LANES))
        cs = np.zeros((n, N_CS))
        s = np.zeros((N_CS, LANES))
        s[:, n:] = 1.0
        s = s.reshape(-1)
        depth, heading = rng.choice([0.0, 0.3, 1.0]), rng.choice([0.0, 0.5, 1.0])
        for _ in range(12):
            eta, nu, ua, ref, vw = _inputs(rng, n, depth, heading, big_psi=episode % 3 == 0)
            out = np.zeros((n, 3))
            u = np.zeros(3 * LANES)
            _scalar(cp, cs, eta, nu, ua, ref, vw, DT, out)
            s_surface_lanes(cp, _lanes_x(eta, nu, ua, ref, vw), s, u, DT, n, lanes_scratch())
            got_s = s.reshape(N_CS, LANES)[:, :n].T
            assert _same(out, u.reshape(3, LANES)[:, :n].T).all()
            assert _same(cs, got_s).all(), np.argwhere(~_same(cs, got_s))
            compared += out.size + cs.size
    assert compared > 40 * 12 * 17


def test_lanes_carry_nan_like_the_scalar_law() -> None:
    """A NaN input gives the scalar law's NaNs (and only in that lane)."""
    rng = np.random.default_rng(5)
    cp = _pack(SSurfaceConfig())
    eta, nu, ua, ref, vw = _inputs(rng, LANES, 0.3, 0.5, big_psi=False)
    eta[3, 4] = np.nan
    vw[7, 0] = np.nan
    cs, out = np.zeros((LANES, N_CS)), np.zeros((LANES, 3))
    s, u = np.zeros(N_CS * LANES), np.zeros(3 * LANES)
    for _ in range(3):
        _scalar(cp, cs, eta, nu, ua, ref, vw, DT, out)
        s_surface_lanes(cp, _lanes_x(eta, nu, ua, ref, vw), s, u, DT, LANES, lanes_scratch())
    assert np.isnan(out[3]).any()
    assert _same(out, u.reshape(3, LANES).T).all()
    got = s.reshape(N_CS, LANES).T
    assert _same(cs, got).all()
    assert np.isnan(got[:, CS_TH_KEY]).sum() == np.isnan(cs[:, CS_TH_KEY]).sum()


@njit
def _mods(x, out):  # type: ignore[no-untyped-def]
    for i in range(x.size):
        out[0, i] = x[i] % (2.0 * np.pi)
        out[1, i] = cb.mod_two_pi(x[i])


def test_mod_two_pi_is_numbas_float_mod_bit_for_bit() -> None:
    """Random magnitudes from 1e-300 to 1e15, multiples of 2 pi and their neighbours, zeros,
    inf and NaN (NaN for both)."""
    rng = np.random.default_rng(11)
    two_pi = 2.0 * np.pi
    k = rng.integers(-10**6, 10**6, 20_000).astype(float)
    x = np.concatenate([
        rng.choice([-1.0, 1.0], 200_000) * 10.0 ** rng.uniform(-300, 15, 200_000),
        rng.uniform(-50.0, 50.0, 200_000),
        k * two_pi, np.nextafter(k * two_pi, np.inf), np.nextafter(k * two_pi, -np.inf),
        [0.0, -0.0, two_pi, -two_pi, np.pi, -np.pi, 5e-324, -5e-324, np.inf, -np.inf, np.nan],
    ])
    out = np.empty((2, x.size))
    _mods(x, out)
    assert _same(out[0], out[1]).all(), x[~_same(out[0], out[1])][:5]
