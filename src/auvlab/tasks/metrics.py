"""Episode-metric pieces shared by both tasks: energy (EC), danger time (DT), distance, collisions.

An environment calls :func:`update_common` once per RL step with arrays over that step's vehicle
sub-steps (trailing axis K, sub-step duration ``dt_s``), and :func:`common_summary` at the end of
the episode. The task modules wrap :class:`CommonMetrics` with their own counters.

Definitions (paper Sec. IV, Table II):

* **EC** [W]: mean electrical power per AUV over the whole episode, hovering included:
  ``Σ_k P_k Δt / T``, averaged over the AUVs. (The demo divided hover-inclusive energy by the
  non-hover time, which inflated EC.)
* **DT** [s]: time with ``seabed − depth < danger_altitude`` (10 m), counted per sub-step
  (``Δt`` per sub-step whose altitude is strictly below the threshold), summed over the AUVs
  ("cumulative duration").
* **distance** [m]: path length of each AUV, summed over sub-step segments.
* **collisions**: RL steps in which an AUV was in a collision (the task says what counts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvlab.tasks.rewards import distances, norm

__all__ = [
    "CommonMetrics",
    "init_common",
    "danger_time",
    "path_length",
    "auv_contact",
    "update_common",
    "common_summary",
]


@dataclass(frozen=True, slots=True)
class CommonMetrics:
    """Episode accumulators of one batch of environments (never mutated; updates return copies).

    Attributes:
        time_s: (n_envs,) simulated time so far [s].
        energy_j: (n_envs, n_auvs) electrical energy used [J].
        danger_time_s: (n_envs, n_auvs) time below the danger altitude [s].
        distance_m: (n_envs, n_auvs) path length [m].
        collisions: (n_envs, n_auvs) RL steps in collision [-], int64.
    """

    time_s: NDArray[np.float64]
    energy_j: NDArray[np.float64]
    danger_time_s: NDArray[np.float64]
    distance_m: NDArray[np.float64]
    collisions: NDArray[np.int64]


def init_common(n_envs: int, n_auvs: int) -> CommonMetrics:
    """Zeroed accumulators for ``n_envs`` environments of ``n_auvs`` AUVs."""
    z = np.zeros((n_envs, n_auvs))
    return CommonMetrics(
        time_s=np.zeros(n_envs),
        energy_j=z.copy(),
        danger_time_s=z.copy(),
        distance_m=z.copy(),
        collisions=np.zeros((n_envs, n_auvs), dtype=np.int64),
    )


def danger_time(altitude_m: ArrayLike, dt_s: float, threshold_m: float) -> NDArray[np.float64]:
    """Danger time of one RL step: ``dt_s · #{k : altitude_k < threshold}`` [s].

    Args:
        altitude_m: (..., K) altitude ``seabed_depth − depth`` at each sub-step [m].
        dt_s: sub-step duration [s].
        threshold_m: danger altitude (10 m in the paper) [m].

    Returns:
        (...) seconds below the threshold.
    """
    alt = np.asarray(altitude_m, dtype=np.float64)
    below = np.add.reduce(alt < threshold_m, axis=-1, dtype=np.intp)  # = count_nonzero
    return dt_s * below.astype(np.float64)


def path_length(positions: ArrayLike) -> NDArray[np.float64]:
    """Length of a polyline: (..., K + 1, 3) positions [m] (start point first) -> (...) [m]."""
    p = np.asarray(positions, dtype=np.float64)
    return norm(p[..., 1:, :] - p[..., :-1, :]).sum(axis=-1)  # segments: np.diff(p, axis=-2)


def auv_contact(positions: ArrayLike, crash_distance_m: float) -> NDArray[np.bool_]:
    """Which AUVs came within ``crash_distance_m`` of another AUV at any sub-step.

    Args:
        positions: (n_envs, n_auvs, K, 3) positions at the step's K sub-steps [m].
        crash_distance_m: contact distance [m].

    Returns:
        (n_envs, n_auvs) bool.
    """
    p = np.asarray(positions, dtype=np.float64)
    n = p.shape[1]
    hit = np.zeros(p.shape[:2], dtype=bool)
    # each pair once (a quarter of the n x n work for 2 AUVs): AUV a against the AUVs after it,
    # sliced views (fancy-indexed pair copies made the subtraction ~15x slower at 1024 envs in
    # a micro-benchmark)
    for a in range(n - 1):
        near = np.logical_or.reduce(
            distances(p[:, a:a + 1], p[:, a + 1:]) < crash_distance_m, axis=-1)  # (E, n-a-1)
        hit[:, a] |= np.logical_or.reduce(near, axis=-1)
        hit[:, a + 1:] |= near
    return hit


def update_common(
    m: CommonMetrics,
    *,
    dt_s: float,
    power_w: ArrayLike,
    altitude_m: ArrayLike,
    positions: ArrayLike,
    collided: ArrayLike,
    danger_altitude_m: float,
) -> CommonMetrics:
    """Add one RL step of K sub-steps.

    Args:
        m: accumulators so far.
        dt_s: sub-step duration [s] (use K = 1 and the RL step for step-level data).
        power_w: (n_envs, n_auvs, K) electrical power at each sub-step [W].
        altitude_m: (n_envs, n_auvs, K) altitude at each sub-step [m].
        positions: (n_envs, n_auvs, K + 1, 3) NED positions, the step's start point first [m].
        collided: (n_envs, n_auvs) bool, the AUV was in a collision during this step.
        danger_altitude_m: DT threshold [m].

    Returns:
        The updated accumulators.
    """
    p = np.asarray(power_w, dtype=np.float64)
    k = p.shape[-1]
    return CommonMetrics(
        time_s=m.time_s + k * dt_s,
        energy_j=m.energy_j + p.sum(axis=-1) * dt_s,
        danger_time_s=m.danger_time_s + danger_time(altitude_m, dt_s, danger_altitude_m),
        distance_m=m.distance_m + path_length(positions),
        collisions=m.collisions + np.asarray(collided, dtype=bool).astype(np.int64),
    )


def common_summary(m: CommonMetrics) -> dict[str, NDArray[np.float64]]:
    """Per-environment episode metrics, each (n_envs,).

    Returns:
        ``ec_w`` (mean power per AUV [W]), ``dt_s`` (danger time summed over AUVs [s]),
        ``distance_m`` (summed over AUVs [m]), ``collisions`` (summed over AUVs).
    """
    t = np.maximum(m.time_s, np.finfo(np.float64).tiny)[:, None]
    return {
        "ec_w": (m.energy_j / t).mean(axis=-1),
        "dt_s": m.danger_time_s.sum(axis=-1),
        "distance_m": m.distance_m.sum(axis=-1),
        "collisions": m.collisions.sum(axis=-1).astype(np.float64),
    }
