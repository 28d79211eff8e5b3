"""Rejection sampling of separated start positions, shared by both tasks' resets.

Each task supplies a ``draw`` callable that makes one batch of candidate positions and says which
are acceptable (inside the area, clear of obstacles, ...); :func:`place_separated` places the
AUVs one after another, redrawing only where no acceptable candidate far enough from the AUVs
already placed has been found yet. The generator consumption is one ``draw()`` per attempt, so
the same generator state gives the same placement.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from auvlab.errors import SimulationError

__all__ = ["MAX_DRAWS", "CandidateDraw", "place_separated"]

MAX_DRAWS = 10_000
"""Attempts per AUV before :func:`place_separated` gives up."""

CandidateDraw = Callable[[], tuple[NDArray[np.float64], NDArray[np.bool_]]]
"""``draw() -> (candidates (n_envs, 2) [m], acceptable (n_envs,) bool)``."""


def place_separated(
    draw: CandidateDraw,
    n_envs: int,
    n_auvs: int,
    separation_m: float,
    failure: Callable[[int], str],
    max_draws: int = MAX_DRAWS,
) -> NDArray[np.float64]:
    """Horizontal positions of ``n_auvs`` AUVs per env, pairwise ≥ ``separation_m`` apart.

    Args:
        draw: candidate generator (see :data:`CandidateDraw`), called once per attempt.
        n_envs: number of environments.
        n_auvs: AUVs per environment, placed in index order.
        separation_m: minimum horizontal distance to the AUVs placed before [m].
        failure: message of the error for AUV ``i``.
        max_draws: attempts per AUV.

    Returns:
        (n_envs, n_auvs, 2) north-east positions [m].

    Raises:
        SimulationError: AUV ``i`` found no place in ``max_draws`` attempts (``failure(i)``).
    """
    xy = np.zeros((n_envs, n_auvs, 2))
    for i in range(n_auvs):
        todo = np.ones(n_envs, dtype=bool)
        for _ in range(max_draws):
            cand, ok = draw()
            if i > 0:
                gap = np.linalg.norm(xy[:, :i] - cand[:, None], axis=-1).min(axis=-1)
                ok = ok & (gap >= separation_m)
            take = todo & ok
            xy[take, i] = cand[take]
            todo &= ~take
            if not todo.any():
                break
        else:
            raise SimulationError(failure(i))
    return xy
