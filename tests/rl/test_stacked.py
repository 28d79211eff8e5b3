"""The stacked TD3 engine is SB3's TD3 update: exactly in float64, to float32 rounding in
float32, and it hands its whole state back to the SB3 models (save, load, continue)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from auvlab.rl.agents import Learners, load_learners
from auvlab.rl.buffers import SeededReplayBuffer
from auvlab.rl.config import TD3Hyperparams
from auvlab.rl.stacked import StackedTD3

OBS, ACT = spaces.Box(-1, 1, (12,), np.float32), spaces.Box(-1, 1, (3,), np.float32)


def _learners(hp: TD3Hyperparams, n: int = 2, layout: str = "independent") -> Learners:
    L = Learners.build(OBS, ACT, n, layout, hp, seed=0)  # type: ignore[arg-type]
    rng = np.random.default_rng(0)
    k = 1024
    o = rng.uniform(-1, 1, (k, n, 12)).astype(np.float32)
    L.add(o, o[::-1].copy(), rng.uniform(-1, 1, (k, n, 3)).astype(np.float32),
          rng.normal(size=(k, n)), rng.uniform(size=k) < 0.1, np.ones(k, bool))
    return L


def _tensors(L: Learners) -> list[th.Tensor]:
    """Every network weight and every Adam moment of every learner, in a fixed order."""
    out = []
    for m in L.models:
        out += [p.detach() for p in m.policy.parameters()]
        for opt in (m.actor.optimizer, m.critic.optimizer):
            for p in opt.param_groups[0]["params"]:
                st = opt.state[p]
                out += [st["exp_avg"], st["exp_avg_sq"], st["step"].reshape(1)]
    return out


def _train_both(hp: TD3Hyperparams, updates: int, double: bool = False, per_call: int = 1
                ) -> tuple[Learners, Learners]:
    a, b = _learners(hp.model_copy(update={"update_engine": "sb3"})), _learners(
        hp.model_copy(update={"update_engine": "stacked"}))
    if double:
        for m in a.models + b.models:
            m.policy.double()
    for L in (a, b):
        th.manual_seed(7)
        for _ in range(updates // per_call):  # one step per call: the same noise stream
            L.train(per_call, 32)
        L.sync()
    return a, b


@pytest.mark.parametrize(("bc_alpha", "per_call", "noise"), [(0.0, 1, 0.3), (0.5, 1, 0.3),
                                                              (0.0, 8, 0.0)])
def test_stacked_equals_sb3_in_float64(monkeypatch: pytest.MonkeyPatch, bc_alpha: float,
                                       per_call: int, noise: float) -> None:
    # float64 end to end, so that any difference is the algorithm's, not rounding's: SB3 casts
    # Box observations to float32 and the buffer stores float32, so both are widened here
    import stable_baselines3.common.policies as sb3_policies

    monkeypatch.setattr(sb3_policies, "preprocess_obs", lambda obs, space, **kw: obs)
    sample = SeededReplayBuffer.sample
    monkeypatch.setattr(SeededReplayBuffer, "sample", lambda self, n, env=None: (
        ReplayBufferSamples(*[None if t is None else t.double() for t in sample(self, n)])))
    # large tau and target noise, so that a missing Polyak step or noise term shows at once;
    # with several steps per call SB3 draws the noise learner by learner and the engine step
    # by step, so that case runs without target noise
    hp = TD3Hyperparams(bc_alpha=bc_alpha, tau=0.3, target_policy_noise=noise)
    a, b = _train_both(hp, 24, double=True, per_call=per_call)
    assert a.n_updates == b.n_updates == 24
    moved = max((p - q).abs().max().item() for p, q in zip(
        _tensors(a)[:8], [p.detach().double() for p in _learners(hp).models[0].policy.parameters()
                          ][:8], strict=True))
    assert moved > 1e-3  # training did change the networks
    for x, y in zip(_tensors(a), _tensors(b), strict=True):
        assert x.dtype == y.dtype
        assert th.allclose(x.double(), y.double(), rtol=1e-9, atol=1e-12)


def test_stacked_tracks_sb3_in_float32() -> None:
    a, b = _train_both(TD3Hyperparams(), 30)
    err = max((x - y).abs().max().item() for x, y in zip(_tensors(a), _tensors(b), strict=True))
    assert err < 1e-4  # Adam turns float32 rounding of near-zero gradients into ~1e-6 steps


def test_stacked_state_survives_save_and_load(tmp_path: Path) -> None:
    L = _learners(TD3Hyperparams())
    th.manual_seed(1)
    L.train(7, 32)  # odd: the critics' Adam is one step ahead of the actors'
    L.save(tmp_path / "policy.zip", buffers_dir=tmp_path)
    R = load_learners(tmp_path / "policy.zip", buffers_dir=tmp_path)
    R.set_engine("stacked")
    assert R.n_updates == 7
    for x, y in zip(_tensors(L), _tensors(R), strict=True):
        assert th.equal(x, y)
    for M in (L, R):  # both continue identically: the rebuilt engine has the whole state
        th.manual_seed(2)
        M.train(5, 32)
        M.sync()
    for x, y in zip(_tensors(L), _tensors(R), strict=True):
        assert th.equal(x, y)
    obs = np.random.default_rng(3).uniform(-1, 1, (4, 2, 12)).astype(np.float32)
    assert np.array_equal(L.act(obs), R.act(obs))


def test_stacked_acts_with_the_current_actor_and_serves_a_shared_learner() -> None:
    L = _learners(TD3Hyperparams(), n=3, layout="shared")
    obs = np.random.default_rng(3).uniform(-1, 1, (2, 3, 12)).astype(np.float32)
    before = L.act(obs)
    losses = L.train(4, 32)
    assert set(losses) == {"learner_0/critic_loss", "learner_0/actor_loss"}
    assert isinstance(L._stacked, StackedTD3) and L._stacked.n == 1
    assert not np.array_equal(before, L.act(obs))  # the SB3 actor got the new weights


def test_engine_choice_is_validated() -> None:
    L = _learners(TD3Hyperparams(update_engine="sb3"))
    with pytest.raises(ValueError, match="update engine"):
        L.set_engine("jax")  # type: ignore[arg-type]
    from auvlab.errors import ConfigError
    from auvlab.rl.config import TrainConfig

    with pytest.raises(ConfigError, match="update_engine"):
        TrainConfig(steps=10, hyperparams={"update_engine": "fast"}).td3()


def test_stacked_refuses_learners_it_cannot_stack() -> None:
    L = _learners(TD3Hyperparams())
    L.models[1].tau = 0.5
    with pytest.raises(ValueError, match="must share"):
        StackedTD3(L.models)
    L.models[1].tau = L.models[0].tau
    L.models[1].actor.optimizer.param_groups[0]["maximize"] = True
    with pytest.raises(ValueError, match="plain Adam"):
        StackedTD3(L.models)
