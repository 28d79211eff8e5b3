"""Shared test setup: one torch thread (2 shared cores), repository paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy._core._multiarray_umath import __cpu_features__

ROOT = Path(__file__).resolve().parents[1]
# With AVX-512 numpy may call its own SIMD log10/log2/pow/atan2 where the compiled kernels call
# libm's (auvlab.tasks.kernels): the kernel-equality tests then allow one ulp on those values.
NUMPY_USES_LIBM = not __cpu_features__.get("AVX512_SKX", False)
DATA = ROOT / "tests" / "data"


def pytest_configure(config: pytest.Config) -> None:
    try:
        import torch
    except ImportError:  # torch is a declared dependency; tolerate its absence in pure-sim runs
        return
    torch.set_num_threads(1)


def assert_libm_bits(a: np.ndarray, b: np.ndarray) -> None:
    """``a`` and ``b`` have the same bytes, or (where numpy does not use libm) lie within 1 ulp."""
    if NUMPY_USES_LIBM:
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    else:
        np.testing.assert_array_max_ulp(a, b, maxulp=1)
