"""No two disk-cached numba dispatchers compile the same Python function.

numba's cache index keys an entry on the function's bytecode and signature, not on its flags,
so ``njit(cache=True, parallel=True)(f)`` and ``njit(cache=True)(f)`` share one entry: the one
compiled second loads the first's machine code (a threaded kernel then runs on one thread, or
the reverse). This walks every auvlab module and checks that cached dispatchers are distinct.
"""

from __future__ import annotations

import importlib
import pkgutil

from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

import auvlab


def _cached_dispatchers() -> dict[str, list[str]]:
    by_func: dict[str, list[str]] = {}
    for mod in pkgutil.walk_packages(auvlab.__path__, "auvlab."):
        if mod.name.endswith("__main__"):  # runs the CLI
            continue
        m = importlib.import_module(mod.name)
        for name, obj in vars(m).items():
            if isinstance(obj, CPUDispatcher) and not isinstance(obj._cache, NullCache):
                f = obj.py_func
                key = f"{f.__module__}.{f.__qualname__}"
                if f"{m.__name__}.{name}" not in by_func.setdefault(key, []):
                    by_func[key].append(f"{m.__name__}.{name}")
    return by_func


def test_cached_dispatchers_wrap_distinct_functions() -> None:
    by_func = _cached_dispatchers()
    assert len(by_func) > 20  # the walk found the kernels
    shared = {}
    for func, names in by_func.items():
        # the same dispatcher re-exported by another module is fine; two dispatchers are not
        owners = {n for n in names if n.rsplit(".", 1)[0] == func.rsplit(".", 1)[0]}
        if len(owners) > 1:
            shared[func] = sorted(owners)
    assert not shared, f"cached dispatchers sharing one function: {shared}"
