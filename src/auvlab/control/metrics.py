"""Tracking metrics per channel, for the tracking experiment and the LLM loop.

All take sampled signals on a uniform time grid. Errors are ``e = ref - y`` in the channel's
units (depth in m, yaw in deg: :func:`channel_metrics` wraps yaw errors to +-180 deg).

* ``rmse``, ``iae`` (integral of |e| dt).
* Step-type metrics from the reference's **holds** (stretches where the reference stays constant
  for at least ``min_hold`` s after a change of at least ``min_step``): ``overshoot`` (largest
  excursion past the new value in the direction of the change, in % of the change, max over
  holds), ``rise_time`` (10 % -> 90 % of the change, measured from the start of the change, mean
  over holds), ``settling_time`` (time from the start of the hold until |e| stays within
  ``max(settle_frac |change|, settle_abs)``, mean over holds; a hold that never settles counts
  its full length).
* ``oscillation_index``: zero crossings of the error per minute, counted with hysteresis (a
  crossing counts only when the error has been beyond +-``band`` on both sides). A limit cycle of
  period P and amplitude above the band gives 120 / P crossings per minute (the demo's
  +-0.5 m, 5.6-s depth cycle: ~21 /min); a damped response gives about one crossing per
  reference change, i.e. under ~3 /min for references that change every 20 s or more. The band
  (0.1 m, 1 deg by default) sits above steady-state ripple and below any oscillation worth
  reporting.
* ``saturation``: fraction of samples with the command at the actuator limit (>= 99 %).
* ``control_effort``: RMS command (deg); ``control_rate``: mean |d command / dt| (deg/s).

:func:`channel_features` adds ``rise_reached`` (fraction of holds that reach 90 % of their
change: a response too slow for any hold leaves ``rise_time`` NaN, and this says why) and two
record-wide metrics that need no holds, so they also describe tracking of a continuously varying
reference (an RL policy's): ``nrmse`` (``rmse`` divided by the reference's standard deviation)
and ``lag`` (the delay that best aligns response with reference, by cross-correlation). The LLM
loop (:mod:`auvlab.tuning`) uses :func:`channel_features`; :data:`METRIC_DOC` documents every
key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["HoldSegment", "find_holds", "oscillation_index", "channel_metrics", "METRIC_KEYS",
           "nrmse", "lag_time", "channel_features", "FEATURE_KEYS", "METRIC_DOC"]

METRIC_KEYS = ("rmse", "iae", "overshoot", "rise_time", "settling_time", "oscillation_index",
               "saturation", "control_effort", "control_rate")
FEATURE_KEYS = (*METRIC_KEYS, "rise_reached", "nrmse", "lag")
"""Keys of :func:`channel_features`: :data:`METRIC_KEYS` plus ``rise_reached``, ``nrmse``,
``lag``."""

METRIC_DOC: dict[str, str] = {
    "rmse": "RMS tracking error [channel unit: m or deg]",
    "iae": "integral of |error| dt [channel unit x s]",
    "overshoot": "largest excursion past a new reference level, % of the change (max over holds)",
    "rise_time": "10 %->90 % of a reference change [s] (mean over holds that reach 90 %)",
    "settling_time": "time until |error| stays inside the settling band [s] (mean over holds; a "
                     "hold that never settles counts its full length)",
    "oscillation_index": "zero crossings of the error per minute, with hysteresis [1/min] "
                         "(damped: about one per reference change; limit cycle: 120/period)",
    "saturation": "fraction of samples with the fin command at >= 99 % of its limit [-]",
    "control_effort": "RMS fin command [deg]",
    "control_rate": "mean |d fin command / dt| [deg/s]",
    "rise_reached": "fraction of holds whose response reached 90 % of the change [-] (0: "
                    "sluggish, rise_time then undefined)",
    "nrmse": "rmse divided by the reference's standard deviation [-]",
    "lag": "delay that best aligns the response with the reference (cross-correlation) [s]",
}
"""Meaning and unit of every key of :func:`channel_features` (NaN/absent: does not apply)."""


@dataclass(frozen=True, slots=True)
class HoldSegment:
    """A stretch of constant reference after a change: indices [start, stop), change start."""

    change_start: int
    start: int
    stop: int
    old: float
    new: float


def find_holds(ref: np.ndarray, dt: float, min_hold: float = 10.0, min_step: float = 0.0,
               tol: float = 1e-9) -> list[HoldSegment]:
    """Holds of a reference after a change (see module docstring)."""
    n = len(ref)
    flat = np.abs(np.diff(ref)) <= tol
    holds: list[HoldSegment] = []
    i = 0
    prev_end = None  # index where the previous hold ended (= change start)
    prev_val = ref[0]
    while i < n - 1:
        if flat[i]:
            j = i
            while j < n - 1 and flat[j]:
                j += 1
            if (j - i) * dt >= min_hold:
                val = ref[i]
                if prev_end is not None and abs(val - prev_val) > max(min_step, tol):
                    holds.append(HoldSegment(prev_end, i, j + 1, float(prev_val), float(val)))
                prev_end, prev_val = j, val
            i = j + 1
        else:
            i += 1
    return holds


def oscillation_index(e: np.ndarray, dt: float, band: float) -> float:
    """Zero crossings of ``e`` per minute with hysteresis ``band`` (see module docstring)."""
    side = 0
    count = 0
    for x in e:
        s = 1 if x > band else (-1 if x < -band else 0)
        if s != 0:
            if side != 0 and s != side:
                count += 1
            side = s
    duration = len(e) * dt
    return 60.0 * count / duration if duration > 0 else 0.0


def _progress(ref: np.ndarray, e: np.ndarray, h: HoldSegment) -> np.ndarray:
    """Fraction of the change made, from the change start to the hold's end (1 = new value)."""
    seg = slice(h.change_start, h.stop)
    # response relative to the old value, y - old = (ref - old) - e (e already wrapped)
    return ((ref[seg] - h.old) - e[seg]) / (h.new - h.old)


