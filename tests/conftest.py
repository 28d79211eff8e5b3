"""Shared test setup: one torch thread (2 shared cores), repository paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy._core._multiarray_umath import __cpu_features__

ROOT = Path(__file__).resolve().parents[1]
# With AVX-512 numpy may call its own SIMD log10/log2/pow/atan2 where the compiled kernels call
# libm's (auvlab.tasks.kernels): the kernel-equality tests then allow NUMPY_SIMD_MAXULP ulp.
NUMPY_USES_LIBM = not __cpu_features__.get("AVX512_SKX", False)
#: Where it does not, NumPy's own AVX-512 float64 log10/pow/atan2 differ from libm by up to
#: this many ulp (3 seen on 2026-12-25, the first AVX-512 machine here; NumPy's accuracy tests
#: allow 4 for its SIMD float64 functions).
NUMPY_SIMD_MAXULP = 4
DATA = ROOT / "tests" / "data"


def pytest_configure(config: pytest.Config) -> None:
    try:
        import torch
    except ImportError:  # torch is a declared dependency; tolerate its absence in pure-sim runs
        return
    torch.set_num_threads(1)


def assert_libm_bits(a: np.ndarray, b: np.ndarray) -> None:
    """``a`` and ``b`` have the same bytes, or (where numpy does not use libm) lie within
    :data:`NUMPY_SIMD_MAXULP` ulp."""
    if NUMPY_USES_LIBM:
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    else:
        np.testing.assert_array_max_ulp(a, b, maxulp=NUMPY_SIMD_MAXULP)
