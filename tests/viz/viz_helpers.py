"""Helpers of the viz tests: small cached synthetic records and a not-blank image check.

(A module, not a ``conftest.py``: a second ``conftest`` module would shadow the top-level one
that ``tests/test_style.py`` imports by name.)
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numpy.typing import NDArray

from auvlab.viz.record import EpisodeRecord
from auvlab.viz.synthetic import synthetic_record


@cache
def dc_record() -> EpisodeRecord:
    """A synthetic data-collection episode (120 samples, seed 3)."""
    return synthetic_record("data_collection", seed=3, n_steps=120)


@cache
def tt_record() -> EpisodeRecord:
    """A synthetic target-tracking episode (120 samples, seed 3), with waves."""
    return synthetic_record("target_tracking", seed=3, n_steps=120)


def assert_not_blank(rgb: NDArray[np.uint8], min_std: float = 10.0) -> None:
    """An image has real content: pixel spread, many colours, not mostly background."""
    assert rgb.ndim == 3 and rgb.shape[2] == 3
    assert float(rgb.std()) > min_std, f"pixel std {rgb.std():.2f} <= {min_std}"
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 20
    background = np.all(rgb == rgb[0, 0], axis=-1).mean()
    assert background < 0.95, f"{background:.0%} of pixels equal the corner colour"
