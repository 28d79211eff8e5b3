"""Shared episode metrics: DT counts sub-steps exactly, EC is mean power, distance adds up."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from auvlab.tasks.energy import EnergyParams, drag_fit_power
from auvlab.tasks.metrics import common_summary, danger_time, init_common, update_common


def test_danger_time_counts_exactly_the_substeps_below_10_m() -> None:
    alt = np.full((1, 2, 20), 12.0)
    alt[0, 0, [3, 4, 5]] = 9.99
    alt[0, 0, 6] = 10.0  # exactly 10 m is not below 10 m
    alt[0, 1, :] = 0.5
    dt = danger_time(alt, 0.05, 10.0)
    np.testing.assert_array_equal(np.round(dt / 0.05), [[3, 20]])
    np.testing.assert_allclose(dt, [[0.15, 1.0]], rtol=1e-12)


def _run(
    steps: int, speed: float, alt_fn: Callable[[int, int], np.ndarray]
) -> dict[str, np.ndarray]:
    k, dt = 20, 0.05
    m = init_common(1, 1)
    x = 0.0
    for s in range(steps):
        xs = x + speed * dt * np.arange(k + 1)
        pos = np.zeros((1, 1, k + 1, 3))
        pos[..., 0] = xs
        power = np.broadcast_to(drag_fit_power(EnergyParams(), speed), (1, 1, k))
        m = update_common(
            m, dt_s=dt, power_w=power, altitude_m=alt_fn(s, k), positions=pos,
            collided=np.array([[s == 3]]), danger_altitude_m=10.0,
        )
        x = xs[-1]
    return common_summary(m)


def test_ec_at_constant_1_5_mps_and_distance() -> None:
    out = _run(50, 1.5, lambda s, k: np.full((1, 1, k), 20.0))
    assert out["ec_w"][0] == pytest.approx(111.0, abs=0.5)
    assert out["distance_m"][0] == pytest.approx(75.0)
    assert out["dt_s"][0] == 0.0
    assert out["collisions"][0] == 1.0


def test_dt_over_an_episode() -> None:
    # step s has s % 4 sub-steps below 10 m: 10 steps -> (0+1+2+3)*2 + 0+1 = 13 sub-steps
    def alt(s: int, k: int) -> np.ndarray:
        a = np.full((1, 1, k), 30.0)
        a[..., : s % 4] = 5.0
        return a

    out = _run(10, 1.0, alt)
    assert out["dt_s"][0] == pytest.approx(13 * 0.05)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_auv_contact_equals_every_pair_at_every_substep(n: int) -> None:
    """auv_contact checks each pair once; it must flag exactly the AUVs that a brute-force loop
    over all ordered pairs and sub-steps flags (distances straddling the contact distance)."""
    from auvlab.tasks.metrics import auv_contact

    rng = np.random.default_rng(n)
    pos = rng.uniform(0.0, 2.0 + 2.0 * n, (40, n, 6, 3))  # pairs near the 2 m contact distance
    got = auv_contact(pos, 2.0)
    want = np.zeros((40, n), dtype=bool)
    for e in range(40):
        for a in range(n):
            for b in range(n):
                d = np.sqrt(((pos[e, a] - pos[e, b]) ** 2).sum(-1))
                want[e, a] |= a != b and bool((d < 2.0).any())
    assert got.dtype == bool and got.shape == (40, n)
    np.testing.assert_array_equal(got, want)
    assert 0 < want.sum() < want.size or n == 1


def test_path_length_is_the_sum_of_segment_norms_bit_for_bit() -> None:
    """path_length's column arithmetic must give linalg.norm's numbers exactly (the metrics of
    earlier runs stay reproducible)."""
    from auvlab.tasks.metrics import path_length

    rng = np.random.default_rng(3)
    for shape in ((1, 2, 21, 3), (64, 3, 21, 3), (5, 2, 3)):
        p = rng.standard_normal(shape) * 10.0 ** rng.uniform(-3, 3, shape)
        want = np.linalg.norm(np.diff(p, axis=-2), axis=-1).sum(axis=-1)
        np.testing.assert_array_equal(path_length(p), want)
