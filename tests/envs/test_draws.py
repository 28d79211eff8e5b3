"""poisson_rows draws exactly what each environment's own Generator.poisson would."""

import numpy as np
import pytest

from auvlab.envs.draws import poisson_rows


def _pair(n: int) -> tuple[list[np.random.Generator], list[np.random.Generator]]:
    return ([np.random.default_rng(100 + i) for i in range(n)],
            [np.random.default_rng(100 + i) for i in range(n)])


def _assert_poisson_as_numpy(ours: list[np.random.Generator], ref: list[np.random.Generator],
                             lam: np.ndarray, active: np.ndarray, rounds: int) -> None:
    """``rounds`` calls of poisson_rows on ``ours`` equal each active row's own
    ``Generator.poisson`` on ``ref`` (inactive rows 0), and leave the generators where NumPy
    leaves them."""
    for _ in range(rounds):
        got = poisson_rows(ours, lam, active)
        want = np.zeros_like(got)
        for e in np.flatnonzero(active):
            want[e] = ref[e].poisson(lam[e])
        np.testing.assert_array_equal(got, want)
        assert got.dtype == np.int64 and not got[~active].any()
    assert all(a.random() == b.random() for a, b in zip(ours, ref, strict=True))


def test_bit_identical_to_numpy_counts_and_states() -> None:
    ours, ref = _pair(7)
    lam = np.random.default_rng(0).uniform(0.0, 9.99, (7, 5, 3))
    lam[0, 0, 0] = 0.0  # NumPy returns 0 without drawing
    lam[1, :, :] = 9.99  # near the multiplication method's limit: long products
    active = np.array([True, True, False, True, True, False, True])
    _assert_poisson_as_numpy(ours, ref, lam, active, rounds=300)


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
    for bad in (-1.0, np.nan, 1e300):
        with pytest.raises(ValueError, match="lam"):
            poisson_rows(gens, np.array([[1.0], [bad]]), np.ones(2, dtype=bool))
    # an inactive row draws nothing, so its means are not checked
    got = poisson_rows(gens, np.array([[1.0], [np.nan]]), np.array([True, False]))
    assert got[1, 0] == 0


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
    k = _poisson(ctypes.cast(cb, ctypes.c_void_p).value, 0, 0, 20.0)
    assert k >= 0


# --------------------------------------------------------------------------- threaded rows
def test_poisson_threaded_rows_bit_identical() -> None:
    """From PARALLEL_ROWS rows on the rows run on numba's threads: still NumPy's numbers."""
    from auvlab.envs.draws import PARALLEL_ROWS

    n = 2 * PARALLEL_ROWS
    ours, ref = _pair(n)
    lam = np.random.default_rng(1).uniform(0.0, 30.0, (n, 6))
    active = np.ones(n, dtype=bool)
    active[5] = False
    _assert_poisson_as_numpy(ours, ref, lam, active, rounds=50)


def test_shared_generator_draws_in_row_order() -> None:
    """Rows that share one generator must not race: they draw one after another, in row order,
    exactly as the per-row NumPy loop does."""
    from auvlab.envs.draws import PARALLEL_ROWS, standard_normal_rows

    n = 2 * PARALLEL_ROWS
    g, h = np.random.default_rng(5), np.random.default_rng(5)
    lam = np.full((n, 3), 4.0)
    got = poisson_rows([g] * n, lam, np.ones(n, dtype=bool))
    np.testing.assert_array_equal(got, np.stack([h.poisson(row) for row in lam]))
    out = np.zeros((n, 4))
    standard_normal_rows([g] * n, out, np.ones(n, dtype=bool))
    np.testing.assert_array_equal(out, h.standard_normal((n, 4)))


# --------------------------------------------------------------------------- standard normals
@pytest.mark.parametrize("n", [2, 6, 64])  # the compiled fill: one thread (2, 6), threaded (64)
def test_standard_normal_rows_bit_identical(n: int) -> None:
    from auvlab.envs.draws import standard_normal_rows

    ours, ref = _pair(n)
    active = np.ones(n, dtype=bool)
    active[1] = False
    for m in (1, 7, 120):
        for _ in range(20):
            got = np.full((n, m), -7.0)
            standard_normal_rows(ours, got, active)
            want = np.full((n, m), -7.0)
            for e in np.flatnonzero(active):
                ref[e].standard_normal(out=want[e])
            np.testing.assert_array_equal(got, want)  # inactive rows untouched
    assert all(a.random() == b.random() for a, b in zip(ours, ref, strict=True))


