"""Gymnasium, PettingZoo and VectorEnv adapters: checkers, determinism, spaces, solvability."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import auvlab.envs
from auvlab.envs.data_collection import DataCollectionEnv
from auvlab.envs.parallel import DataCollectionParallelEnv, TargetTrackingParallelEnv
from auvlab.envs.vector import DataCollectionVectorEnv, TargetTrackingVectorEnv
from auvlab.errors import ConfigError

IDS = list(auvlab.envs.ENV_IDS)
SHORT = {"episode_s": 12.0}


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_checkers(env_id: str) -> None:
    env = gym.make(env_id, **SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)
        check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)


@pytest.mark.parametrize("cls", [DataCollectionParallelEnv, TargetTrackingParallelEnv])
def test_pettingzoo_parallel_api(cls: type) -> None:
    parallel_api_test(cls(**SHORT), num_cycles=20)


def test_pettingzoo_state_is_the_agents_observations() -> None:
    env = DataCollectionParallelEnv(n_auvs=3, **SHORT)
    with pytest.raises(ConfigError, match="reset"):
        env.state()
    obs, _ = env.reset(seed=3)
    for _ in range(2):
        st = env.state()
        assert st.shape == env.state_space.shape and env.state_space.contains(st)
        assert np.array_equal(st, np.concatenate([obs[a] for a in env.possible_agents]))
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})


def test_registered_with_vector_entry_point() -> None:
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.vector_entry_point is not None and spec.max_episode_steps == 1000
    venv = gym.make_vec(IDS[0], num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
    assert isinstance(venv, DataCollectionVectorEnv)


def _rollout(env: gym.Env, seed: int, n: int) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        out += [obs, np.array([r])]
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("sea", ["es"])
def test_same_seed_same_episode_bit_for_bit(env_id: str, sea: str) -> None:
    a = _rollout(gym.make(env_id, sea=sea, usbl=True, **SHORT), 7, 30)
    b = _rollout(gym.make(env_id, sea=sea, usbl=True, **SHORT), 7, 30)
    c = _rollout(gym.make(env_id, sea=sea, usbl=True, **SHORT), 8, 30)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("controller", ["s-surface", "pid", "pvs", "ideal"])
def test_observation_stays_in_space(env_id: str, controller: str) -> None:
    env = gym.make(env_id, sea="ves", controller=controller, usbl=True, episode_s=25.0)
    obs, _ = env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(40):
        assert env.observation_space.contains(obs)
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert math.isfinite(r)
        terms = info["reward_terms"]
        weighted = sum(info["reward_weighted"][k] for k in terms)
        np.testing.assert_allclose(weighted, info["reward_per_auv"], rtol=1e-12, atol=1e-12)
        if term or trunc:
            obs, _ = env.reset()


@pytest.mark.parametrize("task", ["data_collection", "target_tracking"])
def test_vector_env_equals_single_envs(task: str) -> None:
    vcls = {"data_collection": DataCollectionVectorEnv,
            "target_tracking": TargetTrackingVectorEnv}[task]
    env_id = {"data_collection": IDS[0], "target_tracking": IDS[1]}[task]
    n, steps = 3, 14
    venv = vcls(num_envs=n, sea="es", episode_s=6.0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, n, venv.single_action_space.shape[0]))
    vo, _ = venv.reset(seed=10)
    v_obs, v_rew, v_done = [vo], [], []
    for k in range(steps):
        o, r, te, tr, _ = venv.step(actions[k])
        v_obs.append(o)
        v_rew.append(r)
        v_done.append(te | tr)
    for i in range(n):
        env = gym.make(env_id, sea="es", episode_s=6.0).unwrapped
        o, _ = env.reset(seed=10 + i)
        np.testing.assert_array_equal(o, v_obs[0][i])
        done = False
        for k in range(steps):
            if done:  # NEXT_STEP autoreset: this step resets, action ignored
                o, _ = env.reset()
                r, done = 0.0, False
            else:
                o, r, te, tr, _ = env.step(actions[k, i])
                done = te or tr
            np.testing.assert_array_equal(o, v_obs[k + 1][i])
            assert r == v_rew[k][i]
            assert done == v_done[k][i]


def _waypoint_policy(env: DataCollectionEnv) -> np.ndarray:
    """Head for the target node: yaw rate ∝ bearing error, pitch ∝ depth error, full rpm."""
    core = env.core
    goal = core._goal(np.array([0]))[0]  # (N, 3) target nodes
    eta = core.eta
    act = np.zeros((core.n_auvs, 3))
    for i in range(core.n_auvs):
        d = goal[i] - eta[i, :3]
        bearing = math.atan2(d[1], d[0])
        err = (bearing - eta[i, 5] + math.pi) % (2 * math.pi) - math.pi
        z_goal = min(goal[i, 2], core.seabed(eta[i, :2])) - 9.0  # ~9 m above the seabed
        act[i, 0] = np.clip(-(z_goal - eta[i, 2]) / 10.0, -1.0, 1.0)  # deeper goal: nose down
        act[i, 1] = np.clip(2.0 * err, -1.0, 1.0)
        act[i, 2] = 1.0
    return act.reshape(-1)


def test_scripted_waypoint_policy_serves_nodes_in_calm_water() -> None:
    env = gym.make(IDS[0], sea="calm", controller="s-surface", n_auvs=1, noise=False,
                   episode_s=240.0).unwrapped
    env.reset(seed=0)
    served, hovered_still = 0, True
    for _ in range(240):
        _, _, term, trunc, info = env.step(_waypoint_policy(env))
        served += int(info["served"].sum())
        if info["action_ignored"].any():  # hovering: the AUV holds station near the node
            hold = env.core.hold[0, 0]
            # it coasts in from 2.5 m/s with the propeller stopped, then is held there
            hovered_still &= bool(np.hypot(*(env.core.eta[0, :2] - hold[:2])) < 45.0)
        assert not term
        if trunc:
            break
    assert served >= 1
    assert hovered_still
    assert env.core.summary()["ssn"][0] == served


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"n_auvs": 0}, "n_auvs"), ({"sea": "stormy"}, "sea"), ({"controller": "lqr"}, "controller"),
     ({"weights": {"energy": -1.0}}, "weights.energy"), ({"bogus": 1}, "bogus"),
     ({"controller_gains": {"r_max": -1.0}}, "s-surface.r_max")],
)
def test_invalid_options_fail_clearly(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError) as exc:
        DataCollectionEnv(**kwargs)
    assert exc.value.field == field


def test_render_and_record() -> None:
    env = gym.make(IDS[0], render_mode="rgb_array", episode_s=5.0)
    env.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.sample())
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    rec = env.unwrapped.record()
    assert rec.task == "data_collection" and rec.n_steps == 6 and rec.nodes is not None
    tt = gym.make(IDS[1], render_mode="rgb_array", episode_s=5.0)
    tt.reset(seed=0)
    tt.step(tt.action_space.sample())
    assert tt.render().shape[2] == 3
    assert tt.unwrapped.record().target is not None


def test_recorded_wave_surface_is_the_episode_sea() -> None:
    """The record samples the surface every 10 s of the episode (evaluated when a record is
    made, each sample once), from that episode's own sea: a new episode records its new sea."""
    env = DataCollectionEnv(sea="es", episode_s=60.0)
    surfaces = []
    for seed in (0, 1):
        env.reset(seed=seed)
        for k in range(21):
            env.step(env.action_space.sample())
            if k == 11:
                assert env.record().wave_eta.shape == (2, 12, 12)  # t = 0 and 10 s so far
        rec = env.record()
        np.testing.assert_array_equal(rec.wave_t, [0.0, 10.0, 20.0])
        sea = env.core.seas_obj[0]
        X, Y = np.meshgrid(rec.wave_x, rec.wave_y)
        xy = np.stack([X.ravel(), Y.ravel()], axis=-1)
        for t, eta in zip(rec.wave_t, rec.wave_eta, strict=True):
            np.testing.assert_array_equal(eta, sea.elevation(xy, t).reshape(eta.shape))
        assert np.ptp(rec.wave_eta[2]) > 0.5  # an ES sea: metres of relief, not a flat surface
        surfaces.append(rec.wave_eta)
    assert not np.allclose(surfaces[0], surfaces[1])


