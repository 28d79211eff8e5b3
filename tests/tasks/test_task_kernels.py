"""The compiled data-collection step equals the numpy functions it reproduces, byte for byte."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.envs.vector import DataCollectionVectorEnv
from auvlab.errors import ConfigError
from auvlab.tasks import data_collection as dc
from auvlab.tasks.kernels import TERM_NAMES
from auvlab.tasks.metrics import CommonMetrics
from conftest import NUMPY_SIMD_MAXULP, NUMPY_USES_LIBM, assert_libm_bits


class _Arrivals:
    """A generator stand-in whose Poisson draw is given (both paths see the same arrivals)."""

    def __init__(self, arrivals: np.ndarray) -> None:
        self.arrivals = arrivals

    def poisson(self, lam: np.ndarray) -> np.ndarray:
        assert lam.shape == self.arrivals.shape
        return self.arrivals


def _random_step(rng: np.random.Generator, core, nan: bool = False):  # type: ignore[no-untyped-def]
    """A random task state and step logs for ``core``, with the edge cases forced: services
    (some exactly on the node, some of an empty buffer: no hover, an immediate retarget), hover
    ends, overflows, exact score ties between nodes, close AUV pairs, AUVs outside the area and
    above the surface, zero power."""
    cfg = core.cfg
    E, N, M, K = core.n_envs, core.n_auvs, cfg.n_nodes, core.n_sub
    pos = np.empty((E, M, 3))
    pos[..., :2] = rng.uniform(10.0, 190.0, (E, M, 2))
    pos[..., 2] = rng.uniform(39.0, 58.0, (E, M))
    rates = np.asarray(cfg.arrival_rates)[rng.integers(0, 4, (E, M))]
    buffers = rng.uniform(0.0, 5000.0, (E, M))
    buffers[rng.random((E, M)) < 0.1] = 4998.0
    buffers[rng.random((E, M)) < 0.05] = 0.0
    tie = rng.random(E) < 0.3
    pos[tie, 0], rates[tie, 0], buffers[tie, 0] = pos[tie, 1], rates[tie, 1], buffers[tie, 1]
    targets = np.stack([rng.choice(M, N, replace=False) for _ in range(E)]).astype(np.int64)
    u = rng.random((E, N))
    hover = np.where(u < 0.25, 1.0, 0.0)
    hover[(u >= 0.25) & (u < 0.35)] = rng.uniform(0.01, 1.0)
    hover[(u >= 0.35) & (u < 0.5)] = rng.uniform(1.5, 80.0)
    end = rng.uniform(-20.0, 220.0, (E, N, 3))
    end[..., 2] = rng.uniform(-3.0, 62.0, (E, N))
    off = rng.normal(size=(E, N, 3))
    off *= rng.uniform(0.0, 17.99, (E, N, 1)) / np.linalg.norm(off, axis=-1, keepdims=True)
    off[rng.random((E, N)) < 0.05] = 0.0
    near = rng.random((E, N)) < 0.5
    end = np.where(near[..., None], pos[np.arange(E)[:, None], targets] + off, end)
    close = rng.random(E) < 0.3
    end[close, -1] = end[close, 0] + rng.normal(0.0, 4.0, (int(close.sum()), 3))
    huddle = rng.random(E) < 0.2  # every AUV near the first: many intrusions to sum
    end[huddle] = end[huddle, :1] + rng.normal(0.0, 4.0, (int(huddle.sum()), N, 3))
    arrivals = rng.poisson(rates)
    ei, ai = np.nonzero(rng.random((E, N)) < 0.1)
    buffers[ei, targets[ei, ai]] = 0.0
    arrivals[ei, targets[ei, ai]] = 0
    start = end + rng.normal(0.0, 1.5, (E, N, 3))
    seabed_end = end[..., 2] + rng.uniform(-1.0, 40.0, (E, N))
    positions = start[:, :, None] + np.cumsum(rng.normal(0.0, 0.1, (E, N, K + 1, 3)), axis=2)
    positions[:, :, 0] = start
    power = rng.uniform(5.0, 400.0, (E, N, K))
    power[rng.random((E, N)) < 0.1] = 0.0
    altitude = rng.uniform(-1.0, 30.0, (E, N, K))
    if nan:
        for a in (end, start, seabed_end, power, altitude, positions, pos, buffers):
            flat = a.reshape(-1)
            k = rng.integers(0, flat.size, max(1, flat.size // 50))
            flat[k] = rng.choice([np.nan, np.inf, -np.inf], k.size)
    core.state = dc.DataCollectionState(dc.NodeField(pos, rates, buffers), targets, hover,
                                        rng.integers(0, 900, E).astype(np.float64))
    core.metrics = dc.DataCollectionMetrics(
        CommonMetrics(rng.uniform(0.0, 900.0, E), rng.uniform(0.0, 1e5, (E, N)),
                      rng.uniform(0.0, 100.0, (E, N)), rng.uniform(0.0, 2e3, (E, N)),
                      rng.integers(0, 5, (E, N))),
        rng.integers(0, 30, (E, N)), rng.integers(0, 100, E))
    with np.errstate(invalid="ignore"):
        power_w = power.mean(axis=-1)
    args = (start, end, seabed_end, power, power_w, altitude, positions,
            rng.random((E, N)) < 0.1, rng.random((E, N)) < 0.1)
    return _Arrivals(arrivals), args


def _flatten(out) -> dict[str, np.ndarray]:  # type: ignore[no-untyped-def]
    state, events, terms, reward, m, weighted = out
    if weighted is None:  # the numpy path: BatchedCore.step's product
        w = dc.RewardWeights()
        weighted = {k: w.scale * getattr(w, k) * v for k, v in terms.items()}
    arrays = {"buffers": state.nodes.buffers, "targets": state.targets,
              "hover_s": state.hover_s, "time_s": state.time_s, "reward": reward,
              "m_time": m.common.time_s, "m_energy": m.common.energy_j,
              "m_danger": m.common.danger_time_s, "m_distance": m.common.distance_m,
              "m_collisions": m.common.collisions, "m_served": m.served,
              "m_overflows": m.overflows}
    arrays.update({f"event_{k}": getattr(events, k) for k in events.__slots__})
    arrays.update({f"term_{k}": v for k, v in terms.items()})
    arrays.update({f"weighted_{k}": v for k, v in weighted.items()})
    return arrays


def _check(fast: dict[str, np.ndarray], ref: dict[str, np.ndarray], nan: bool) -> None:
    assert fast.keys() == ref.keys()
    for k, a in ref.items():
        b = fast[k]
        assert a.dtype == b.dtype and a.shape == b.shape, k
        if k == "event_link_rate_bps" and not NUMPY_USES_LIBM:
            np.testing.assert_array_max_ulp(a, b, maxulp=NUMPY_SIMD_MAXULP)
        elif nan:  # NaN where numpy has NaN (the sign bit of a NaN may differ)
            np.testing.assert_array_equal(a, b, err_msg=k)
        else:
            assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes(), k


@pytest.mark.parametrize("nan", [False, True])
# 64 >= PARALLEL_ROWS: data_collection_step_parallel; the others the serial kernel
@pytest.mark.parametrize(("n_envs", "n_auvs"), [(1, 2), (2, 3), (7, 1), (64, 2), (5, 9)])
def test_compiled_step_equals_numpy_step(n_envs: int, n_auvs: int, nan: bool) -> None:
    """Every output of the compiled step (state, events, each reward term, the reward, the
    metrics, the weighted terms, the task features) has numpy's bytes, over random states
    that force every branch."""
    core = DataCollectionVectorEnv(num_envs=n_envs, n_auvs=n_auvs).core
    rng = np.random.default_rng(n_envs * 10 + n_auvs + nan)
    seen = {"served": 0, "zero_hover": 0, "retargeted": 0, "hovering": 0}
    for _ in range(max(12, 120 // n_envs)):  # enough AUV-steps for every branch
        arrivals, args = _random_step(rng, core, nan)
        state0, metrics0 = core.state, core.metrics
        with np.errstate(all="ignore"):
            ref = core._task_step_numpy(arrivals, *args)
        assert core.state is state0 and core.metrics is metrics0  # neither path mutates
        fast = core._task_step_numba(arrivals, *args)
        _check(_flatten(fast), _flatten(ref), nan)
        # o_task of this state and these events, for the observation
        assert core._features[0] is fast[0] and core._features[1] is fast[1]
        _check({"o_task": core._features[2]},
               {"o_task": dc.task_features(core.cfg, ref[0], ref[1])}, nan)
        ev = ref[1]
        seen["served"] += int(ev.served.sum())
        seen["zero_hover"] += int((ev.served & (ev.hover_assigned_s == 0.0)).sum())
        seen["retargeted"] += int(ev.retargeted.sum())
        seen["hovering"] += int(ref[0].hovering.sum())
    if not nan:
        assert min(seen.values()) > 0, seen  # every branch was taken
    assert tuple(ref[2]) == TERM_NAMES


@pytest.mark.parametrize(("n_envs", "n_auvs", "task", "steps"), [
    (4, 2, {"service_radius_m": 70.0}, 45),  # arrivals drawn in the step's kernel
    (34, 2, {"service_radius_m": 70.0}, 12),  # >= PARALLEL_ROWS: threaded arrivals first
    (2, 9, {"safe_distance_m": 150.0}, 8),  # 9 intrusions per AUV: a pairwise sum
    (1, 2, {"control_step_s": 0.005}, 4),  # 200 sub-steps: sums split in halves
])
def test_environment_runs_the_same_episode_on_both_backends(
        n_envs: int, n_auvs: int, task: dict, steps: int) -> None:
    """Observations, rewards, flags and every info field are the same bytes with the compiled
    task step and with the numpy one, through services, hovers, retargets and autoresets (a
    wide service radius makes them frequent)."""
    runs = []
    for backend in ("numba", "numpy"):
        env = DataCollectionVectorEnv(num_envs=n_envs, sea="es", n_auvs=n_auvs, episode_s=30.0,
                                      task=task)
        env.core.task_backend = backend
        rng = np.random.default_rng(2)
        out = [env.reset(seed=11)]
        for _ in range(steps):
            out.append(env.step(rng.uniform(-1.0, 1.0, env.action_space.shape)))
        runs.append(out)
    served = 0
    for a, b in zip(*runs, strict=True):
        for x, y in zip(a, b, strict=True):
            if isinstance(x, dict):
                assert x.keys() == y.keys()
                for k in x:
                    xv, yv = x[k], y[k]
                    if isinstance(xv, dict):
                        for kk in xv:
                            assert np.asarray(xv[kk]).tobytes() == np.asarray(yv[kk]).tobytes()
                    else:
                        assert np.asarray(xv).tobytes() == np.asarray(yv).tobytes(), k
                served += int(np.sum(x.get("served", 0)))
            else:
                assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
    if "service_radius_m" in task:
        assert served >= 5
    if "safe_distance_m" in task:
        assert (runs[0][-1][-1]["reward_terms"]["collision"] < 0.0).all()


def test_unknown_task_backend_names_the_attribute() -> None:
    env = DataCollectionVectorEnv(num_envs=1, episode_s=5.0)
    env.reset(seed=0)
    env.core.task_backend = "cuda"
    with pytest.raises(ConfigError, match="task_backend"):
        env.step(np.zeros(env.action_space.shape))


@pytest.mark.parametrize("n_auvs", [1, 2, 3, 5])
def test_compiled_contact_equals_numpy_contact(n_auvs: int) -> None:
    """Pairs placed around the crash distance, on the sub-step grid and between grid points, on a
    strided view as the environment passes it."""
    from auvlab.tasks.kernels import auv_contact as compiled
    from auvlab.tasks.metrics import auv_contact

    rng = np.random.default_rng(n_auvs)
    log = np.empty((300, n_auvs, 20, 6))  # the sub-step log's layout: positions are a view
    log[..., :3] = rng.uniform(0.0, 60.0, (300, n_auvs, 20, 3))
    d = rng.normal(size=(150, 20, 3))
    d *= rng.uniform(4.9, 5.1, (150, 20, 1)) / np.linalg.norm(d, axis=-1, keepdims=True)
    log[::2, 0, :, :3] = log[::2, -1, :, :3] + d  # every other env: a pair about 5 m apart
    pos = log[..., :3]
    for crash in (5.0, 2.0, 0.0):
        ref = auv_contact(pos, crash)
        assert np.array_equal(compiled(pos, crash), ref)
    hits = auv_contact(pos, 5.0).sum()
    assert n_auvs == 1 or 0 < hits < pos.shape[0] * n_auvs  # a mix of contact and none


@pytest.mark.parametrize("hover_rows", [0, 3])
def test_compiled_drag_fit_power_equals_numpy_model(hover_rows: int) -> None:
    """Every sub-step power and the step means have the numpy model's bytes, over speeds from
    standstill (and -0.0) through the envelope to where η is floored."""
    from auvlab.tasks.energy import EnergyParams, drag_fit_power
    from auvlab.tasks.kernels import drag_fit_constants
    from auvlab.tasks.kernels import drag_fit_power as compiled

    params = EnergyParams()
    rng = np.random.default_rng(hover_rows)
    speed = np.abs(rng.normal(1.5, 1.0, (64, 20)))
    speed[0, :4] = [0.0, -0.0, 3.3, 6.0]
    hv = np.zeros(64, dtype=bool)
    hv[rng.choice(64, hover_rows, replace=False)] = True
    ref = drag_fit_power(params, speed, hv[:, None])
    p, mean = compiled(speed, hv, drag_fit_constants(params))
    assert_libm_bits(p, ref)  # pow(V, 3)
    assert_libm_bits(mean, ref.mean(axis=-1))


def test_a_mean_numpy_refuses_gets_numpys_error() -> None:
    """The compiled draw hands a mean outside NumPy's range back to NumPy, whose own message
    reaches the caller (nothing is drawn first)."""
    env = DataCollectionVectorEnv(num_envs=2, episode_s=5.0, task={"arrival_rates": (1e19,)})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="lam value too large"):
        env.step(np.zeros(env.action_space.shape))


def test_compiled_sum_and_extrema_are_numpys() -> None:
    """The kernels' sum is ``np.add.reduce`` to the bit at every length (pairwise blocks, halves
    above 128 items, strided views, all -0.0), and their max/min are ``np.maximum``/``np.minimum``
    on NaN, infinities and signed-zero ties."""
    from auvlab.tasks.kernels import _max, _min, _sum

    rng = np.random.default_rng(0)
    for n in [*range(0, 300), 1000, 1023, 5000]:
        x = rng.normal(size=2 * n) * 10.0 ** rng.uniform(-5, 5, 2 * n)
        for a in (x[:n], x[::2], -0.0 * np.abs(x[:n])):
            assert np.float64(_sum(a)).tobytes() == np.add.reduce(a).tobytes(), n
    vals = [0.0, -0.0, 1.0, -1.0, np.nan, -np.nan, np.inf, -np.inf]
    for a in vals:
        for b in vals:
            assert np.float64(_max(a, b)).tobytes() == np.maximum(a, b).tobytes()
            assert np.float64(_min(a, b)).tobytes() == np.minimum(a, b).tobytes()