def test_standard_normal_rows_compiled_from_threshold(monkeypatch: pytest.MonkeyPatch) -> None:
    """Below COMPILED_NORMAL_ROWS active rows NumPy's own per-row call runs; from it on, the
    compiled fill (so the bit-identity tests above cover both paths; the Python loop is also
    what runs where NumPy does not export its fill function, tested below)."""
    import auvlab.envs.draws as draws

    calls = []
    kern = draws._normal_rows_serial
    monkeypatch.setattr(draws, "_normal_rows_serial", lambda *a: calls.append(1) or kern(*a))
    k = draws.COMPILED_NORMAL_ROWS
    assert k >= 1
    for n, compiled in ((k - 1, False), (k, True)) if k > 1 else ((1, True), (3, True)):
        calls.clear()
        ours, ref = _pair(n)
        got = np.zeros((n, 5))
        draws.standard_normal_rows(ours, got, np.ones(n, dtype=bool))
        np.testing.assert_array_equal(got, np.stack([g.standard_normal(5) for g in ref]))
        assert bool(calls) is compiled


def test_standard_normal_rows_other_bit_generators_and_views() -> None:
    from auvlab.envs.draws import standard_normal_rows

    def gens() -> list[np.random.Generator]:
        return [np.random.Generator(np.random.SFC64(3)), np.random.Generator(np.random.MT19937(4)),
                np.random.Generator(np.random.Philox(5)),
                np.random.Generator(np.random.PCG64DXSM(6))]

    ours, ref = gens(), gens()
    noise = np.zeros((8, 5, 3))  # 4 envs x 2 AUVs, as the environments lay it out
    standard_normal_rows(ours, noise.reshape(4, -1), np.ones(4, dtype=bool))
    want = np.zeros((8, 5, 3))
    for e, g in enumerate(ref):
        g.standard_normal(out=want[2 * e:2 * e + 2])
    np.testing.assert_array_equal(noise, want)


def test_standard_normal_rows_fallback_and_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without NumPy's exported fill function the per-row loop gives the same numbers; a wrong
    shape or dtype names the problem."""
    import auvlab.envs.draws as draws

    ours, ref = _pair(4)
    fast = np.zeros((4, 9))
    draws.standard_normal_rows(ours, fast, np.ones(4, dtype=bool))
    monkeypatch.setattr(draws, "_NORMAL_FILL", 0)
    slow = np.zeros((4, 9))
    draws.standard_normal_rows(ref, slow, np.ones(4, dtype=bool))
    np.testing.assert_array_equal(fast, slow)
    with pytest.raises(ValueError, match="C-contiguous float64"):
        draws.standard_normal_rows(ours, np.zeros((4, 9), dtype=np.float32), np.ones(4, bool))
    with pytest.raises(ValueError, match="row axis"):
        draws.standard_normal_rows(ours, np.zeros((3, 9)), np.ones(3, dtype=bool))
    frozen = np.zeros((4, 9))
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="read-only"):
        draws.standard_normal_rows(ours, frozen, np.ones(4, dtype=bool))


def test_numpy_fill_function_is_used() -> None:
    """NumPy's wheels export random_standard_normal_fill (1.26 to 2.4 at least), so the compiled
    path is the one that runs; should a build stop exporting it, this fails rather than letting
    the environments slow down unnoticed."""
    import sys

    from auvlab.envs.draws import NORMAL_FILL_COMPILED

    if sys.platform != "linux":  # the symbol export is checked where CI runs
        pytest.skip(f"NumPy's symbol exports are only checked on Linux, not {sys.platform}")
    assert NORMAL_FILL_COMPILED


def test_row_generators_cache_follows_assignment() -> None:
    """RowGenerators keeps the C addresses of the generator each row holds now: after a row is
    given a new generator the draws come from that one, exactly as from the list."""
    from auvlab.envs.draws import PARALLEL_ROWS, RowGenerators, standard_normal_rows

    n = PARALLEL_ROWS + 4
    shared = np.random.default_rng(1)
    rows = RowGenerators([shared] * n)
    assert len(rows) == n and rows[3] is shared and not rows.distinct()
    fresh = [np.random.default_rng(200 + e) for e in range(n)]
    for e, g in enumerate(fresh):
        rows[e] = g
    assert rows.distinct() and list(rows) == fresh
    ref = [np.random.default_rng(200 + e) for e in range(n)]
    lam = np.full((n, 6), 2.5)
    np.testing.assert_array_equal(poisson_rows(rows, lam, np.ones(n, dtype=bool)),
                                  np.stack([g.poisson(r) for g, r in zip(ref, lam, strict=True)]))
    pick = np.array([5, 2, 9, 11, 0])
    sub = rows.take(pick)
    assert [sub[i] for i in range(len(pick))] == [fresh[e] for e in pick]
    assert rows.take(np.arange(n)) is rows
    got = np.zeros((len(pick), 3))
    standard_normal_rows(sub, got, np.ones(len(pick), dtype=bool))
    np.testing.assert_array_equal(got, np.stack([ref[e].standard_normal(3) for e in pick]))


def test_row_generators_take_keeps_the_given_order() -> None:
    """take(permutation) is a new object whose rows (and addresses) follow the permutation; only
    every row in order returns the object itself."""
    from auvlab.envs.draws import RowGenerators, standard_normal_rows

    n = 9
    gens = [np.random.default_rng(300 + e) for e in range(n)]
    rows = RowGenerators(gens)
    perm = np.random.default_rng(0).permutation(n)
    sub = rows.take(perm)
    assert sub is not rows and list(sub) == [gens[e] for e in perm]
    np.testing.assert_array_equal(sub.state, rows.state[perm])
    got = np.zeros((n, 4))
    standard_normal_rows(sub, got, np.ones(n, dtype=bool))
    ref = [np.random.default_rng(300 + e) for e in range(n)]
    np.testing.assert_array_equal(got, np.stack([ref[e].standard_normal(4) for e in perm]))


def test_row_generators_copy_and_pickle_draw_from_their_own_generators() -> None:
    """A copy (or an unpickled object) must look up its own generators' addresses: drawing from
    it leaves the original's generators untouched, and both then draw the same numbers."""
    import copy
    import pickle

    from auvlab.envs.draws import PARALLEL_ROWS, RowGenerators, standard_normal_rows

    n = PARALLEL_ROWS + 2  # the threaded kernels too
    for clone in (copy.deepcopy, lambda r: pickle.loads(pickle.dumps(r))):
        rows = RowGenerators([np.random.default_rng(400 + e) for e in range(n)])
        twin = clone(rows)
        assert not np.intersect1d(twin.state, rows.state).size
        a, b = np.zeros((n, 5)), np.zeros((n, 5))
        standard_normal_rows(twin, a, np.ones(n, dtype=bool))
        standard_normal_rows(rows, b, np.ones(n, dtype=bool))
        np.testing.assert_array_equal(a, b)
        lam = np.full((n, 3), 3.0)
        np.testing.assert_array_equal(poisson_rows(twin, lam, np.ones(n, dtype=bool)),
                                      poisson_rows(rows, lam, np.ones(n, dtype=bool)))