def test_terminal_step_carries_the_crash_term() -> None:
    """AUV 0 dives into the seabed, AUV 1 idles: only the terminal step has crash = −1, and only
    for AUV 0; the weighted term is −100 (λ_crash 10000 × scale 0.01)."""
    env = gym.make(IDS[0], sea="calm", n_auvs=2, noise=False, episode_s=200.0).unwrapped
    env.reset(seed=0)
    act = np.array([-1.0, 0.0, 1.0, 0.0, 0.0, -1.0])  # AUV 0 nose down at full rpm
    for _ in range(200):
        _, r, term, trunc, info = env.step(act)
        crash = info["reward_terms"]["crash"]
        if term:
            break
        np.testing.assert_array_equal(crash, [0.0, 0.0])  # per AUV
        assert not trunc
    assert term and info["terminated_by"]["seabed"]
    np.testing.assert_array_equal(crash, [-1.0, 0.0])
    np.testing.assert_allclose(info["reward_weighted"]["crash"], [-100.0, 0.0])
    assert r == pytest.approx(float(info["reward_per_auv"].sum()))


def test_collision_culprits_are_both_auvs_of_the_pair() -> None:
    core = DataCollectionEnv(n_auvs=3, sea="calm").core
    k = core.n_sub
    pos = np.zeros((1, 3, k, 3))
    pos[0, :, :, :] = [[50.0, 50.0, 30.0]]
    pos[0, 1, :, 0] += 20.0  # 20 m away ...
    pos[0, 1, -1, 0] = 53.0  # ... except at the last sub-step: 3 m from AUV 0
    pos[0, 2, :, 1] += 60.0
    alt = np.full((1, 3, k), 15.0)
    from auvlab.tasks.metrics import auv_contact

    contact = auv_contact(pos, core.cfg.crash_distance_m)  # as BatchedCore.step computes it
    term, reasons, culprits = core._limits(pos, alt, np.zeros((1, 3), dtype=bool), contact)
    assert term[0] and reasons["collision"][0] and not reasons["seabed"][0]
    np.testing.assert_array_equal(culprits, [[True, True, False]])