def channel_metrics(t: np.ndarray, ref: np.ndarray, y: np.ndarray,
                    command: np.ndarray | None = None, limit: float | None = None,
                    angle: bool = False, band: float = 0.1, min_hold: float = 10.0,
                    min_step: float = 0.0, settle_frac: float = 0.05,
                    settle_abs: float = 0.1) -> dict[str, float]:
    """All metrics of one channel.

    Args:
        t: (n,) uniform sample times [s].
        ref, y: (n,) reference and response (channel units; for ``angle`` in deg).
        command: (n,) actuator command [rad], optional.
        limit: actuator limit [rad] for the saturation fraction.
        angle: wrap the error to +-180 (deg).
        band: hysteresis of the oscillation index (channel units).
        min_hold, min_step: hold detection [s], [channel units].
        settle_frac, settle_abs: settling band as a fraction of the change and absolute.

    Returns:
        Dict over :data:`METRIC_KEYS` (NaN where a metric does not apply).
    """
    dt = float(t[1] - t[0])
    e = ref - y
    if angle:
        e = (e + 180.0) % 360.0 - 180.0
    out = {k: math.nan for k in METRIC_KEYS}
    out["rmse"] = float(np.sqrt(np.mean(e * e)))
    out["iae"] = float(np.sum(np.abs(e)) * dt)
    out["oscillation_index"] = oscillation_index(e, dt, band)
    holds = find_holds(ref, dt, min_hold, min_step)
    if holds:
        over, rise, settle = [], [], []
        for h in holds:
            step = h.new - h.old
            frac = _progress(ref, e, h)
            over.append(max(0.0, float(np.max(frac[h.start - h.change_start:])) - 1.0) * 100.0)
            k10 = np.argmax(frac >= 0.1) if np.any(frac >= 0.1) else None
            k90 = np.argmax(frac >= 0.9) if np.any(frac >= 0.9) else None
            if k10 is not None and k90 is not None:
                rise.append((k90 - k10) * dt)
            tol = max(settle_frac * abs(step), settle_abs)
            eh = np.abs(e[h.start:h.stop])
            outside = np.nonzero(eh > tol)[0]
            if len(outside) == 0:
                settle.append(0.0)
            elif outside[-1] == len(eh) - 1:
                settle.append(len(eh) * dt)
            else:
                settle.append((outside[-1] + 1) * dt)
        out["overshoot"] = float(max(over))
        out["rise_time"] = float(np.mean(rise)) if rise else math.nan
        out["settling_time"] = float(np.mean(settle))
    if command is not None:
        cmd = np.asarray(command, dtype=np.float64)
        if limit is not None:
            out["saturation"] = float(np.mean(np.abs(cmd) >= 0.99 * limit))
        out["control_effort"] = float(np.degrees(np.sqrt(np.mean(cmd * cmd))))
        out["control_rate"] = float(np.degrees(np.mean(np.abs(np.diff(cmd))) / dt))
    return out


