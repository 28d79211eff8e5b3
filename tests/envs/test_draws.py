"""poisson_rows draws exactly what each environment's own Generator.poisson would."""

import numpy as np
import pytest

from auvlab.envs.draws import poisson_rows


def _pair(n: int) -> tuple[list[np.random.Generator], list[np.random.Generator]]:
    return ([np.random.default_rng(100 + i) for i in range(n)],
            [np.random.default_rng(100 + i) for i in range(n)])


def test_bit_identical_to_numpy_counts_and_states() -> None:
    ours, ref = _pair(7)
    lam = np.random.default_rng(0).uniform(0.0, 9.99, (7, 5, 3))
    lam[0, 0, 0] = 0.0  # NumPy returns 0 without drawing
    lam[1, :, :] = 9.99  # near the multiplication method's limit: long products
    active = np.array([True, True, False, True, True, False, True])
    for _ in range(300):
        got = poisson_rows(ours, lam, active)
        want = np.zeros_like(got)
        for e in np.flatnonzero(active):
            want[e] = ref[e].poisson(lam[e])
        np.testing.assert_array_equal(got, want)
        assert got.dtype == np.int64 and not got[~active].any()
    # the generators are left exactly where NumPy leaves them
    assert all(a.random() == b.random() for a, b in zip(ours, ref, strict=True))


def test_ptrs_range_bit_identical() -> None:
    """lam >= 10 (NumPy's PTRS, with its rejection and log-gamma branches) and the switch."""
    ours, ref = _pair(4)
    lam = np.array([[10.0, 12.0, 9.999999], [10.5, 40.0, 1e3], [1e6, 3.0, 11.0],
                    [25.0, 0.0, 1e12]])
    active = np.ones(4, dtype=bool)
    for _ in range(3000):
        got = poisson_rows(ours, lam, active)
        want = np.stack([g.poisson(row) for g, row in zip(ref, lam, strict=True)])
        np.testing.assert_array_equal(got, want)
    assert all(a.random() == b.random() for a, b in zip(ours, ref, strict=True))


def test_invalid_lam_raises_numpys_error() -> None:
    gens, _ = _pair(2)
    with pytest.raises(ValueError, match="lam"):
        poisson_rows(gens, np.array([[1.0], [-1.0]]), np.ones(2, dtype=bool))


def test_other_bit_generators_and_shapes() -> None:
    ours = [np.random.Generator(np.random.SFC64(3)), np.random.Generator(np.random.MT19937(4))]
    ref = [np.random.Generator(np.random.SFC64(3)), np.random.Generator(np.random.MT19937(4))]
    lam = np.array([[[0.5, 15.0]], [[3.0, 120.0]]])  # 3-D: rows, then any shape
    for _ in range(200):
        got = poisson_rows(ours, lam, np.ones(2, dtype=bool))
        np.testing.assert_array_equal(got, np.stack([g.poisson(row) for g, row in zip(
            ref, lam, strict=True)]))
    with pytest.raises(ValueError, match="row axis"):
        poisson_rows(ours, lam, np.ones(3, dtype=bool))


def test_a_zero_uniform_is_rejected_as_numpy_does() -> None:
    """PTRS divides by 0.5 - |U - 0.5| = 0 when a uniform is exactly 0.0: NumPy gets -inf and a
    negative k and draws again; the compiled draw must do the same, not raise."""
    import ctypes

    from auvlab.envs.draws import _poisson

    seq = iter([0.0, 0.5] + [0.25, 0.5] * 1000)
    cb = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p)(lambda _state: next(seq))
    k = _poisson(ctypes.cast(cb, ctypes.c_void_p).value, 0, 20.0)
    assert k >= 0