def test_metrics_take_the_cores_contact_or_compute_it() -> None:
    """update_metrics with the contact the core computed once equals computing it itself; a
    different contact changes the collision count (so the argument is really used)."""
    from auvlab.tasks import data_collection as dc
    from auvlab.tasks import target_tracking as tt
    from auvlab.tasks.metrics import auv_contact

    rng = np.random.default_rng(0)
    E, N, K = 4, 3, 5
    pos = rng.uniform(0.0, 12.0, (E, N, K + 1, 3))  # close enough for some contacts
    power = rng.uniform(50.0, 200.0, (E, N, K))
    alt = rng.uniform(5.0, 30.0, (E, N, K))
    common = {"power_w": power, "altitude_m": alt, "positions": pos}
    dcc = dc.DataCollectionConfig(n_auvs=N)
    ttc = tt.TargetTrackingConfig(n_auvs=N)
    events = dc.DataCollectionEvents(
        np.zeros((E, N), bool), np.full((E, N), -1), np.zeros((E, N)), np.zeros((E, N)),
        np.zeros((E, N), bool), np.zeros(E, dtype=np.int64), np.zeros((E, N), np.int64))
    target = rng.uniform(0.0, 12.0, (E, 3))

    def collisions(contact: np.ndarray | None) -> list[np.ndarray]:
        a = dc.update_metrics(dcc, dc.init_metrics(E, N), events, contact=contact, **common)
        b = tt.update_metrics(ttc, tt.init_metrics(E, N), target_pos=target, contact=contact,
                              **common)
        return [a.common.collisions, b.common.collisions]

    contact = auv_contact(pos[:, :, 1:], dcc.crash_distance_m)
    assert dcc.crash_distance_m == ttc.crash_distance_m
    assert contact.any() and not contact.all()
    for x, y in zip(collisions(contact), collisions(None), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(collisions(~contact)[0], collisions(None)[0])


def test_threaded_draws_give_the_one_thread_episode(monkeypatch: pytest.MonkeyPatch) -> None:
    """From PARALLEL_ROWS environments on, the arrivals and the sensor noise are drawn on numba's
    threads, and from SERIAL_BELOW vehicles on the power and the observation assembly run there:
    the VectorEnv's observations and rewards are those of one thread."""
    import auvlab.envs.core as core
    import auvlab.envs.draws as draws

    n = draws.PARALLEL_ROWS + 4
    assert 2 * n >= core.SERIAL_BELOW

    def episode() -> list[np.ndarray]:
        venv = DataCollectionVectorEnv(num_envs=n, sea="es", episode_s=4.0, n_auvs=2)
        obs, _ = venv.reset(seed=3)
        out = [obs]
        acts = np.random.default_rng(1).uniform(-1.0, 1.0, (5, n, 6))
        for a in acts:
            o, r, _, _, _ = venv.step(a)
            out += [o, r]
        return out

    threaded = episode()
    monkeypatch.setattr(draws, "PARALLEL_ROWS", 10**9)
    monkeypatch.setattr(core, "SERIAL_BELOW", 10**9)
    for x, y in zip(threaded, episode(), strict=True):
        np.testing.assert_array_equal(x, y)


def test_copied_vector_env_and_assigned_generator_list_step_alike() -> None:
    """A deep copy of a VectorEnv steps exactly as the original (each on its own generators), and
    a core accepts a plain list of generators (wrapped, so the compiled draws still find them)."""
    import copy

    from auvlab.envs.vector import DataCollectionVectorEnv

    env = DataCollectionVectorEnv(num_envs=40, sea="es", n_auvs=2)
    env.reset(seed=3)
    twin = copy.deepcopy(env)
    a = np.random.default_rng(0).uniform(-1, 1, env.action_space.shape)
    np.testing.assert_array_equal(twin.step(a)[0], env.step(a)[0])
    np.testing.assert_array_equal(twin.step(a)[0], env.step(a)[0])
    env.core.rngs = [copy.deepcopy(g) for g in twin.core.rngs]
    np.testing.assert_array_equal(env.step(a)[0], twin.step(a)[0])


def test_reset_row_helpers_copy_rows_and_leave_their_inputs_alone() -> None:
    """The nested-dataclass row helpers behind every reset: ``_set_rows`` returns new arrays with
    only the given rows replaced (the old state, which callers may hold, is untouched),
    ``_take_rows`` gathers rows, and ``_concat_rows`` of one part is that part."""
    from auvlab.envs.core import _concat_rows, _set_rows, _take_rows
    from auvlab.tasks.data_collection import DataCollectionMetrics
    from auvlab.tasks.metrics import CommonMetrics

    def metrics(n: int, base: float) -> DataCollectionMetrics:
        v = base + np.arange(n * 2, dtype=np.float64).reshape(n, 2)
        return DataCollectionMetrics(
            common=CommonMetrics(time_s=v[:, 0].copy(), energy_j=v.copy(), danger_time_s=2 * v,
                                 distance_m=3 * v, collisions=v.astype(np.int64)),
            served=(10 * v).astype(np.int64), overflows=v[:, 1].astype(np.int64))

    old, new = metrics(4, 0.0), metrics(2, 100.0)
    before = _take_rows(old, np.arange(4))
    out = _set_rows(old, np.array([3, 1]), new)
    assert type(out) is DataCollectionMetrics and type(out.common) is CommonMetrics
    np.testing.assert_array_equal(out.common.energy_j[[3, 1]], new.common.energy_j)
    np.testing.assert_array_equal(out.common.energy_j[[0, 2]], old.common.energy_j[[0, 2]])
    np.testing.assert_array_equal(out.served[[3, 1]], new.served)
    assert out.overflows.dtype == np.int64 and out.overflows[3] == new.overflows[0]
    for a, b in ((old.common.energy_j, before.common.energy_j), (old.served, before.served),
                 (old.common.time_s, before.common.time_s)):
        np.testing.assert_array_equal(a, b)  # the input is unchanged
    assert out.common.energy_j is not old.common.energy_j
    taken = _take_rows(out, np.array([1]))
    np.testing.assert_array_equal(taken.common.distance_m, new.common.distance_m[[1]])
    assert _concat_rows([new]) is new
    both = _concat_rows([_take_rows(new, np.array([0])), _take_rows(new, np.array([1]))])
    np.testing.assert_array_equal(both.common.danger_time_s, new.common.danger_time_s)
    np.testing.assert_array_equal(both.served, new.served)
