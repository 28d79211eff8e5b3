"""Throughput timing shared by the benchmarks (``auvlab bench sim`` and ``auvlab bench train``).

On this project's shared 2-core machine the same kernel's speed moves by 30% within a minute, so
a ratio between two cases timed one after the other picks up the drift between them.
:func:`best_rates` interleaves the timing windows of the cases and keeps each case's best, so
every number of one call sees the same machine.
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["best_rates"]


def best_rates(fns: dict[str, Callable[[], object]], work_per_call: float, window_s: float,
               windows: int) -> dict[str, float]:
    """Best throughput of each function [work units / s], timing windows interleaved.

    Args:
        fns: name -> a call to time; each is called once first (warm-up: compile, fill caches).
        work_per_call: work units one call does (vehicle sub-steps, updates, ...).
        window_s: length of one timing window [s]; a window is at least one call.
        windows: windows per function, taken in turn across the functions.
    """
    for fn in fns.values():
        fn()
    best = dict.fromkeys(fns, 0.0)
    for _ in range(windows):
        for name, fn in fns.items():
            calls = 0
            t0 = time.perf_counter()
            while True:
                fn()
                calls += 1
                el = time.perf_counter() - t0
                if el >= window_s:
                    break
            best[name] = max(best[name], calls * work_per_call / el)
    return best
