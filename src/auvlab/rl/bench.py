"""Training benchmarks behind ``auvlab bench train [--json]``.

Records (one dict each, ``case`` first):

* ``td3_updates``: TD3 gradient updates per second per learner (actor 3 × 128, critics
  2 × 128, batch 64, one torch thread) on a filled replay buffer of data-collection-sized rows
  (D = 32), as auvlab trains (the stacked engine, :mod:`auvlab.rl.stacked`); the baselines
  ``td3_updates/sb3`` (SB3's ``TD3.train``, learner by learner, with the fused Adam) and
  ``td3_updates/sb3_adam`` (SB3 with its default Adam); ``x_sb3`` and ``x_sb3_adam`` are the
  ratios, measured in the same interleaved windows;
* ``collect``: environment steps per second of acting and storing only (deterministic actor plus
  noise, no updates) on ``auvlab/DataCollection-v0`` (ES, S-surface, 2 AUVs, independent
  learners), for 1 and 8 batched environments;
* ``train``: environment steps and updates per second of a short real training run (``fast``
  profile, 8 environments);
* ``paper_budget``: the wall time of the paper's full budget (1 M environment steps, plain TD3
  as ``auvlab reproduce --full`` trains it), projected from a measured stretch of its update
  phase (``projected_wall_h``; the issue's goal is < 3 h, the authors' code needs 40-45 h);
  ``paper_budget/sb3`` is the same run with SB3's update and ``paper_budget/1env`` with one
  environment instead of 8 (``x_sb3``, ``x_1env``: the ratios of step rates);
* ``time_to_ssn/shipped`` and ``time_to_ssn/td3`` (not ``quick``): wall time until the
  periodic deterministic evaluation on data collection (S-surface, ES) reaches the target SSN
  (10 nodes per 1000-s episode, the issue's goal), or the 30-min budget runs out
  (``reached: false``), for the shipped policies' recipe (demonstrations + TD3+BC) and for plain
  TD3. Up to an hour in all.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces

from auvlab.rl.agents import Learners
from auvlab.rl.batch import make_batch
from auvlab.rl.config import TD3Hyperparams, TrainConfig
from auvlab.timing import best_rates

__all__ = ["bench_train", "bench_updates", "bench_collect", "bench_paper_budget",
           "bench_time_to_ssn"]


def bench_updates(seconds: float = 3.0, n_agents: int = 1) -> list[dict[str, Any]]:
    """TD3 updates per second per learner (paper networks, batch 64, one thread): as auvlab
    trains (``td3_updates``: stacked engine), with SB3's update (``td3_updates/sb3``, fused
    Adam) and with SB3's update and default Adam (``td3_updates/sb3_adam``); the best of three
    interleaved windows of ``seconds / 3`` each; ``x_sb3`` and ``x_sb3_adam`` are the ratios."""
    th.set_num_threads(1)
    obs_space = spaces.Box(-1.0, 1.0, (32,), np.float32)
    act_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    cases = {"td3_updates": ("stacked", None), "td3_updates/sb3": ("sb3", None),
             "td3_updates/sb3_adam": ("sb3", {})}
    learners = {}
    for case, (engine, opt) in cases.items():
        hp = TD3Hyperparams(update_engine=engine)
        L = Learners.build(obs_space, act_space, n_agents, "independent", hp, seed=0,
                           optimizer_kwargs=opt)
        rng = np.random.default_rng(0)
        k = 4096
        o = rng.uniform(-1, 1, (k, n_agents, 32)).astype(np.float32)
        L.add(o, o, rng.uniform(-1, 1, (k, n_agents, 3)).astype(np.float32),
              rng.normal(size=(k, n_agents)), np.zeros(k, bool), np.ones(k, bool))
        learners[case] = L
    best = best_rates({case: lambda L=L: L.train(25, hp.batch_size)
                       for case, L in learners.items()}, 25, seconds / 3, 3)
    return [{"case": case, "learners": n_agents, "batch_size": hp.batch_size,
             "net_arch": "3x128", "threads": th.get_num_threads(), "engine": cases[case][0],
             "updates_per_s": rate, "updates_per_s_total": rate * n_agents,
             "x_sb3": rate / best["td3_updates/sb3"],
             "x_sb3_adam": rate / best["td3_updates/sb3_adam"]} for case, rate in best.items()]


def bench_collect(n_envs: int, seconds: float = 2.0) -> dict[str, Any]:
    """Environment steps per second of acting and storing (no updates)."""
    th.set_num_threads(1)
    batch = make_batch("auvlab/DataCollection-v0", n_envs, 2, sea="es", controller="s-surface",
                       n_auvs=2)
    L = Learners.build(batch.observation_space, batch.action_space, 2, "independent",
                       TD3Hyperparams(), seed=0)
    rng = np.random.default_rng(0)
    obs = batch.reset(seed=0)
    batch.step(np.zeros((n_envs, 2, 3), np.float32))  # compile / warm caches
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a = np.clip(L.act(obs) + rng.normal(0, 0.1, (n_envs, 2, 3)), -1, 1).astype(np.float32)
        s = batch.step(a)
        L.add(obs, s.obs, a, s.reward, s.terminated, s.valid)
        obs = s.obs
        n += int(s.valid.sum())
    dt = time.perf_counter() - t0
    batch.close()
    return {"case": "collect", "n_envs": n_envs, "n_auvs": 2, "sea": "es",
            "samples_per_s": n / dt, "auv_samples_per_s": 2 * n / dt}


def bench_train_run(steps: int = 4000) -> dict[str, Any]:
    """A short real training run (fast profile, 8 envs, 2 AUVs, ES): its measured rates."""
    from auvlab.rl.train import train

    cfg = TrainConfig(task="data-collection", controller="s-surface", sea="es", n_auvs=2,
                      steps=steps, seed=0, profile="fast", n_envs=8,
                      hyperparams={"learning_starts": min(1000, steps // 4)})
    with tempfile.TemporaryDirectory() as tmp:
        r = train(cfg, Path(tmp) / "run")
    s = r.summary
    return {"case": "train", "n_envs": 8, "n_auvs": 2, "steps": r.steps,
            "updates_per_step": 0.5, "samples_per_s": s["samples_per_s"],
            "updates_per_s": s["updates_per_s"], "wall_s": r.wall_s}


def bench_paper_budget(steps: int = 3000, total_steps: int = 1_000_000,
                       engine: str = "stacked", n_envs: int | None = None) -> dict[str, Any]:
    """Wall time of the paper's full training budget, projected from a measured stretch.

    Trains :func:`~auvlab.rl.zoo.paper_config` (what ``auvlab reproduce --full`` trains per
    policy: plain TD3, ``paper`` profile, one update per environment step per learner, 8 batched
    environments, 2 AUVs, S-surface, ES) through its warm-up and ``steps`` more steps, times the
    steps after the warm-up, and projects ``total_steps`` at that rate. The projection leaves out
    the periodic evaluations and checkpoints (20 of each in a 1 M-step run). ``engine`` (the
    update engine) and ``n_envs`` change one thing each, for the baselines: ``"sb3"`` gives the
    record ``paper_budget/sb3``, ``n_envs=1`` (the authors' single environment)
    ``paper_budget/1env``.
    """
    from auvlab.rl.config import with_overrides
    from auvlab.rl.train import Progress, train
    from auvlab.rl.zoo import paper_config

    cfg = paper_config("data-collection-s-surface-es", steps=total_steps)
    warm = int(cfg.hyperparams["learning_starts"])
    case = "paper_budget" + ("" if engine == "stacked" else f"/{engine}") + (
        "/1env" if n_envs == 1 else "")
    cfg = with_overrides(cfg, steps=warm + steps, eval_every=0, checkpoint_every=0,
                         n_envs=n_envs, hyperparams={**cfg.hyperparams, "update_engine": engine})
    mark: dict[str, float] = {}

    def hook(p: Progress) -> None:
        if p.step >= warm + 50 and "t" not in mark:  # the first report inside the update phase
            mark["t"], mark["step"] = time.perf_counter(), float(p.step)

    with tempfile.TemporaryDirectory() as tmp:
        r = train(cfg, Path(tmp) / "run", on_progress=hook)
    rate = (r.steps - mark["step"]) / (time.perf_counter() - mark["t"])
    return {"case": case, "engine": engine, "n_envs": cfg.n_envs, "n_auvs": 2,
            "updates_per_step": 1.0, "learners": 2, "measured_steps": int(r.steps - mark["step"]),
            "steps_per_s": rate, "total_steps": total_steps,
            "projected_wall_h": total_steps / rate / 3600.0, "goal_h": 3.0}


def bench_time_to_ssn(recipe: str = "shipped", target_ssn: float = 10.0,
                      budget_s: float = 1800.0, max_steps: int = 1_000_000) -> dict[str, Any]:
    """Wall time until the periodic evaluation (4 episodes, S-surface, ES) reaches ``target_ssn``.

    ``recipe``: ``"shipped"`` is the shipped policies' config
    (:func:`~auvlab.rl.zoo.shipped_config`: scripted-guidance demonstrations in the warm-up,
    behaviour-cloning pre-training, TD3+BC); ``"td3"`` is plain TD3 (``fast`` profile, uniform
    warm-up), the paper's algorithm.
    """
    from auvlab.rl.config import with_overrides
    from auvlab.rl.train import Progress, train
    from auvlab.rl.zoo import shipped_config

    class _Reached(Exception):
        pass

    t0 = time.perf_counter()
    seen: dict[str, Any] = {"best": 0.0, "at_step": None}

    def hook(p: Progress) -> None:
        ssn = (p.eval_mean or {}).get("ssn")
        if ssn is not None and ssn > seen["best"]:
            seen["best"], seen["at_step"] = ssn, p.step
        if ssn is not None and ssn >= target_ssn:
            raise _Reached
        if time.perf_counter() - t0 > budget_s:
            raise TimeoutError

    if recipe == "shipped":
        cfg = shipped_config("data-collection-s-surface-es", steps=max_steps)
    elif recipe == "td3":  # the same run with plain TD3's profile and warm-up
        cfg = with_overrides(shipped_config("data-collection-s-surface-es", steps=max_steps),
                             profile="fast", warmup="random", hyperparams={})
    else:
        raise ValueError(f"recipe must be 'shipped' or 'td3', got {recipe!r}")
    reached = False
    with tempfile.TemporaryDirectory() as tmp:
        try:
            train(cfg, Path(tmp) / "run", on_progress=hook)
        except _Reached:
            reached = True
        except TimeoutError:
            pass
    return {"case": f"time_to_ssn/{recipe}", "target_ssn": target_ssn, "reached": reached,
            "wall_s": time.perf_counter() - t0, "best_eval_ssn": seen["best"],
            "at_step": seen["at_step"], "budget_s": budget_s}


def bench_train(quick: bool = False, time_to_ssn: bool | None = None) -> list[dict[str, Any]]:
    """Every training benchmark (``quick``: short windows; ``time_to_ssn``: run the two
    time-to-SSN records, up to an hour; default: unless ``quick``)."""
    sec = 1.5 if quick else 5.0
    n = 500 if quick else 3000
    budget = [bench_paper_budget(n), bench_paper_budget(n, engine="sb3"),
              bench_paper_budget(n, n_envs=1)]
    budget[0]["x_sb3"] = budget[0]["steps_per_s"] / budget[1]["steps_per_s"]
    budget[0]["x_1env"] = budget[0]["steps_per_s"] / budget[2]["steps_per_s"]
    records = [*bench_updates(sec, 1), *bench_updates(sec, 2), bench_collect(1, sec),
               bench_collect(8, sec), bench_train_run(2000 if quick else 20_000), *budget]
    if (not quick) if time_to_ssn is None else time_to_ssn:
        records += [bench_time_to_ssn("shipped"), bench_time_to_ssn("td3")]
    return records
