"""Acoustic link rate: a hand computation at 10 m, and the shape of R(d)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvlab.config import validate
from auvlab.errors import ConfigError
from auvlab.tasks.acoustics import AcousticLinkParams, link_rate, noise_level, thorp_absorption


def test_rate_at_10_m_matches_hand_computation() -> None:
    f = 20.0  # kHz
    sl = 10 * math.log10(0.09) + 170.77  # 160.3124 dB
    alpha = 0.11 * 400 / (1 + 400) + 44 * 400 / (4100 + 400) + 2.75e-4 * 400 + 0.003  # f² = 400
    assert alpha == pytest.approx(4.13384, abs=1e-5)  # dB/km
    tl = 15 * math.log10(10.0) + alpha * 10 / 1000  # 15.0413 dB
    n_t = 17 - 30 * math.log10(f)  # -22.03 dB
    n_s = 40 + 26 * math.log10(f) - 60 * math.log10(f + 0.03)  # -4.27 dB
    n_w = 50 + 20 * math.log10(f) - 40 * math.log10(f + 0.4)  # 23.64 dB
    n_th = -15 + 20 * math.log10(f)  # 11.02 dB
    psd = sum(10 ** (x / 10) for x in (n_t, n_s, n_w, n_th))  # µPa²/Hz
    nl = 10 * math.log10(1000 * psd)  # 53.87 dB
    snr = sl - tl - nl  # 91.40 dB
    expected = 1000 * math.log2(1 + 10 ** (snr / 10))
    assert expected == pytest.approx(30361.5, rel=1e-5)  # bit/s (demo: ~10x this)
    assert float(link_rate(AcousticLinkParams(), 10.0)) == pytest.approx(expected, rel=1e-12)
    assert noise_level(AcousticLinkParams()) == pytest.approx(nl, rel=1e-12)


def test_thorp_at_20_khz() -> None:
    assert float(thorp_absorption(20.0)) == pytest.approx(4.13384, abs=1e-5)


def test_rate_decreases_with_distance_and_is_batched() -> None:
    d = np.array([[1.0, 5.0, 10.0], [18.0, 100.0, 1000.0]])
    r = link_rate(AcousticLinkParams(), d)
    assert r.shape == d.shape
    assert np.all(np.diff(r.ravel()) < 0)
    assert float(r[1, 0]) == pytest.approx(29078.6, rel=1e-4)  # at R_dc = 18 m
    assert np.isfinite(link_rate(AcousticLinkParams(), 0.0))  # clipped at 1 m


def test_invalid_params_name_the_field() -> None:
    with pytest.raises(ConfigError, match="source_power_w"):
        validate(AcousticLinkParams, {"source_power_w": 0.0})
