"""Paper Eq. (5), o = {p_off, v_cur, h_d, q, ω, o_obs, o_task}, in the body frame.

Pure functions over arrays with leading axes ``(...)`` (typically ``(n_envs, n_auvs)``); ``eta``
is Fossen's (…, 6) generalized position ``[x, y, z, φ, θ, ψ]`` (NED, m and rad) and ``nu`` the
(…, 6) body velocity ``[u, v, w, p, q, r]`` (m/s and rad/s). World vectors are rotated into the
body frame with ``R(Θ)ᵀ`` (Fossen 2021 Eq. 2.18, :func:`auvlab.sim.gnc.Rzyx`). Every component is
mapped into [-1, 1] and clipped there; signed quantities by ``x / s``, non-negative ones by
``2 x / s − 1``.

Layout of one AUV's vector (N AUVs, S sonar beams, T task features; default scales of
:class:`ObservationScales`):

=============================  ============================================  =====  =============
index                          meaning                                       unit   scale s
=============================  ============================================  =====  =============
0-2                            goal offset ``R(Θ)ᵀ (p_goal − p)``            m      x / 300
3-5                            measured water velocity, body frame           m/s    x / 4
6                              depth z                                       m      2 x / 60 − 1
7                              altitude (seabed depth − z)                   m      2 x / 60 − 1
8-11                           attitude quaternion [η, ε1, ε2, ε3], η ≥ 0    -      as is (unit)
12-14                          angular rates [p, q, r]                       rad/s  x / 0.5
15 … 15+S−1                    sonar ranges (no echo = max range)            m      2 x / r_max − 1
15+S … 15+S+3(N−1)−1           other AUVs ``R(Θ)ᵀ (p_j − p)``, j ≠ i order   m      x / 300
15+S+3(N−1) … +T−1             task features (given in [-1, 1])              -      clipped
=============================  ============================================  =====  =============

Scales: 300 m covers the 285 m diagonal of the data-collection area (the tracking region's 461 m
diagonal saturates only beyond 300 m per axis); 4 m/s is the VES peak water speed; 60 m the
deepest water of the paper's terrain; 0.5 rad/s is about twice REMUS's 0.26 rad/s yaw-rate limit.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.sim.gnc import Rzyx, euler_to_quaternion

__all__ = [
    "ObservationScales",
    "to_body",
    "scale_signed",
    "scale_unsigned",
    "goal_offset",
    "water_velocity",
    "depth_features",
    "attitude",
    "angular_rates",
    "sonar_features",
    "other_auvs",
    "task_features",
    "observation",
    "observation_size",
    "observation_layout",
]

_BASE = 15  # components before the sonar block: 3 + 3 + 2 + 4 + 3


class ObservationScales(StrictModel):
    """Normalisation scales of the observation (see the module table)."""

    position_m: float = Field(300.0, gt=0.0, description="goal and AUV offsets [m]")
    current_mps: float = Field(4.0, gt=0.0, description="water velocity (VES peak) [m/s]")
    depth_m: float = Field(60.0, gt=0.0, description="depth and altitude (deepest water) [m]")
    angular_rate_rps: float = Field(0.5, gt=0.0, description="angular rates [rad/s]")
    sonar_range_m: float = Field(50.0, gt=0.0, description="sonar maximum range [m]")


def to_body(eta: ArrayLike, vec_n: ArrayLike) -> NDArray[np.float64]:
    """Rotate NED vectors into the body frame: ``R(Θ)ᵀ v``; eta (…, 6), vec (…, 3) -> (…, 3)."""
    e = np.asarray(eta, dtype=np.float64)
    R = Rzyx(e[..., 3], e[..., 4], e[..., 5])
    return np.einsum("...ji,...j->...i", R, np.asarray(vec_n, dtype=np.float64))


def scale_signed(x: ArrayLike, scale: float) -> NDArray[np.float64]:
    """``clip(x / scale, −1, 1)``."""
    return np.clip(np.asarray(x, dtype=np.float64) / scale, -1.0, 1.0)


def scale_unsigned(x: ArrayLike, scale: float) -> NDArray[np.float64]:
    """``clip(2 x / scale − 1, −1, 1)`` for x in [0, scale]."""
    return np.clip(2.0 * np.asarray(x, dtype=np.float64) / scale - 1.0, -1.0, 1.0)


def goal_offset(
    eta: ArrayLike, goal_n: ArrayLike, scales: ObservationScales
) -> NDArray[np.float64]:
    """p_off: goal minus own position, in the body frame, scaled: (…, 3)."""
    e = np.asarray(eta, dtype=np.float64)
    offset = np.asarray(goal_n, dtype=np.float64) - e[..., :3]
    return scale_signed(to_body(e, offset), scales.position_m)


def water_velocity(
    eta: ArrayLike,
    current: ArrayLike,
    scales: ObservationScales,
    frame: Literal["ned", "body"] = "ned",
) -> NDArray[np.float64]:
    """v_cur: the (ADCP-measured) water velocity in the body frame, scaled: (…, 3).

    Args:
        eta: (…, 6) generalized position.
        current: (…, 3) water velocity [m/s] in the NED frame, or already in the body frame.
        scales: normalisation.
        frame: the frame ``current`` is given in.
    """
    c = np.asarray(current, dtype=np.float64)
    vb = c if frame == "body" else to_body(eta, c)
    return scale_signed(vb, scales.current_mps)


def depth_features(
    depth_m: ArrayLike, seabed_depth_m: ArrayLike, scales: ObservationScales
) -> NDArray[np.float64]:
    """h_d: [depth, altitude] scaled to [-1, 1]: (…,) and (…,) -> (…, 2)."""
    z = np.asarray(depth_m, dtype=np.float64)
    alt = np.asarray(seabed_depth_m, dtype=np.float64) - z
    return np.stack([scale_unsigned(z, scales.depth_m), scale_unsigned(alt, scales.depth_m)], -1)


def attitude(eta: ArrayLike) -> NDArray[np.float64]:
    """q: unit quaternion [η, ε1, ε2, ε3] with η ≥ 0 (Fossen 2021 Eq. 2.63): (…, 6) -> (…, 4)."""
    return euler_to_quaternion(np.asarray(eta, dtype=np.float64)[..., 3:6])


def angular_rates(nu: ArrayLike, scales: ObservationScales) -> NDArray[np.float64]:
    """ω: body angular rates [p, q, r] scaled: (…, 6) -> (…, 3)."""
    return scale_signed(np.asarray(nu, dtype=np.float64)[..., 3:6], scales.angular_rate_rps)


def sonar_features(ranges_m: ArrayLike, scales: ObservationScales) -> NDArray[np.float64]:
    """o_obs: sonar ranges (…, S) [m] -> (…, S); no echo should be given as the max range (+1)."""
    return scale_unsigned(ranges_m, scales.sonar_range_m)


def other_auvs(
    eta: ArrayLike, positions: ArrayLike, scales: ObservationScales
) -> NDArray[np.float64]:
    """o_task part: other AUVs' offsets in each AUV's body frame, scaled.

    Args:
        eta: (…, N, 6) generalized positions (for the rotations).
        positions: (…, N, 3) positions to report (true or USBL-estimated) [m].
        scales: normalisation.

    Returns:
        (…, N, 3 (N − 1)): for AUV i, ``R(Θ_i)ᵀ (p_j − p_i)`` for j ≠ i in index order.
    """
    e = np.asarray(eta, dtype=np.float64)
    p = np.asarray(positions, dtype=np.float64)
    n = p.shape[-2]
    rel = p[..., None, :, :] - p[..., :, None, :]  # (…, i, j, 3): p_j − p_i
    keep = ~np.eye(n, dtype=bool)
    rel = rel[..., keep, :].reshape(*p.shape[:-2], n, n - 1, 3)
    body = to_body(e[..., :, None, :], rel)
    return scale_signed(body, scales.position_m).reshape(*p.shape[:-2], n, 3 * (n - 1))


def task_features(x: ArrayLike) -> NDArray[np.float64]:
    """Task-state features, already normalised by the task, clipped to [-1, 1]."""
    return np.clip(np.asarray(x, dtype=np.float64), -1.0, 1.0)


def observation(
    eta: ArrayLike,
    nu: ArrayLike,
    goal_n: ArrayLike,
    current: ArrayLike,
    seabed_depth_m: ArrayLike,
    sonar_ranges_m: ArrayLike,
    task: ArrayLike,
    scales: ObservationScales,
    *,
    positions: ArrayLike | None = None,
    current_frame: Literal["ned", "body"] = "ned",
) -> NDArray[np.float64]:
    """The full Eq. (5) vector of every AUV: (…, N, D), D = :func:`observation_size`.

    Args:
        eta: (…, N, 6) generalized positions (true, or with estimated positions in 0:3).
        nu: (…, N, 6) body velocities.
        goal_n: (…, N, 3) goal positions (target node, tracked target) [m].
        current: (…, N, 3) measured water velocity [m/s] (frame: ``current_frame``).
        seabed_depth_m: (…, N) seabed depth under each AUV [m].
        sonar_ranges_m: (…, N, S) sonar ranges [m].
        task: (…, N, T) task features in [-1, 1].
        scales: normalisation.
        positions: (…, N, 3) positions for the other-AUV block; default ``eta[..., :3]``.
        current_frame: frame of ``current``.
    """
    e = np.asarray(eta, dtype=np.float64)
    pos = e[..., :3] if positions is None else np.asarray(positions, dtype=np.float64)
    parts = [
        goal_offset(e, goal_n, scales),
        water_velocity(e, current, scales, current_frame),
        depth_features(e[..., 2], seabed_depth_m, scales),
        attitude(e),
        angular_rates(nu, scales),
        sonar_features(sonar_ranges_m, scales),
        other_auvs(e, pos, scales),
        task_features(task),
    ]
    return np.concatenate(parts, axis=-1)


def observation_size(n_auvs: int, n_sonar: int, n_task: int) -> int:
    """D = 15 + S + 3 (N − 1) + T."""
    return _BASE + n_sonar + 3 * (n_auvs - 1) + n_task


def observation_layout(n_auvs: int, n_sonar: int, n_task: int) -> list[tuple[str, slice]]:
    """(name, slice) of each block of :func:`observation`, in order."""
    sizes = [
        ("goal_offset", 3),
        ("water_velocity", 3),
        ("depth_altitude", 2),
        ("quaternion", 4),
        ("angular_rates", 3),
        ("sonar", n_sonar),
        ("other_auvs", 3 * (n_auvs - 1)),
        ("task", n_task),
    ]
    out, start = [], 0
    for name, k in sizes:
        out.append((name, slice(start, start + k)))
        start += k
    return out
