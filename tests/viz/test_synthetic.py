"""Synthetic records: seeded, labelled synthetic, and plausible against the task facts."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.errors import ConfigError
from auvlab.viz.synthetic import ALTITUDE, SERVICE_RADIUS, synthetic_record


@pytest.mark.parametrize("task", ["data_collection", "target_tracking"])
def test_same_seed_same_record(task: str) -> None:
    a, b = synthetic_record(task, 5, n_steps=60), synthetic_record(task, 5, n_steps=60)
    c = synthetic_record(task, 6, n_steps=60)
    np.testing.assert_array_equal(a.pos, b.pos)
    assert not np.array_equal(a.seabed_depth, c.seabed_depth)
    assert a.metadata["synthetic"] is True and a.synthetic
    assert a.n_auv == 2 and a.task == task


def test_data_collection_facts() -> None:
    r = synthetic_record("data_collection", 0, n_steps=200)
    assert r.nodes is not None and r.nodes.shape == (60, 3)
    assert r.seabed_depth.min() == pytest.approx(39.3)
    assert r.seabed_depth.max() == pytest.approx(58.2)
    np.testing.assert_allclose(r.nodes[:, 2], r.seabed_at(r.nodes[:, 0], r.nodes[:, 1]))
    assert r.service_t is not None and r.service_t.size >= 3
    for t, m, a in zip(r.service_t, r.service_node, r.service_auv, strict=True):
        k = int(np.searchsorted(r.t, t))
        assert np.linalg.norm(r.pos[k, a] - r.nodes[m]) < SERVICE_RADIUS
    altitude = r.seabed_at(r.pos[..., 0], r.pos[..., 1]) - r.pos[..., 2]
    assert np.median(altitude) == pytest.approx(ALTITUDE, abs=1.0)


def test_target_tracking_facts() -> None:
    r = synthetic_record("target_tracking", 0, n_steps=200)
    assert r.obstacles is not None and r.obstacles.shape == (3, 3)
    assert r.target is not None and r.usv is not None and r.wave_eta is not None
    assert 15.0 < r.target[:, 2].mean() < 25.0
    gap = np.linalg.norm(r.pos[:, :, None, :2] - r.obstacles[None, None, :, :2], axis=-1)
    assert np.all(gap > r.obstacles[:, 2]), "a synthetic AUV passed through an obstacle"


def test_bad_arguments() -> None:
    with pytest.raises(ConfigError, match="choose from"):
        synthetic_record("swimming", 0)
    with pytest.raises(ConfigError, match="n_steps"):
        synthetic_record("data_collection", 0, n_steps=1)
