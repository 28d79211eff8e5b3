"""Benchmark cases for the water-velocity query (wired into ``auvlab bench sim``).

Each record is ``{case, batch, waves, backend, queries_per_s}``: point queries per second of the
ES sea (100 components plus current) for one vehicle (the scalar kernel in a numba loop, as a
fused vehicle kernel calls it) and for a batch (``water_velocity_batch_into`` on all threads,
and the numpy reference).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numba import njit

from auvlab.sim.sea.kernels import water_velocity_batch_into, water_velocity_point
from auvlab.sim.sea.states import build_sea, sea_preset

__all__ = ["bench_water_velocity"]


@njit(cache=True)
def _point_loop(sea: np.ndarray, n: int, dt: float) -> float:
    acc = 0.0
    x = 10.0
    for i in range(n):
        vn, ve, _ = water_velocity_point(sea, x, 20.0, 10.0, i * dt)
        x += 0.1 * dt  # the vehicle moves, so nothing is loop-invariant
        acc += vn + ve
    return acc


def _rate(fn: Any, queries: int, min_time: float) -> float:
    fn()  # warm up (compile, caches)
    reps, elapsed = 0, 0.0
    t0 = time.perf_counter()
    while elapsed < min_time:
        fn()
        reps += 1
        elapsed = time.perf_counter() - t0
    return queries * reps / elapsed


def bench_water_velocity(quick: bool = True) -> list[dict[str, Any]]:
    """Measure water-velocity queries per second.

    Args:
        quick: short timings (~0.1 s per case) instead of ~1 s.

    Returns:
        One record per case: ``case``, ``batch``, ``waves`` (True), ``backend``,
        ``queries_per_s``.
    """
    min_time = 0.1 if quick else 1.0
    rng = np.random.default_rng(0)
    sea = build_sea(sea_preset("es"), 45.0, rng)
    packed = sea.packed
    out: list[dict[str, Any]] = []
    n_point = 20_000
    out.append({"case": "water_velocity_point", "batch": 1, "waves": True, "backend": "numba",
                "queries_per_s": _rate(lambda: _point_loop(packed, n_point, 0.05), n_point,
                                       min_time)})
    for batch in (1024,):
        pos = np.column_stack([rng.uniform(0, 200, batch), rng.uniform(0, 200, batch),
                               rng.uniform(0, 50, batch)])
        res = np.empty_like(pos)
        out.append({"case": "water_velocity_batch", "batch": batch, "waves": True,
                    "backend": "numba",
                    "queries_per_s": _rate(lambda p=pos, r=res: water_velocity_batch_into(
                        packed, p, 1.0, r), batch, min_time)})
        out.append({"case": "water_velocity_batch", "batch": batch, "waves": True,
                    "backend": "numpy",
                    "queries_per_s": _rate(lambda p=pos: sea.water_velocity(p, 1.0), batch,
                                           min_time)})
    return out
