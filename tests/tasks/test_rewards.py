"""Shared reward pieces: border, depth band, proximity, weighted sum."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.tasks.data_collection import RewardWeights
from auvlab.tasks.rewards import (
    border_penalty,
    depth_band_penalty,
    proximity_penalty,
    weighted_sum,
)


def test_border_penalty_inside_margin_and_outside() -> None:
    xy = np.array([[100.0, 100.0], [5.0, 100.0], [-3.0, 195.0]])
    # inside: 0; 10 m into the margin: -10; 18 m (x) + 10 m (y) and outside: -29
    np.testing.assert_allclose(border_penalty(xy, (0, 0), (200, 200), 15.0), [0, -10, -29])


def test_depth_band_picks_the_nearer_boundary() -> None:
    depth = np.array([25.0, 38.0, 8.0, -1.0])
    seabed = np.full(4, 45.0)
    # 20 m above seabed (ok); 7 m above seabed (-3); 8 m deep (-12); above surface (-21)
    np.testing.assert_allclose(depth_band_penalty(depth, seabed, 10.0, 20.0), [0, -3, -12, -21])


def test_proximity_penalty_three_auvs() -> None:
    p = np.array([[[0, 0, 0], [4, 0, 0], [0, 30, 0]]], dtype=float)
    np.testing.assert_allclose(proximity_penalty(p, 10.0), [[-6, -6, 0]])


def test_weighted_sum_rejects_mismatched_terms() -> None:
    w = RewardWeights()
    with pytest.raises(KeyError, match="do not match"):
        weighted_sum({"waypoint": np.zeros(2)}, w)


def test_clip_and_norm_give_numpys_bits() -> None:
    """The wrapper-free clip and norm must equal np.clip and np.linalg.norm bit for bit,
    signed zeros, NaN and infinities included (the tasks' numbers depend on it)."""
    from auvlab.tasks.rewards import clip, norm

    rng = np.random.default_rng(5)
    special = np.array([-0.0, 0.0, np.nan, np.inf, -np.inf, 1.0, -1.0, 2.0])
    x = np.concatenate([special, rng.standard_normal(200)])
    for lo, hi in ((-0.0, 0.0), (0.0, 1.0), (-1.0, 2.0), (-0.0, np.inf)):
        assert clip(x, lo, hi).tobytes() == np.clip(x, lo, hi).tobytes()
    xy = rng.uniform(-5.0, 15.0, (50, 2))
    hi = np.array([10.0, 8.0])
    assert clip(xy, 0.0, hi).tobytes() == np.clip(xy, 0.0, hi).tobytes()
    for k in range(1, 9):
        for shape in ((k,), (300, k), (2, 3, 7, k)):
            v = rng.standard_normal(shape) * 10.0 ** rng.uniform(-4, 4, shape)
            assert norm(v).tobytes() == np.linalg.norm(v, axis=-1).tobytes()


def test_is_connected_agrees_with_the_algebraic_connectivity() -> None:
    """The reachability test must give algebraic_connectivity > 1e-9 for random graphs and for
    the hardest connected case, a chain (the smallest lambda_2 for its size)."""
    from auvlab.tasks.rewards import algebraic_connectivity, is_connected

    rng = np.random.default_rng(9)
    for n in range(2, 17):
        for scale in (40.0, 120.0, 400.0):
            p = rng.uniform(0.0, scale, (300, n, 3))
            np.testing.assert_array_equal(is_connected(p, 60.0),
                                          algebraic_connectivity(p, 60.0) > 1e-9)
        chain = np.zeros((2, n, 3))
        chain[0, :, 0] = 59.0 * rng.permutation(n)  # connected only through every link
        chain[1, :, 0] = 61.0 * rng.permutation(n)  # no link at all
        np.testing.assert_array_equal(is_connected(chain, 60.0), [True, False])
        assert algebraic_connectivity(chain, 60.0)[0] > 1e-3
    assert is_connected(np.zeros((3, 1, 3)), 60.0).all()  # one AUV: connected
