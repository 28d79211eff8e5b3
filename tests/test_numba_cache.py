"""No two disk-cached numba dispatchers compile the same Python function.

numba's cache index keys an entry on the function's bytecode and signature, not on its flags,
so ``njit(cache=True, parallel=True)(f)`` and ``njit(cache=True)(f)`` share one entry: the one
compiled second loads the first's machine code (a threaded kernel then runs on one thread, or
the reverse). This walks every auvlab module - module attributes, the values of module-level
dicts, tuples and lists, and class attributes - and checks that no two distinct cached
dispatchers wrap one function, whichever modules hold them. Dispatchers made inside a function
(the law-bound closures) are not seen; they are not cached on disk.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Iterator
from typing import Any

from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

import auvlab


def _candidates(obj: Any, depth: int = 0) -> Iterator[Any]:
    yield obj
    if depth > 1:
        return
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _candidates(v, depth + 1)
    elif isinstance(obj, (tuple, list)):
        for v in obj:
            yield from _candidates(v, depth + 1)
    elif isinstance(obj, type):
        for v in vars(obj).values():
            yield from _candidates(getattr(v, "__func__", v), depth + 1)


def _cached_dispatchers() -> dict[int, tuple[Any, set[str]]]:
    """id(py_func) -> (py_func, names of the distinct cached dispatchers wrapping it)."""
    seen: dict[int, tuple[Any, dict[int, str]]] = {}
    for mod in pkgutil.walk_packages(auvlab.__path__, "auvlab."):
        if mod.name.endswith("__main__"):  # runs the CLI
            continue
        m = importlib.import_module(mod.name)
        for name, obj in list(vars(m).items()):
            for d in _candidates(obj):
                if isinstance(d, CPUDispatcher) and not isinstance(d._cache, NullCache):
                    entry = seen.setdefault(id(d.py_func), (d.py_func, {}))
                    entry[1].setdefault(id(d), f"{m.__name__}.{name}")
    return {k: (f, set(names.values())) for k, (f, names) in seen.items()}


def test_cached_dispatchers_wrap_distinct_functions() -> None:
    found = _cached_dispatchers()
    assert len(found) > 20  # the walk found the kernels
    shared = {f"{f.__module__}.{f.__qualname__}": sorted(names)
              for f, names in found.values() if len(names) > 1}
    assert not shared, f"cached dispatchers sharing one function: {shared}"


_BATCH_QUERY = """
import numpy as np
from auvlab.sim.sea.kernels import pack_sea, water_velocity_batch, water_velocity_batch_into
sea = pack_sea(*(np.ones(3),) * 8, h=40.0)
pos = np.zeros((100, 3))
out = np.empty((100, 3))
if {into}:
    water_velocity_batch_into(sea, pos, 1.0, out)
else:
    out = water_velocity_batch(sea, pos, 1.0)
assert np.allclose(out[:, :2], 3.0), out[0]
"""


def test_batch_water_velocity_loads_from_a_warm_cache(tmp_path: Any) -> None:
    """A cached njit ``water_velocity_batch`` over the cached ``water_velocity_batch_into`` and
    its cached parallel kernel segfaulted in the third fresh process sharing a cache (loaded
    from it after being compiled into it); it is plain Python now."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    for into in (True, False, False):
        res = subprocess.run([sys.executable, "-c", _BATCH_QUERY.format(into=into)], env=env,
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, (into, res.returncode, res.stderr[-500:])
