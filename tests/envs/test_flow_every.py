"""``flow_every``: the wave field at knots every m sub-steps, interpolated in between.

:func:`auvlab.envs.bench.flow_error` compares the flow each vehicle sub-step used (the kernel's
``log_vw``) with the wave field evaluated at that sub-step's start pose and time.
"""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.envs.bench import flow_error
from auvlab.envs.vector import DataCollectionVectorEnv
from auvlab.errors import ConfigError


def test_flow_every_one_is_the_flow_at_every_sub_step() -> None:
    """The default evaluates the field at every sub-step: zero error, bit for bit (which also
    shows that the measurement queries the poses and times the kernel used)."""
    e = flow_error(1, n_envs=3, steps=4, sea="ves")
    assert e["rms"] == 0.0 and e["max"] == 0.0 and e["flow_rms"] > 0.1


@pytest.mark.parametrize("sea", ["es", "ves"])
def test_flow_every_four_stays_within_millimetres_per_second(sea: str) -> None:
    """m = 4 (0.2 s between knots): measured RMS 0.33 / 0.65 mm/s and largest 1.3 / 2.8 mm/s
    in ES / VES (16 envs, 30 steps). Holding each knot's flow gave 13 mm/s RMS in ES; placing
    the next knot where the vehicle is instead of where it will be gave 1.3 mm/s, which the
    spacing-squared check catches."""
    e4 = flow_error(4, n_envs=4, steps=20, sea=sea)
    e2 = flow_error(2, n_envs=4, steps=20, sea=sea)
    assert 0.0 < e4["rms"] < 2e-3 and e4["max"] < 1e-2
    # linear interpolation: the error falls with the knots' spacing squared
    assert e2["rms"] < e4["rms"] / 2.5


def test_flow_every_segments_that_do_not_divide_the_sub_steps() -> None:
    """m = 3 over 20 sub-steps ends on a 2-sub-step segment (measured in VES: RMS 0.37 mm/s,
    largest 1.37; weights j/m instead of j/seg gave a largest error of 13 mm/s). From m = n_sub
    on, one segment spans the RL step, so every such m gives the same bits."""
    e3 = flow_error(3, n_envs=8, steps=20, sea="ves")
    assert 0.0 < e3["rms"] < 2e-3 and e3["max"] < 5e-3

    def rollout(m: int) -> list[np.ndarray]:
        env = DataCollectionVectorEnv(num_envs=2, sea="ves", flow_every=m,
                                      task={"control_step_s": 0.2})  # 5 sub-steps
        out = [env.reset(seed=3)[0]]
        rng = np.random.default_rng(1)
        for _ in range(4):
            out.append(env.step(rng.uniform(-1, 1, env.action_space.shape))[0])
        out.append(env.core.log_vw.copy())
        return out

    five, ten = rollout(5), rollout(10)
    assert all(np.array_equal(x, y) for x, y in zip(five, ten, strict=True))
    assert not np.array_equal(five[-1], rollout(1)[-1])


def test_flow_every_is_seeded_and_changes_the_episode() -> None:
    def run(m: int) -> list[np.ndarray]:
        env = DataCollectionVectorEnv(num_envs=2, sea="es", flow_every=m)
        obs, _ = env.reset(seed=7)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(5):
            out.append(env.step(rng.uniform(-1, 1, env.action_space.shape))[0])
        return out

    a, b, exact = run(4), run(4), run(1)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, exact, strict=True))


@pytest.mark.parametrize("bad", [0, -1, 11])
def test_flow_every_out_of_range_is_a_clear_error(bad: int) -> None:
    with pytest.raises(ConfigError, match="flow_every"):
        DataCollectionVectorEnv(num_envs=1, flow_every=bad)