def nrmse(ref: np.ndarray, y: np.ndarray, angle: bool = False) -> float:
    """RMS of ``ref - y`` (wrapped to +-180 for ``angle``) over the standard deviation of ``ref``.

    Returns NaN for a constant reference (nothing to normalise by).
    """
    e = np.asarray(ref, dtype=np.float64) - np.asarray(y, dtype=np.float64)
    if angle:
        e = (e + 180.0) % 360.0 - 180.0
    sd = float(np.std(ref))
    return float(np.sqrt(np.mean(e * e)) / sd) if sd > 1e-12 else math.nan


def lag_time(ref: np.ndarray, y: np.ndarray, dt: float, max_lag: float = 10.0) -> float:
    """Delay k dt in [0, max_lag] that maximises the mean product of the centred signals.

    ``y`` delayed by exactly d s relative to ``ref`` gives d (to the sample). NaN for a
    constant reference.
    """
    r = np.asarray(ref, dtype=np.float64)
    x = np.asarray(y, dtype=np.float64)
    if float(np.std(r)) <= 1e-12:
        return math.nan
    rc, yc = r - r.mean(), x - x.mean()
    n = len(r)
    best, best_k = -math.inf, 0
    for k in range(min(n - 1, int(max_lag / dt)) + 1):
        c = float(np.dot(rc[: n - k], yc[k:])) / (n - k)
        if c > best:
            best, best_k = c, k
    return best_k * dt


def channel_features(t: np.ndarray, ref: np.ndarray, y: np.ndarray,
                     command: np.ndarray | None = None, limit: float | None = None,
                     angle: bool = False, max_lag: float = 10.0,
                     **kwargs: float) -> dict[str, float]:
    """:func:`channel_metrics` plus ``rise_reached``, ``nrmse`` and ``lag`` (:data:`FEATURE_KEYS`).

    Args:
        t, ref, y, command, limit, angle: as for :func:`channel_metrics`.
        max_lag: largest delay searched by :func:`lag_time` [s].
        **kwargs: the remaining :func:`channel_metrics` options (``band``, ``min_hold``,
            ``min_step``, ``settle_frac``, ``settle_abs``).
    """
    out = channel_metrics(t, ref, y, command, limit, angle=angle, **kwargs)
    dt = float(t[1] - t[0])
    holds = find_holds(ref, dt, kwargs.get("min_hold", 10.0), kwargs.get("min_step", 0.0))
    e = ref - y
    if angle:
        e = (e + 180.0) % 360.0 - 180.0
    out["rise_reached"] = (float(np.mean([np.any(_progress(ref, e, h) >= 0.9) for h in holds]))
                           if holds else math.nan)
    out["nrmse"] = nrmse(ref, y, angle)
    out["lag"] = lag_time(ref, y, dt, max_lag)
    return out
