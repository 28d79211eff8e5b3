"""Numeric tracking features of a reference/response pair (sent with every tracking plot).

LLMs misread plots (ControlBench), so Parameter Tracking gets these numbers too. The same
definitions drive :class:`~auvlab.tuning.advisors.HeuristicAdvisor`, so they are fixed here.
Step-response features (rise time, overshoot, settling, oscillation) are computed over the
segments where the reference holds a new constant value; error and lag over the whole record.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["tracking_features", "FEATURE_DOC"]

FEATURE_DOC: dict[str, str] = {
    "nrmse": "RMS tracking error divided by the reference's standard deviation [-]",
    "lag_s": "delay that best aligns response with reference (cross-correlation) [s]",
    "rise_time_s": "mean 10-90 % rise time over reference steps [s]; the step span if never",
    "overshoot": "mean peak excursion beyond the new level over steps, / step size [-]",
    "settling_time_s": "mean time to stay within 5 % of the step [s]; the step span if never",
    "settled_fraction": "fraction of steps that settle within 5 % before the next step [-]",
    "oscillation": "mean zero crossings of the error per step after the first [-]",
    "saturation": "fraction of samples with |u| >= 0.98 of the actuator range [-]",
}


def tracking_features(
    t: ArrayLike,
    reference: ArrayLike,
    response: ArrayLike,
    control: ArrayLike | None = None,
    *,
    max_lag_s: float = 10.0,
    min_step: float = 1e-6,
) -> dict[str, float]:
    """Features of one channel's tracking record.

    Args:
        t: (N,) sample times [s], uniformly spaced.
        reference: (N,) reference signal (any unit).
        response: (N,) measured response, same unit.
        control: (N,) normalised control in [-1, 1], optional (gives ``saturation``).
        max_lag_s: largest lag searched [s].
        min_step: reference jumps smaller than this are not steps.

    Returns:
        A dict with the keys of :data:`FEATURE_DOC` (step features only if the reference has
        steps; ``saturation`` only with ``control``).
    """
    t_ = np.asarray(t, dtype=float)
    r = np.asarray(reference, dtype=float)
    y = np.asarray(response, dtype=float)
    dt = float(t_[1] - t_[0])
    e = r - y
    out: dict[str, float] = {
        "nrmse": float(np.sqrt(np.mean(e**2)) / max(float(np.std(r)), 1e-12)),
        "lag_s": _lag(r, y, dt, max_lag_s),
    }
    steps = _step_features(t_, r, y, min_step)
    out.update(steps)
    if control is not None:
        u = np.asarray(control, dtype=float)
        out["saturation"] = float(np.mean(np.abs(u) >= 0.98))
    return out


def _lag(r: np.ndarray, y: np.ndarray, dt: float, max_lag_s: float) -> float:
    rc, yc = r - r.mean(), y - y.mean()
    n = min(len(r) - 1, int(max_lag_s / dt))
    best, best_k = -np.inf, 0
    for k in range(n + 1):
        c = float(np.dot(rc[: len(r) - k], yc[k:])) / (len(r) - k)
        if c > best:
            best, best_k = c, k
    return best_k * dt


def _step_features(
    t: np.ndarray, r: np.ndarray, y: np.ndarray, min_step: float
) -> dict[str, float]:
    jumps = np.flatnonzero(np.abs(np.diff(r)) > min_step) + 1
    if len(jumps) == 0:
        return {}
    bounds = [*jumps.tolist(), len(r)]
    rise, over, settle, settled, osc = [], [], [], [], []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        level, start = r[a], y[a - 1]
        step = level - start
        if abs(step) < min_step or b - a < 3:
            continue
        span = t[b - 1] - t[a]
        z = (y[a:b] - start) / step  # 0 at the start, 1 at the new level
        ts = t[a:b] - t[a]
        i10, i90 = np.flatnonzero(z >= 0.1), np.flatnonzero(z >= 0.9)
        rise.append(ts[i90[0]] - ts[i10[0]] if len(i90) and len(i10) else span)
        over.append(max(float(z.max()) - 1.0, 0.0))
        outside = np.flatnonzero(np.abs(z - 1.0) > 0.05)
        if len(outside) == 0:
            settle.append(0.0)
            settled.append(1.0)
        elif outside[-1] < len(z) - 1:
            settle.append(float(ts[outside[-1] + 1]))
            settled.append(1.0)
        else:
            settle.append(span)
            settled.append(0.0)
        s = np.sign(1.0 - z)
        s = s[s != 0]
        osc.append(max(int(np.count_nonzero(np.diff(s))) - 1, 0))
    if not rise:
        return {}
    return {
        "rise_time_s": float(np.mean(rise)),
        "overshoot": float(np.mean(over)),
        "settling_time_s": float(np.mean(settle)),
        "settled_fraction": float(np.mean(settled)),
        "oscillation": float(np.mean(osc)),
    }