def test_standard_normal_row_refuses_what_it_cannot_fill() -> None:
    """The compiled callers' row fill writes through a pointer, so it checks what a pointer
    write needs: a fill function, an existing row, a contiguous row, a writeable array."""
    from numba.core.errors import TypingError

    from auvlab.envs.draws import NORMAL_FILL_ADDRESS, RowGenerators, standard_normal_row

    g = RowGenerators([np.random.default_rng(1), np.random.default_rng(2)])
    out = np.zeros((2, 6))
    standard_normal_row(NORMAL_FILL_ADDRESS, g.bitgen, out, 1)
    np.testing.assert_array_equal(out[1], np.random.default_rng(2).standard_normal(6))
    assert not out[0].any()
    for fn, arr, e in ((0, out, 0), (NORMAL_FILL_ADDRESS, out, 2),
                       (NORMAL_FILL_ADDRESS, np.zeros((2, 12))[:, ::2], 0)):
        with pytest.raises(ValueError, match="standard_normal_row"):
            standard_normal_row(fn, g.bitgen, arr, e)
    ro = np.broadcast_to(np.zeros(6), (2, 6))
    with pytest.raises(TypingError):
        standard_normal_row(NORMAL_FILL_ADDRESS, g.bitgen, ro, 0)


def test_pcg64_uniforms_inline_and_other_generators_through_the_pointer() -> None:
    """NumPy's default PCG64 is drawn inline (its state's address is kept), PCG64DXSM and the
    others through ``next_double``; both give NumPy's counts and leave NumPy's states."""
    from auvlab.envs.draws import _PCG64_INLINE, RowGenerators

    assert _PCG64_INLINE  # this NumPy's PCG64 state layout is the one the inline step reads
    kinds = [np.random.PCG64, np.random.PCG64DXSM, np.random.Philox, np.random.PCG64]
    ours = [np.random.Generator(k(600 + i)) for i, k in enumerate(kinds)]
    ref = [np.random.Generator(k(600 + i)) for i, k in enumerate(kinds)]
    rows = RowGenerators(ours)
    assert [bool(a) for a in rows.pcg64] == [True, False, False, True]
    lam = np.array([[0.3, 4.0, 9.0, 12.0, 80.0]] * 4)
    _assert_poisson_as_numpy(rows, ref, lam, np.ones(4, dtype=bool), rounds=400)
    assert ours[0].bit_generator.state == ref[0].bit_generator.state
