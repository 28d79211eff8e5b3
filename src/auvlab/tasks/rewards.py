"""Reward-term pieces shared by the two tasks, and the weighted sum of paper Eq. (7).

Every term here is an unweighted ``R_i`` with a fixed sign (penalties are ≤ 0) and a unit; the
weights ``λ_i ≥ 0`` live in each task's ``RewardWeights`` model, whose field names equal the term
names, so that ``R = scale · Σ λ_i R_i`` (paper Eq. (7)) is one call to :func:`weighted_sum` and
the terms can be logged one by one. Positions are NED [m] (z down, positive depth).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel

__all__ = [
    "clip",
    "norm",
    "distances",
    "pairwise_distances",
    "proximity_penalty",
    "depth_band_penalty",
    "border_penalty",
    "adjacency",
    "algebraic_connectivity",
    "is_connected",
    "weighted_sum",
]


def clip(x: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.float64]:
    """``np.clip(x, lo, hi)`` bit for bit for floats (NaN kept, and on a tie the same signed
    zero), without its Python wrapper: ``minimum(hi, maximum(lo, x))`` in that operand order."""
    return np.minimum(hi, np.maximum(lo, x))


def norm(v: ArrayLike) -> NDArray[np.float64]:
    """Euclidean norm over the last axis, (..., k) -> (...): ``np.linalg.norm(v, axis=-1)``
    bit for bit, without its Python wrapper.

    linalg.norm takes the square root of ``add.reduce(v * v, axis=-1)``, which for k <= 3 adds
    the squares in order, (x + y) + z; written as column adds here, ~10x faster for a big batch
    than the reduction along a short axis. Longer axes use the reduction itself.
    """
    sq = np.asarray(v, dtype=np.float64) ** 2
    k = sq.shape[-1]
    if k > 3:
        return np.sqrt(np.add.reduce(sq, axis=-1))
    total = sq[..., 0]
    for i in range(1, k):
        total = total + sq[..., i]
    return np.sqrt(total)


def distances(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Euclidean distances ``|a - b|`` of broadcast point arrays: (..., 3) [m] -> (...) [m].

    ``einsum``'s arithmetic, which can differ from :func:`norm`'s (``linalg.norm``'s) in the last
    bit: each caller keeps the one its numbers were always computed with.
    """
    diff = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    return np.sqrt(np.einsum("...k,...k->...", diff, diff))


def pairwise_distances(positions: ArrayLike) -> NDArray[np.float64]:
    """Euclidean distances between AUVs: (..., N, 3) [m] -> (..., N, N) [m], zero diagonal."""
    p = np.asarray(positions, dtype=np.float64)
    return distances(p[..., :, None, :], p[..., None, :, :])


def proximity_penalty(positions: ArrayLike, safe_distance_m: float) -> NDArray[np.float64]:
    """Inter-AUV collision term ``−Σ_{j≠i} max(0, d_safe − d_ij)`` [m]: (..., N, 3) -> (..., N).

    Zero unless two AUVs are closer than ``safe_distance_m`` (metres compared with metres: the
    demo compared a normalised distance with 10 m, so its term was always on, and charged only
    AUV 0). Each AUV of a close pair is charged.
    """
    d = pairwise_distances(positions)
    intrusion = np.maximum(safe_distance_m - d, 0.0)
    n = d.shape[-1]
    intrusion = intrusion * (1.0 - np.eye(n))
    return -intrusion.sum(axis=-1)


def depth_band_penalty(
    depth_m: ArrayLike, seabed_depth_m: ArrayLike, seabed_band_m: float, surface_band_m: float
) -> NDArray[np.float64]:
    """Seabed/surface band ``−max(0, h_band − min(altitude, depth))`` [m], any shape.

    ``altitude = seabed_depth − depth``; ``h_band`` is ``seabed_band_m`` when the AUV is closer to
    the seabed than to the surface and ``surface_band_m`` otherwise (the demo's rule, with 10 and
    20 m for data collection).
    """
    z = np.asarray(depth_m, dtype=np.float64)
    altitude = np.asarray(seabed_depth_m, dtype=np.float64) - z
    near_seabed = altitude < z
    clearance = np.where(near_seabed, altitude, z)
    band = np.where(near_seabed, seabed_band_m, surface_band_m)
    return -np.maximum(band - clearance, 0.0)


