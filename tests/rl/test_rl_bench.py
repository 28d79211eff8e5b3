"""``bench_train`` pieces return the documented records (tiny windows); the fused Adam the
learners train with is SB3's update up to rounding."""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces

from auvlab.rl.agents import Learners
from auvlab.rl.bench import bench_collect, bench_paper_budget, bench_updates
from auvlab.rl.config import TD3Hyperparams


def test_bench_records() -> None:
    recs = {r["case"]: r for r in bench_updates(seconds=0.2, n_agents=2)}
    assert set(recs) == {"td3_updates", "td3_updates/sb3", "td3_updates/sb3_adam"}
    u = recs["td3_updates"]
    assert u["threads"] == 1 and u["updates_per_s"] > 0 and u["x_sb3_adam"] > 0
    assert u["engine"] == "stacked" and recs["td3_updates/sb3"]["engine"] == "sb3"
    assert recs["td3_updates/sb3_adam"]["x_sb3_adam"] == 1.0
    assert recs["td3_updates/sb3"]["x_sb3"] == 1.0
    c = bench_collect(2, seconds=0.2)
    assert c["case"] == "collect" and c["samples_per_s"] > 0


def test_fused_adam_is_sb3_adam_up_to_rounding() -> None:
    th.set_num_threads(1)
    hp = TD3Hyperparams(update_engine="sb3")  # SB3's own update, with either optimiser
    obs, act = spaces.Box(-1, 1, (8,), np.float32), spaces.Box(-1, 1, (3,), np.float32)
    rng = np.random.default_rng(0)
    o = rng.uniform(-1, 1, (512, 1, 8)).astype(np.float32)
    a = rng.uniform(-1, 1, (512, 1, 3)).astype(np.float32)
    r = rng.normal(size=(512, 1))
    params = []
    for opt in (None, {}):
        L = Learners.build(obs, act, 1, "independent", hp, seed=3, optimizer_kwargs=opt)
        assert L.models[0].actor.optimizer.defaults.get("fused") is (True if opt is None
                                                                       else None)
        L.add(o, o, a, r, np.zeros(512, bool), np.ones(512, bool))
        L.train(60, hp.batch_size)
        params.append(th.cat([p.detach().flatten() for p in L.models[0].actor.parameters()]))
    moved = (params[0] - th.cat([p.detach().flatten() for p in Learners.build(
        obs, act, 1, "independent", hp, seed=3).models[0].actor.parameters()])).abs().max()
    assert moved > 1e-3  # the updates did change the actor
    assert (params[0] - params[1]).abs().max() < 1e-5


def test_paper_budget_projects_from_the_update_phase() -> None:
    r = bench_paper_budget(steps=80, total_steps=10_000)
    assert r["case"] == "paper_budget" and r["learners"] == 2 and r["updates_per_step"] == 1.0
    assert r["engine"] == "stacked"
    assert bench_paper_budget(steps=80, total_steps=100, engine="sb3")["case"] == \
        "paper_budget/sb3"
    assert 0 < r["measured_steps"] <= 80 and r["steps_per_s"] > 0
    assert abs(r["projected_wall_h"] * 3600.0 * r["steps_per_s"] - 10_000) < 1e-6
