"""Training improves over random, resume continues steps and buffer, evaluation is seeded."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from auvlab.config import load_toml
from auvlab.rl.agents import load_learners
from auvlab.rl.batch import make_batch
from auvlab.rl.config import TrainConfig, resolve
from auvlab.rl.evaluate import RandomPolicy, aggregate, evaluate, run_episodes
from auvlab.rl.train import Progress, latest_checkpoint, read_series, resume, train

# Reduced data-collection task: 1 AUV, kinematic Ideal mode, calm sea, 60-s episodes, the
# energy term off and no seabed termination (so every episode lasts 60 steps and returns are
# comparable: an early termination must not pass for a better return).
REDUCED = {
    "task": "data-collection", "controller": "ideal", "sea": "calm", "n_auvs": 1,
    "episode_s": 60.0, "weights": {"energy": 0.0}, "env": {"limits": {"seabed": False}},
    "profile": "fast", "n_envs": 8,
}


def _score(policy: object, cfg: TrainConfig, seed: int = 1000) -> float:
    """Mean team return over 8 deterministic episodes from ``seed`` (higher is better)."""
    rc = resolve(cfg)
    batch = make_batch(rc.resolved_env_id, 8, rc.n_auvs, **rc.env_kwargs())
    rows, _ = run_episodes(policy, batch, seed)  # type: ignore[arg-type]
    assert all(r["length"] == 60 for r in rows)
    return aggregate(rows)[0]["return"]


def test_short_run_beats_random(tmp_path: Path) -> None:
    cfg = TrainConfig(steps=8000, seed=0, **REDUCED,
                      hyperparams={"learning_starts": 500, "gamma": 0.9})
    seen: list[Progress] = []
    r = train(cfg, tmp_path / "run", on_progress=seen.append)
    assert r.steps >= 8000 and seen[-1].step == r.steps and seen[-1].updates == r.updates
    trained = _score(load_learners(r.final_model), cfg)
    random = _score(RandomPolicy(3, seed=0), cfg)
    # measured: about -690 (trained) vs -800 (random)
    assert trained > random + 0.05 * abs(random)
    run = tmp_path / "run"
    for f in ("config.toml", "versions.json", "progress.csv", "final_model.zip",
              "summary.json"):
        assert (run / f).is_file(), f
    assert load_toml(TrainConfig, run / "config.toml") == resolve(cfg)
    assert set(json.loads((run / "versions.json").read_text())) >= {
        "auvlab", "numpy", "torch", "stable_baselines3", "gymnasium", "python"}
    series = read_series(run)
    for k in ("return", "ssn", "ec", "dt", "term/waypoint", "reward/waypoint", "term/service"):
        assert len(series[k]) == r.episodes, k
    assert any((run / "tb").iterdir())


class _Kill(Exception):
    pass


def test_resume_continues_steps_and_buffer(tmp_path: Path) -> None:
    cfg = TrainConfig(steps=600, seed=1, checkpoint_every=200, eval_every=300, eval_episodes=2,
                      **{**REDUCED, "n_envs": 2, "episode_s": 30.0},
                      hyperparams={"learning_starts": 100, "updates_per_step": 0.25})
    run = tmp_path / "run"

    def kill(p: Progress) -> None:
        if p.step >= 350:
            raise _Kill

    with pytest.raises(_Kill):
        train(cfg, run, on_progress=kill)
    ck = latest_checkpoint(run)
    assert ck is not None and not (run / "final_model.zip").exists()
    with open(ck / "state.pkl", "rb") as fh:
        st = pickle.load(fh)
    assert 200 <= st.step < 350
    saved = load_learners(ck / "policy.zip", buffers_dir=ck)
    assert saved.buffers[0].n_transitions() == st.step
    first: list[int] = []
    r = resume(run, on_progress=lambda p: first.append(p.step))
    assert first[0] > st.step and r.steps >= 600
    final = load_learners(run / "final_model.zip", buffers_dir=latest_checkpoint(run))
    # the buffer kept the pre-kill transitions: one per environment step of the whole run
    assert final.buffers[0].n_transitions() == latest_step(run)
    assert final.n_updates > saved.n_updates
    steps = read_series(run)["step"]
    assert steps == sorted(steps) and steps[-1] <= r.steps
    assert read_series(run)["step"][0] <= st.step  # pre-kill rows up to the checkpoint kept


def latest_step(run: Path) -> int:
    return int(json.loads((run / "checkpoints" / "latest.json").read_text())["step"])


def test_evaluate_same_seed_same_numbers(tmp_path: Path) -> None:
    cfg = TrainConfig(steps=200, seed=2, **{**REDUCED, "n_envs": 2, "episode_s": 20.0},
                      hyperparams={"learning_starts": 100})
    train(cfg, tmp_path / "run")
    a = evaluate(tmp_path / "run", episodes=3, seed=7, out_dir=tmp_path / "ev")
    b = evaluate(tmp_path / "run", episodes=3, seed=7)
    c = evaluate(tmp_path / "run", episodes=3, seed=8)
    assert a["episodes"] == b["episodes"] and a["mean"] == b["mean"]
    assert a["episodes"] != c["episodes"]
    doc = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert len(doc["episodes"]) == 3
    assert {"ssn", "ec", "dt", "return"} <= set(doc["mean"]) and set(doc["std"]) == set(
        doc["mean"])
    assert "mean ± std" in (tmp_path / "ev" / "metrics.md").read_text()
    assert (tmp_path / "ev" / "episode.npz").is_file()
    # another controller and sea at evaluation time
    d = evaluate(tmp_path / "run", controller="s-surface", sea="es", episodes=1, seed=7)
    assert d["controller"] == "s-surface" and d["sea"] == "es"


def test_shared_learner_pendulum_smoke(tmp_path: Path) -> None:
    cfg = TrainConfig(env_id="Pendulum-v1", n_auvs=1, steps=500, learner="shared",
                      profile="fast", n_envs=2, hyperparams={"learning_starts": 100})
    r = train(cfg, tmp_path / "run")
    assert r.steps >= 500 and r.updates > 0
    assert np.isfinite(read_series(tmp_path / "run")["return"]).all()


def test_shared_two_auvs_one_buffer(tmp_path: Path) -> None:
    cfg = TrainConfig(steps=100, seed=0, learner="shared", checkpoint_every=100,
                      **{**REDUCED, "n_auvs": 2, "n_envs": 2, "episode_s": 20.0},
                      hyperparams={"learning_starts": 50})
    train(cfg, tmp_path / "run")
    ck = latest_checkpoint(tmp_path / "run")
    L = load_learners(ck / "policy.zip", buffers_dir=ck)  # type: ignore[operator]
    assert len(L.models) == 1 and L.buffers[0].n_transitions() == 2 * latest_step(
        tmp_path / "run")