def border_penalty(
    xy: ArrayLike, lower: ArrayLike, upper: ArrayLike, margin_m: float
) -> NDArray[np.float64]:
    """Horizontal border term [m]: (..., 2) -> (...).

    ``−Σ_{x,y} max(0, m − b) − 1[outside]`` where ``b`` is the signed distance to the nearer
    border along that axis (negative outside the area), so the penalty grows linearly past the
    border, and the indicator (the demo's FX flag) adds 1 while outside.
    """
    p = np.asarray(xy, dtype=np.float64)
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    b = np.minimum(p - lo, hi - p)
    outside = np.logical_or.reduce(b < 0.0, axis=-1)
    return -np.add.reduce(np.maximum(margin_m - b, 0.0), axis=-1) - outside.astype(np.float64)


def adjacency(positions: ArrayLike, comm_range_m: float) -> NDArray[np.float64]:
    """Communication graph: a_ij = 1 if i ≠ j and d_ij ≤ range. (..., N, 3) -> (..., N, N)."""
    d = pairwise_distances(positions)
    a = (d <= comm_range_m).astype(np.float64)
    return a * (1.0 - np.eye(d.shape[-1]))


def algebraic_connectivity(positions: ArrayLike, comm_range_m: float) -> NDArray[np.float64]:
    """Fiedler value λ₂ of the Laplacian ``L = D − A`` of :func:`adjacency`: (..., N, 3) -> (...).

    λ₂ > 0 iff the graph is connected (Fiedler 1973); for N nodes λ₂ ≤ N, with equality for the
    complete graph. N = 1 gives 0.
    """
    a = adjacency(positions, comm_range_m)
    n = a.shape[-1]
    if n < 2:
        return np.zeros(a.shape[:-2])
    lap = np.eye(n) * a.sum(axis=-1)[..., None] - a
    lam = np.linalg.eigvalsh(lap)[..., 1]
    return np.maximum(lam, 0.0)  # eigvalsh returns ~-1e-16 for a disconnected graph


def is_connected(positions: ArrayLike, comm_range_m: float) -> NDArray[np.bool_]:
    """Whether each communication graph (:func:`adjacency`) is connected: (..., N, 3) -> (...).

    Reachability by repeated boolean squaring of I + A, without an eigensolver. The same answer as
    ``algebraic_connectivity(...) > 1e-9``: a connected graph's lambda_2 is at least
    4 / (N diam) >= 4 / N^2 (Mohar 1991), 0.0156 for N = 16, and a disconnected one's is 0 up to
    the eigensolver's ~1e-15 rounding.
    """
    reach = adjacency(positions, comm_range_m) > 0.0
    n = reach.shape[-1]
    reach |= np.eye(n, dtype=bool)
    for _ in range(max(n - 2, 0).bit_length()):  # paths of up to 2^k >= n - 1 hops
        reach = reach @ reach
    return np.logical_and.reduce(reach, axis=(-2, -1))


def weighted_sum(terms: Mapping[str, ArrayLike], weights: BaseModel) -> NDArray[np.float64]:
    """Paper Eq. (7): ``R = scale · Σ_i λ_i R_i``.

    Args:
        terms: unweighted reward terms ``R_i`` by name, each broadcastable to the batch shape.
        weights: a ``RewardWeights`` model: one field per term (same names) plus ``scale``.

    Returns:
        The scalar reward per batch element.

    Raises:
        KeyError: the term names and the weight fields differ (a programming error).
    """
    names = set(type(weights).model_fields) - {"scale"}
    if names != set(terms):
        raise KeyError(f"reward terms {sorted(terms)} do not match weights {sorted(names)}")
    total = sum(getattr(weights, k) * np.asarray(v, dtype=np.float64) for k, v in terms.items())
    return getattr(weights, "scale", 1.0) * np.asarray(total, dtype=np.float64)
