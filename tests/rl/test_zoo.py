"""Shipped-policy registry: a manifest entry loads by name and evaluates within its range."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from auvlab.errors import ConfigError
from auvlab.rl.agents import load_learners
from auvlab.rl.config import TrainConfig
from auvlab.rl.evaluate import evaluate
from auvlab.rl.train import train
from auvlab.rl.zoo import (
    MANIFEST_FORMAT,
    QUICK_EVAL,
    SHIPPED,
    PolicyEntry,
    load_policy,
    read_manifest,
    rescore_shipped,
    shipped_config,
)
from conftest import NUMPY_USES_LIBM


def _fake_manifest(tmp_path: Path) -> Path:
    cfg = TrainConfig(task="data-collection", controller="ideal", sea="calm", n_auvs=1,
                      steps=100, seed=0, n_envs=2, episode_s=20.0, profile="fast",
                      hyperparams={"learning_starts": 50})
    r = train(cfg, tmp_path / "run")
    pol = tmp_path / "policies"
    pol.mkdir()
    shutil.copyfile(r.final_model, pol / "data-collection-ideal-calm.zip")
    ev = evaluate(tmp_path / "run", episodes=2, seed=5)
    rng = {k: (min(e[k] for e in ev["episodes"]), max(e[k] for e in ev["episodes"]))
           for k in ev["mean"]}
    entry = PolicyEntry(
        name="data-collection-ideal-calm", file="data-collection-ideal-calm.zip",
        task="data-collection", controller="ideal", sea="calm", n_auvs=1, seed=0, steps=100,
        config=_cfg_dict(tmp_path / "run"),
        command="test", eval_seed=5, eval_episodes=2, mean=ev["mean"], std=ev["std"],
        score_range=rng,
    )
    m = pol / "manifest.json"
    m.write_text(json.dumps({"format": MANIFEST_FORMAT, "policies": [entry.model_dump(
        mode="json")]}))
    return m


def _cfg_dict(run: Path) -> dict[str, object]:
    from auvlab.config import load_toml

    return load_toml(TrainConfig, run / "config.toml").model_dump(mode="json")


def test_fake_entry_loads_by_name_and_scores_in_range(tmp_path: Path) -> None:
    m = _fake_manifest(tmp_path)
    learners, cfg = load_policy("data-collection-ideal-calm", manifest=m)
    assert cfg.controller == "ideal" and len(learners.models) == 1
    entry = read_manifest(m).policies[0]
    doc = evaluate("data-collection-ideal-calm", episodes=entry.eval_episodes,
                   seed=entry.eval_seed, manifest=m)
    for k, (lo, hi) in entry.score_range.items():
        for e in doc["episodes"]:
            assert lo <= e[k] <= hi, k


def test_unknown_name_lists_known(tmp_path: Path) -> None:
    m = _fake_manifest(tmp_path)
    with pytest.raises(ConfigError) as exc:
        load_policy("data-collection-pid-es", manifest=m)
    assert exc.value.field == "policy" and "data-collection-ideal-calm" in str(exc.value)


def test_rescore_rewrites_scores_not_the_file(tmp_path: Path) -> None:
    m = _fake_manifest(tmp_path)
    entry = read_manifest(m).policies[0]
    archive = (m.parent / entry.file).read_bytes()
    stale = entry.model_copy(update={"mean": {**entry.mean, "return": -1e9}})
    m.write_text(json.dumps({"format": MANIFEST_FORMAT, "policies": [stale.model_dump(
        mode="json")]}))
    new = rescore_shipped(manifest=m).policies[0]
    assert new.mean == pytest.approx(entry.mean, abs=0.0)  # the same episodes, measured again
    assert new.scored_with is not None and "numpy" in new.scored_with
    assert new.quick is not None and new.quick.episodes == QUICK_EVAL["episodes"]
    assert (m.parent / entry.file).read_bytes() == archive
    assert read_manifest(m).policies[0] == new
    with pytest.raises(ConfigError, match="data-collection-pid-es"):
        rescore_shipped(["data-collection-pid-es"], manifest=m)


def test_shipped_names_parse() -> None:
    for name in SHIPPED:
        cfg = shipped_config(name)
        assert f"{cfg.task}-{cfg.controller}-{cfg.sea}" == name
    with pytest.raises(ConfigError):
        shipped_config("swimming-fast")


def test_paper_config_is_plain_td3_on_the_papers_budget() -> None:
    from auvlab.rl.zoo import paper_config

    cfg = paper_config("data-collection-s-surface-es", steps=1_000_000)
    hp = cfg.td3()
    assert (cfg.profile, cfg.warmup, cfg.steps, cfg.n_envs) == ("paper", "random", 1_000_000, 8)
    assert hp.bc_alpha == 0 and hp.bc_steps == 0 and hp.updates_per_step == 1.0
    assert hp.update_engine == "stacked"


def test_actor_only_archive_acts_like_the_full_one(tmp_path: Path) -> None:
    from auvlab.rl.agents import save_actors

    cfg = TrainConfig(task="data-collection", controller="ideal", sea="calm", n_auvs=2,
                      steps=64, seed=0, n_envs=2, episode_s=20.0, profile="fast",
                      hyperparams={"learning_starts": 32})
    r = train(cfg, tmp_path / "run")
    full = load_learners(r.final_model)
    small = load_learners(save_actors(full, tmp_path / "actors.zip"))
    obs = np.random.default_rng(0).uniform(-1, 1, (3, 2, full.models[0].observation_space.shape[0]))
    np.testing.assert_array_equal(small.act(obs.astype(np.float32)),
                                  full.act(obs.astype(np.float32)))
    assert (tmp_path / "actors.zip").stat().st_size < r.final_model.stat().st_size / 4


SHIPPED_UNDER_TEST = "data-collection-s-surface-es"


def test_real_shipped_policy_scores_within_its_manifest_range() -> None:
    """The packaged policy loads by name and replays its manifest's short evaluation.

    To a relative 1e-6 (counts exactly), not bit for bit: the manifest was scored on an AVX2
    machine, and on an AVX-512 one the same code (7183897) gives EC 229.47503996703 W against
    229.47503758515467 (1e-8 relative; 2026-12-25). Something below auvlab dispatches on the
    CPU; numba's target, NumPy's and torch's SIMD dispatch were ruled out, and the cause was
    not found. On one machine the same seed gives the same bits (the environments' determinism
    tests)."""
    entry = {e.name: e for e in read_manifest().policies}.get(SHIPPED_UNDER_TEST)
    assert entry is not None, "run `auvlab train-shipped` to produce the shipped policies"
    assert entry.quick is not None
    q = entry.quick
    doc = evaluate(SHIPPED_UNDER_TEST, episodes=q.episodes, seed=q.seed,
                   env_overrides={"episode_s": q.episode_s})
    for k in ("ssn", "ec", "dt"):
        lo, hi = q.score_range[k]
        for e in doc["episodes"]:
            tol = 1e-6 * max(1.0, abs(lo), abs(hi))
            assert lo - tol <= e[k] <= hi + tol, (k, e[k], (lo, hi))
    assert entry.mean["ssn"] >= 0.0 and entry.file_bytes is not None


def test_target_tracking_policy_replays_its_manifest_at_any_thread_count() -> None:
    """The full 10-episode score of the shipped target-tracking policy, with torch left at two
    threads: before evaluation pinned one thread (as training does), two of its episodes came
    out differently (the actor's matrix products summed in another order)."""
    import torch

    from auvlab.rl.evaluate import play_episodes
    from auvlab.rl.zoo import EVAL_EPISODES, EVAL_SEED, default_manifest_path

    entry = {e.name: e for e in read_manifest().policies}["target-tracking-s-surface-es"]
    cfg = TrainConfig.model_validate(entry.config)
    actor = load_learners(default_manifest_path().parent / entry.file)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        _, mean, _, _ = play_episodes(cfg, EVAL_EPISODES, EVAL_SEED, actor)
    finally:
        torch.set_num_threads(before)
    if NUMPY_USES_LIBM:  # the machine class the manifest was scored on (AVX2)
        assert mean == entry.mean
    else:
        # with AVX-512, NumPy's own SIMD functions (and an unidentified CPU dispatch, see the
        # test above) move every episode at rounding level, and ten episodes drift apart from
        # the manifest's; the thread count must still not matter
        torch.set_num_threads(1)
        try:
            _, mean_1, _, _ = play_episodes(cfg, EVAL_EPISODES, EVAL_SEED, actor)
        finally:
            torch.set_num_threads(before)
        assert mean == mean_1


def test_shipped_files_stay_small() -> None:
    from auvlab.rl.zoo import default_manifest_path

    folder = default_manifest_path().parent
    total = sum(p.stat().st_size for p in folder.iterdir() if p.is_file())
    assert total < 4_000_000, total
    for e in read_manifest().policies:
        assert (folder / e.file).is_file(), e.file
