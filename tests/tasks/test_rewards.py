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
