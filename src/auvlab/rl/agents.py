"""TD3 learners for N agents: one per AUV (independent, the paper) or one shared.

Each learner is a plain Stable-Baselines3 :class:`~stable_baselines3.TD3` (actor, twin critics,
targets, optimisers and its ``train()`` update: smoothed target, clipped double-Q, delayed actor,
Polyak). SB3's ``learn()`` assumes one agent per environment, so the trainer
(:mod:`auvlab.rl.train`) runs the collection loop itself, as CleanRL does, and calls each
learner's ``train(gradient_steps, batch_size)``, the documented SB3 entry point of an update.

* ``independent``: learner i acts for and learns from AUV i only, with its own buffer (the
  paper: "one independent agent per AUV").
* ``shared``: one learner acts for every AUV and stores every AUV's transition in one buffer
  (parameter sharing; the same update count per environment step as one independent learner).

A policy is saved as one ``.zip`` archive holding ``policy.json`` (layout, agent count) and one
SB3 model archive per learner (``learner_<i>.zip``; ``TD3.load`` opens each).
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3 import TD3
from stable_baselines3.common.logger import Logger

from auvlab.errors import DataFileError
from auvlab.rl.buffers import SeededReplayBuffer
from auvlab.rl.config import TD3Hyperparams

__all__ = ["Learners", "load_learners", "POLICY_FORMAT"]

POLICY_FORMAT = "auvlab.TD3Policy/1"
"""Value of ``policy.json["format"]`` inside every saved policy archive."""

Layout = Literal["independent", "shared"]


class _SpacesEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Carries one agent's spaces into SB3's constructor; never stepped."""

    def __init__(self, observation_space: spaces.Box, action_space: spaces.Box) -> None:
        self.observation_space = observation_space
        self.action_space = spaces.Box(-1.0, 1.0, action_space.shape, np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        raise NotImplementedError("auvlab.rl drives the environments itself")

    def step(self, action: Any) -> Any:
        raise NotImplementedError("auvlab.rl drives the environments itself")


def _td3(obs_space: spaces.Box, act_space: spaces.Box, hp: TD3Hyperparams, seed: int) -> TD3:
    model = TD3(
        "MlpPolicy",
        _SpacesEnv(obs_space, act_space),
        learning_rate=hp.learning_rate,
        buffer_size=hp.buffer_size,
        learning_starts=hp.learning_starts,
        batch_size=hp.batch_size,
        tau=hp.tau,
        gamma=hp.gamma,
        policy_delay=hp.policy_delay,
        target_policy_noise=hp.target_policy_noise,
        target_noise_clip=hp.target_noise_clip,
        replay_buffer_class=SeededReplayBuffer,
        replay_buffer_kwargs={"seed": seed},
        policy_kwargs={"net_arch": {"pi": list(hp.net_arch), "qf": list(hp.critic_arch)}},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


class Learners:
    """The TD3 learner(s) of a run.

    Args:
        models: one SB3 TD3 per agent (independent) or a single one (shared).
        layout: ``"independent"`` or ``"shared"``.
        n_agents: N.
    """

    def __init__(self, models: list[TD3], layout: Layout, n_agents: int) -> None:
        if layout == "independent" and len(models) != n_agents:
            raise ValueError(f"independent layout needs {n_agents} models, got {len(models)}")
        if layout == "shared" and len(models) != 1:
            raise ValueError("shared layout needs exactly one model")
        self.models = models
        self.layout: Layout = layout
        self.n_agents = n_agents

    @classmethod
    def build(cls, obs_space: spaces.Box, act_space: spaces.Box, n_agents: int, layout: Layout,
              hp: TD3Hyperparams, seed: int) -> Learners:
        """Fresh learners; learner i is seeded ``seed + i`` (networks and replay sampling)."""
        n = n_agents if layout == "independent" else 1
        return cls([_td3(obs_space, act_space, hp, seed + i) for i in range(n)], layout,
                   n_agents)

    # ------------------------------------------------------------------ acting
    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Deterministic actions (E, N, A) in [-1, 1] for observations (E, N, D)."""
        E, N, _ = obs.shape
        with th.no_grad():
            if self.layout == "shared":
                x = th.as_tensor(obs.reshape(E * N, -1))
                return self.models[0].actor(x).numpy().reshape(E, N, -1)
            return np.stack([m.actor(th.as_tensor(obs[:, i])).numpy()
                             for i, m in enumerate(self.models)], axis=1)

    # ------------------------------------------------------------------ learning
    @property
    def buffers(self) -> list[SeededReplayBuffer]:
        """Each learner's replay buffer."""
        return [m.replay_buffer for m in self.models]  # type: ignore[misc]

    def add(self, obs: NDArray[np.float32], next_obs: NDArray[np.float32],
            action: NDArray[np.float32], reward: NDArray[np.float64],
            terminated: NDArray[np.bool_], valid: NDArray[np.bool_]) -> None:
        """Store the valid rows of one batch step: obs/next_obs (E, N, D), action (E, N, A),
        reward (E, N), terminated and valid (E,)."""
        rows = np.flatnonzero(valid)
        if rows.size == 0:
            return
        o, o2, a, r = obs[rows], next_obs[rows], action[rows], reward[rows]
        d = np.broadcast_to(terminated[rows, None], r.shape)
        if self.layout == "shared":
            k = rows.size * self.n_agents
            self.buffers[0].add_batch(o.reshape(k, -1), o2.reshape(k, -1), a.reshape(k, -1),
                                      r.reshape(k), d.reshape(k))
            return
        for i, buf in enumerate(self.buffers):
            buf.add_batch(o[:, i], o2[:, i], a[:, i], r[:, i], d[:, i])

    def train(self, gradient_steps: int, batch_size: int) -> dict[str, float]:
        """``gradient_steps`` TD3 updates of every learner; mean losses by name."""
        out: dict[str, float] = {}
        if gradient_steps <= 0:
            return out
        for i, m in enumerate(self.models):
            m.train(gradient_steps=gradient_steps, batch_size=batch_size)
            vals = m.logger.name_to_value
            for k in ("train/critic_loss", "train/actor_loss"):
                if k in vals:
                    out[f"learner_{i}/{k.split('/')[1]}"] = float(vals[k])
            m.logger.dump(0)
        return out

    @property
    def n_updates(self) -> int:
        """Gradient updates done by learner 0 (all learners do the same number)."""
        return int(self.models[0]._n_updates)

    # ------------------------------------------------------------------ saving
    def save(self, path: str | Path, buffers_dir: str | Path | None = None) -> Path:
        """Write the policy archive to ``path`` (and, if given, each buffer to ``buffers_dir``)."""
        p = Path(path)
        with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            meta = {"format": POLICY_FORMAT, "layout": self.layout, "n_agents": self.n_agents,
                    "n_learners": len(self.models)}
            zf.writestr("policy.json", json.dumps(meta, indent=2))
            for i, m in enumerate(self.models):
                bio = io.BytesIO()
                m.save(bio)
                zf.writestr(f"learner_{i}.zip", bio.getvalue())
        if buffers_dir is not None:
            for i, m in enumerate(self.models):
                m.save_replay_buffer(Path(buffers_dir) / f"buffer_{i}.pkl")
        return p


def load_learners(path: str | Path, buffers_dir: str | Path | None = None) -> Learners:
    """Load a policy archive written by :meth:`Learners.save` (and its buffers, if given).

    Raises:
        DataFileError: the file is missing or is not an auvlab policy archive.
    """
    p = Path(path)
    try:
        with zipfile.ZipFile(p) as zf:
            meta = json.loads(zf.read("policy.json"))
            if meta.get("format") != POLICY_FORMAT:
                raise DataFileError(str(p), f"not a {POLICY_FORMAT} archive: {meta.get('format')}")
            blobs = [zf.read(f"learner_{i}.zip") for i in range(int(meta["n_learners"]))]
    except FileNotFoundError:
        raise DataFileError(str(p), "policy file not found") from None
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
        raise DataFileError(str(p), f"not an auvlab policy archive ({exc})") from None
    models = []
    for i, blob in enumerate(blobs):
        m = TD3.load(io.BytesIO(blob), device="cpu")
        m.set_logger(Logger(folder=None, output_formats=[]))
        if buffers_dir is not None:
            m.load_replay_buffer(Path(buffers_dir) / f"buffer_{i}.pkl")
        models.append(m)
    return Learners(models, meta["layout"], int(meta["n_agents"]))
