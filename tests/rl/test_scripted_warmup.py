"""The scripted guidance policy serves nodes; the scripted warm-up and pre-training run."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from auvlab.errors import ConfigError
from auvlab.rl.batch import make_batch
from auvlab.rl.config import TrainConfig, resolve
from auvlab.rl.evaluate import RandomPolicy, aggregate, run_episodes
from auvlab.rl.scripted import ScriptedGuidance, batch_core
from auvlab.rl.train import train


@pytest.mark.parametrize("controller", ["ideal", "s-surface"])
def test_scripted_guidance_serves_nodes(controller: str) -> None:
    cfg = resolve(TrainConfig(controller=controller, sea="calm", episode_s=200.0))
    batch = make_batch(cfg.resolved_env_id, 2, 2, **cfg.env_kwargs())
    core = batch_core(batch)
    assert core is not None
    rows, _ = run_episodes(ScriptedGuidance(core), batch, 7)
    batch2 = make_batch(cfg.resolved_env_id, 2, 2, **cfg.env_kwargs())
    rand, _ = run_episodes(RandomPolicy(3, seed=0), batch2, 7)
    assert aggregate(rows)[0]["ssn"] >= 3.0 > aggregate(rand)[0]["ssn"]


def test_scripted_guidance_tracks_the_target_without_collisions() -> None:
    """Slots above and below the target and the obstacle terms: with neither, all 20 of 20 ES
    episodes ended in a collision, after 194 s on average (2026-12-18); the guidance as it
    was fails this test at step 43."""
    from auvlab.envs.vector import TargetTrackingVectorEnv

    venv = TargetTrackingVectorEnv(num_envs=4, sea="es", n_auvs=2, controller="s-surface")
    venv.reset(seed=12345)
    guide = ScriptedGuidance(venv.core)
    in_range = 0
    for _ in range(300):
        _, _, term, _, info = venv.step(guide.act().reshape(4, -1))
        assert not term.any(), info["terminated_by"]
        in_range += int((info["target_distance_m"] <= 30.0).any(axis=1).sum())
    assert in_range >= 0.8 * 4 * 300  # 0.88-0.90 over 4 seeds (2026-12-18)


def test_scripted_warmup_seeds_the_buffer_and_pretrains(tmp_path: Path) -> None:
    cfg = TrainConfig(controller="ideal", sea="calm", n_auvs=2, steps=400, seed=0, n_envs=4,
                      episode_s=60.0, profile="demo", warmup="scripted",
                      hyperparams={"learning_starts": 300, "bc_steps": 20,
                                   "critic_pretrain_steps": 20})
    r = train(cfg, tmp_path / "run")
    with open(tmp_path / "run" / "progress.csv", newline="") as fh:
        rows = [row for row in csv.DictReader(fh) if float(row["step"]) <= 300]
    # warm-up episodes (scripted plus noise) serve nodes; uniform random ones hardly do
    assert rows and max(float(row["ssn"]) for row in rows) >= 1.0
    assert r.updates > 0


def test_scripted_warmup_needs_an_auvlab_env() -> None:
    with pytest.raises(ConfigError) as exc:
        resolve(TrainConfig(env_id="Pendulum-v1", n_auvs=1, warmup="scripted"))
    assert exc.value.field == "warmup"


def test_evaluate_accepts_the_scripted_guidance_by_name() -> None:
    from auvlab.rl.evaluate import evaluate

    doc = evaluate("scripted-data-collection", "ideal", "calm", episodes=1, seed=7,
                   env_overrides={"episode_s": 200.0})
    assert doc["n_auvs"] == 2 and doc["mean"]["ssn"] >= 3.0
