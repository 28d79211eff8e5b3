"""channel_features = channel_metrics (unchanged) + rise_reached, nrmse and lag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvlab.control.metrics import (
    FEATURE_KEYS,
    METRIC_DOC,
    channel_features,
    channel_metrics,
    lag_time,
    nrmse,
)


def _steps(delay_s: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(1200) * 0.05
    ref = np.where(t >= 10.0, 20.0, 0.0) + np.where(t >= 35.0, -30.0, 0.0)
    y = np.interp(t - delay_s, t, ref, left=0.0)
    return t, ref, y


def test_features_extend_metrics_without_changing_them() -> None:
    t, ref, y = _steps(2.0)
    u = np.clip(0.01 * (ref - y), -0.26, 0.26)
    kw = dict(angle=True, band=1.0, min_step=10.0, settle_abs=2.0)
    m = channel_metrics(t, ref, y, u, 0.26, **kw)
    f = channel_features(t, ref, y, u, 0.26, **kw)
    assert tuple(f) == FEATURE_KEYS and set(METRIC_DOC) == set(FEATURE_KEYS)
    for k, v in m.items():
        assert f[k] == v or (math.isnan(v) and math.isnan(f[k])), k
    assert f["lag"] == pytest.approx(2.0) and f["rise_reached"] == 1.0


def test_lag_nrmse_and_rise_reached() -> None:
    t, ref, _ = _steps()
    assert lag_time(ref, np.roll(ref, 30), 0.05) == pytest.approx(1.5)
    assert math.isnan(lag_time(np.ones(50), np.ones(50), 0.05))
    assert nrmse(ref, ref) == 0.0 and nrmse(ref, np.zeros_like(ref)) == pytest.approx(
        float(np.sqrt(np.mean(ref**2)) / np.std(ref)))
    assert nrmse(np.array([179.0, -179.0]), np.array([-179.0, 179.0]), angle=True) == \
        pytest.approx(2.0 / 179.0)
    slow = 0.05 * ref  # never gets to 90 % of any change
    f = channel_features(t, ref, slow, min_step=10.0)
    assert f["rise_reached"] == 0.0 and math.isnan(f["rise_time"])
    assert math.isnan(channel_features(t, t, t)["rise_reached"])  # a ramp has no holds
