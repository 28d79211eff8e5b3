"""Deterministic evaluation of a trained policy: per-episode metrics, mean ± std, tables.

``evaluate(policy, controller, sea, episodes, seed, out_dir)`` loads a run folder (or a shipped
policy by name, :mod:`auvlab.rl.zoo`), plays ``episodes`` episodes with the actor's
deterministic action, episode i from seed ``seed + i`` (all of them in one batched VectorEnv;
the auvlab VectorEnv guarantees that environment i then plays bit for bit the episode of a single
environment reset with that seed), and reads each episode's metrics from the environment's
``info["episode"]`` at its end (:func:`auvlab.tasks.data_collection.summary`,
:func:`auvlab.tasks.target_tracking.summary`). Same seed ⇒ same numbers.

Metric names in ``metrics.json``: the environment's names with their unit suffix dropped where
the paper names them (``ssn``; ``ec_w`` → ``ec`` [W]; ``dt_s`` → ``dt`` [s]); the others keep
theirs (``distance_m``, ``collisions``, ``mean_tracking_distance_m``, ``time_in_range_s``, ...),
plus ``return`` (the episode's team reward) and ``length`` (RL steps).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch as th
from numpy.typing import NDArray

from auvlab.errors import ConfigError, DataFileError
from auvlab.rl.agents import Learners, load_learners
from auvlab.rl.batch import AgentBatch, make_batch
from auvlab.rl.config import TrainConfig, with_overrides

__all__ = [
    "METRIC_RENAMES",
    "SCRIPTED_POLICIES",
    "Actor",
    "RandomPolicy",
    "run_episodes",
    "play_episodes",
    "aggregate",
    "markdown_table",
    "load_run_policy",
    "evaluate",
    "atomic_write_text",
]

#: Names :func:`evaluate` accepts for the scripted guidance policy of each task
#: (:class:`auvlab.rl.scripted.ScriptedGuidance`: steers from the true state; not learned), a
#: reference point for the learned policies.
SCRIPTED_POLICIES: dict[str, str] = {"scripted-data-collection": "data-collection",
                                     "scripted-target-tracking": "target-tracking"}

#: environment metric name -> metrics.json name.
METRIC_RENAMES: dict[str, str] = {"ec_w": "ec", "dt_s": "dt"}


class Actor(Protocol):
    """Anything that maps observations (E, N, D) to actions (E, N, A) in [-1, 1]."""

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]: ...


class RandomPolicy:
    """Uniform random actions in [-1, 1] from a seeded generator (the baseline a trained policy
    must beat).

    Args:
        action_dim: A, one agent's action size.
        seed: seed of the generator.
    """

    def __init__(self, action_dim: int, seed: int = 0) -> None:
        self.action_dim = action_dim
        self.rng = np.random.default_rng(seed)

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """(E, N, A) uniform actions."""
        E, N, _ = obs.shape
        return self.rng.uniform(-1.0, 1.0, (E, N, self.action_dim)).astype(np.float32)


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would make run files private to their writer
    os.replace(tmp, path)
    return path


def run_episodes(learners: Actor, batch: AgentBatch, seed: int,
                 record: bool = False) -> tuple[list[dict[str, float]], Any]:
    """Play one episode in every environment of ``batch`` (env i from ``seed + i``).

    Leaves torch at one thread, as :func:`auvlab.rl.train.train` does, so that scores do not
    depend on the machine's core count.

    Args:
        learners: the policy (:class:`~auvlab.rl.agents.Learners`: its deterministic actor
            acts), or any :class:`Actor` such as :class:`RandomPolicy`.
        batch: the environments; ``batch.n_envs`` episodes are played.
        seed: seed of environment 0.
        record: also return environment 0's EpisodeRecord (None if the env has none).

    Returns:
        (per-episode metric dicts in env order, the record or None).
    """
    # one thread, as in training: the actor's matrix products split over threads sum in another
    # order, and a target-tracking episode then differs in its last digits from the manifest's
    th.set_num_threads(1)
    E = batch.n_envs
    obs = batch.reset(seed=seed)
    ret = np.zeros(E)
    length = np.zeros(E, dtype=np.int64)
    done = np.zeros(E, dtype=bool)
    rows: list[dict[str, float] | None] = [None] * E
    rec = None
    while not done.all():
        st = batch.step(learners.act(obs))
        live = st.valid & ~done
        ret += np.where(live, st.reward.sum(axis=1), 0.0)
        length += live
        for e in np.flatnonzero(live & (st.terminated | st.truncated)):
            m = {METRIC_RENAMES.get(k, k): v for k, v in st.episode.get(int(e), {}).items()}
            m.update({"return": float(ret[e]), "length": float(length[e]),
                      "terminated": float(st.terminated[e])})
            rows[e] = m
            done[e] = True
            if record and e == 0:
                rec = batch.record()
        obs = st.obs
    return [r for r in rows if r is not None], rec


def play_episodes(cfg: TrainConfig, episodes: int, seed: int, actor: Actor | None = None,
                  record: bool = False) -> tuple[list[dict[str, float]], dict[str, float],
                                                 dict[str, float], Any]:
    """:func:`run_episodes` in a fresh batch of ``episodes`` environments of ``cfg``.

    Args:
        cfg: the environment (task, controller, sea, options) to play in.
        episodes: number of episodes; episode i from seed ``seed + i``.
        seed: seed of episode 0.
        actor: the policy; None plays the task's scripted guidance
            (:class:`~auvlab.rl.scripted.ScriptedGuidance`, which reads the batch's true state).
        record: also return episode 0's EpisodeRecord.

    Returns:
        (per-episode rows, mean, std, the record or None); the batch is closed.
    """
    batch = make_batch(cfg.resolved_env_id, episodes, cfg.n_auvs, **cfg.env_kwargs())
    try:
        if actor is None:
            from auvlab.rl.scripted import ScriptedGuidance, batch_core

            core = batch_core(batch)
            if core is None:
                raise ConfigError("policy", f"no scripted guidance for {cfg.resolved_env_id}")
            actor = ScriptedGuidance(core)
        rows, rec = run_episodes(actor, batch, seed, record=record)
    finally:
        batch.close()
    mean, std = aggregate(rows)
    return rows, mean, std, rec


def aggregate(episodes: Sequence[Mapping[str, float]]) -> tuple[dict[str, float],
                                                               dict[str, float]]:
    """Mean and (population) standard deviation of every metric over the episodes."""
    keys = list(episodes[0]) if episodes else []
    mean = {k: float(np.mean([e[k] for e in episodes])) for k in keys}
    std = {k: float(np.std([e[k] for e in episodes])) for k in keys}
    return mean, std


def markdown_table(episodes: Sequence[Mapping[str, float]], mean: Mapping[str, float],
                   std: Mapping[str, float], title: str) -> str:
    """A Markdown table: one row per episode, then mean ± std."""
    keys = list(mean)
    head = "| episode | " + " | ".join(keys) + " |\n|---|" + "---|" * len(keys) + "\n"
    body = "".join(
        f"| {i} | " + " | ".join(_fmt(e[k]) for k in keys) + " |\n" for i, e in enumerate(episodes)
    )
    foot = "| mean ± std | " + " | ".join(
        f"{_fmt(mean[k])} ± {_fmt(std[k])}" for k in keys) + " |\n"
    return f"# {title}\n\n{head}{body}{foot}"


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return str(v)
    return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.0f}"


def load_run_policy(path: str | Path) -> tuple[Learners, TrainConfig]:
    """The policy and the resolved config of a run folder, or of a policy archive whose
    folder holds ``config.toml``.

    Raises:
        DataFileError: no ``final_model.zip`` (or checkpoint) or no ``config.toml``.
    """
    from auvlab.config import load_toml

    p = Path(path)
    run = p if p.is_dir() else p.parent
    model = p if p.is_file() else run / "final_model.zip"
    if not model.is_file():
        from auvlab.rl.train import latest_checkpoint

        ck = latest_checkpoint(run)
        if ck is None:
            raise DataFileError(str(run), "no final_model.zip and no checkpoint in this folder")
        model = ck / "policy.zip"
    cfg_path = run / "config.toml"
    if not cfg_path.is_file():
        raise DataFileError(str(cfg_path), "a policy folder needs the run's config.toml")
    return load_learners(model), load_toml(TrainConfig, cfg_path)


def evaluate(
    policy: str | Path,
    controller: str | None = None,
    sea: str | None = None,
    episodes: int = 10,
    seed: int = 0,
    out_dir: str | Path | None = None,
    *,
    env_overrides: Mapping[str, Any] | None = None,
    manifest: str | Path | None = None,
) -> dict[str, Any]:
    """Evaluate a policy deterministically.

    Args:
        policy: a run folder, a policy archive inside one, a shipped name
            (``data-collection-s-surface-es``, see :func:`auvlab.rl.zoo.load_policy`), or
            a :data:`SCRIPTED_POLICIES` name (2 AUVs, the task's defaults).
        controller: evaluate under this controller (default: the one it was trained with).
        sea: evaluate in this sea preset (default: the training one).
        episodes: number of episodes (> 0); episode i uses seed ``seed + i``.
        seed: evaluation seed.
        out_dir: if given, write ``metrics.json``, ``metrics.md`` and (if the environment
            records episodes) ``episode.npz`` of the first episode there.
        env_overrides: further TrainConfig fields for the evaluation env (``episode_s``,
            ``env``, ``weights``, ...).
        manifest: manifest file for shipped names (default: the packaged one).

    Returns:
        ``{"policy", "task", "controller", "sea", "seed", "episodes": [...], "mean": {...},
        "std": {...}}``.

    Raises:
        ConfigError: ``episodes < 1`` or an invalid override (field named).
        DataFileError: the policy cannot be found or read.
    """
    if episodes < 1:
        raise ConfigError("episodes", f"must be >= 1, got {episodes}")
    p = Path(policy)
    learners: Actor | None = None  # None: the scripted guidance, built with the environments
    if str(policy) in SCRIPTED_POLICIES:
        cfg = TrainConfig(task=SCRIPTED_POLICIES[str(policy)], n_auvs=2)  # type: ignore[arg-type]
    elif p.exists():
        learners, cfg = load_run_policy(p)
    else:
        from auvlab.rl.zoo import load_policy

        learners, cfg = load_policy(str(policy), manifest=manifest)
    cfg = with_overrides(cfg, controller=controller, sea=sea, **dict(env_overrides or {}))
    rows, mean, std, rec = play_episodes(cfg, episodes, seed, learners,
                                         record=out_dir is not None)
    doc: dict[str, Any] = {
        "policy": str(policy), "task": cfg.task if cfg.is_auvlab else cfg.resolved_env_id,
        "controller": cfg.controller, "sea": cfg.sea, "n_auvs": cfg.n_auvs, "seed": seed,
        "episodes": rows, "mean": mean, "std": std,
    }
    if out_dir is not None:
        out = Path(out_dir)
        atomic_write_text(out / "metrics.json", json.dumps(doc, indent=2))
        title = f"{doc['task']} · {cfg.controller} · {cfg.sea} · seed {seed}"
        atomic_write_text(out / "metrics.md", markdown_table(rows, mean, std, title))
        if rec is not None:
            from auvlab.viz.record import RECORD_FILENAME

            rec.save(out / RECORD_FILENAME)
    return doc
