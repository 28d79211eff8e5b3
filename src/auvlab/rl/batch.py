"""The trainer's view of the environments: a batch of ``E`` environments × ``N`` agents.

Training and evaluation step a Gymnasium ``VectorEnv`` (auvlab's native batched one, built with
``vectorization_mode="vector_entry_point"``: one compiled call for every vehicle of every
environment; any other id gets a ``SyncVectorEnv``) and see it as arrays with an agent axis:

* observations ``(E, N, D)``: auvlab's single-agent convention concatenates the N per-AUV
  Eq. (5) vectors (AUV i at ``[i D, (i + 1) D)``), so a reshape gives each AUV its own row,
  which is exactly what the PettingZoo ``ParallelEnv`` hands each agent, for E environments at
  once;
* actions ``(E, N, A)`` in the policy's [-1, 1] scale (mapped to the env's bounds here);
* rewards ``(E, N)``: each AUV's own Eq. (7) reward (``info["reward_per_auv"]``).

Autoreset is Gymnasium 1.x's ``NEXT_STEP``: the step after an episode ends resets that
environment; :class:`BatchStep` marks those rows ``valid = False`` so that no transition from a
final observation to a first one is ever stored or counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from numpy.typing import NDArray

from auvlab.errors import ConfigError

__all__ = ["BatchStep", "AgentBatch", "make_batch"]


@dataclass(frozen=True, slots=True)
class BatchStep:
    """One step of the batch.

    Attributes:
        obs: (E, N, D) observations to act on next (first observations after an autoreset).
        reward: (E, N) per-agent rewards.
        terminated: (E,) true terminations (seabed, collision).
        truncated: (E,) time-limit ends.
        valid: (E,) false for environments that were only being reset in this step.
        reward_terms: term name -> (E, N) unweighted R_i this step (empty if the env has none).
        reward_weighted: term name -> (E, N) weighted contributions ``scale · λ_i · R_i``.
        episode: env index -> episode metrics dict, for environments whose episode just ended.
    """

    obs: NDArray[np.float32]
    reward: NDArray[np.float64]
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    valid: NDArray[np.bool_]
    reward_terms: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    reward_weighted: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    episode: dict[int, dict[str, float]] = field(default_factory=dict)


class AgentBatch:
    """A ``VectorEnv`` seen as ``(E, N, ...)`` arrays (see the module docstring).

    Args:
        venv: a Gymnasium ``VectorEnv`` in ``NEXT_STEP`` autoreset mode whose single spaces are
            Boxes of ``N * D`` observations and ``N * A`` actions.
        n_agents: N.

    Attributes:
        n_envs, n_agents: E and N.
        observation_space: one agent's Box (D,).
        action_space: one agent's Box (A,) in the env's units.
    """

    def __init__(self, venv: VectorEnv, n_agents: int) -> None:
        mode = venv.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode != AutoresetMode.NEXT_STEP:
            raise ConfigError("autoreset_mode", f"{mode} is not supported; use NEXT_STEP")
        so, sa = venv.single_observation_space, venv.single_action_space
        if not (isinstance(so, spaces.Box) and isinstance(sa, spaces.Box)):
            raise ConfigError("env_id", "TD3 needs Box observation and action spaces")
        if so.shape[0] % n_agents or sa.shape[0] % n_agents or len(so.shape) != 1:
            raise ConfigError("n_auvs", f"spaces {so.shape}, {sa.shape} do not split in "
                              f"{n_agents} agents")
        self.venv = venv
        self.n_envs = int(venv.num_envs)
        self.n_agents = int(n_agents)
        d, a = so.shape[0] // n_agents, sa.shape[0] // n_agents
        self.observation_space = spaces.Box(
            so.low.reshape(n_agents, d)[0], so.high.reshape(n_agents, d)[0], dtype=np.float32)
        self.action_space = spaces.Box(
            sa.low.reshape(n_agents, a)[0], sa.high.reshape(n_agents, a)[0], dtype=np.float32)
        self._low = self.action_space.low.astype(np.float64)
        self._high = self.action_space.high.astype(np.float64)
        self._resetting = np.zeros(self.n_envs, dtype=bool)

    def reset(self, seed: int | list[int] | None) -> NDArray[np.float32]:
        """Reset all environments (environment i gets ``seed + i``); (E, N, D)."""
        obs, _ = self.venv.reset(seed=seed)
        self._resetting[:] = False
        return self._split(obs)

    def _split(self, obs: NDArray[Any]) -> NDArray[np.float32]:
        return np.asarray(obs, dtype=np.float32).reshape(self.n_envs, self.n_agents, -1)

    def step(self, action: NDArray[np.float32]) -> BatchStep:
        """Step with (E, N, A) actions in [-1, 1] (mapped linearly to the env's bounds)."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        env_a = self._low + 0.5 * (a + 1.0) * (self._high - self._low)
        obs, reward, term, trunc, info = self.venv.step(
            env_a.reshape(self.n_envs, -1).astype(np.float32))
        valid = ~self._resetting
        per_agent = info.get("reward_per_auv")
        if per_agent is None:
            per_agent = np.asarray(reward, dtype=np.float64).reshape(self.n_envs, 1)
            per_agent = np.broadcast_to(per_agent / self.n_agents,
                                        (self.n_envs, self.n_agents))
        terms, weighted = ({k: np.asarray(v, dtype=np.float64).reshape(self.n_envs, -1)
                            for k, v in (info.get(key) or {}).items()}
                           for key in ("reward_terms", "reward_weighted"))
        term = np.asarray(term, dtype=bool) & valid
        trunc = np.asarray(trunc, dtype=bool) & valid
        done = term | trunc
        episode = _episode_rows(info, np.flatnonzero(done))
        self._resetting = done
        return BatchStep(self._split(obs), np.asarray(per_agent, dtype=np.float64), term, trunc,
                         valid, terms, weighted, episode)

    def record(self) -> Any | None:
        """Environment 0's :class:`~auvlab.viz.record.EpisodeRecord` so far, if it records."""
        for owner in (self.venv, getattr(self.venv, "core", None)):
            fn = getattr(owner, "record", None)
            if callable(fn):
                return fn()
        return None

    def close(self) -> None:
        """Close the environments."""
        self.venv.close()


def _episode_rows(info: dict[str, Any], rows: NDArray[np.int64]) -> dict[int, dict[str, float]]:
    """Per-env episode metrics from ``info["episode"]`` (dict of (E,) arrays), if present."""
    ep = info.get("episode")
    if not isinstance(ep, dict) or rows.size == 0:
        return {}
    out: dict[int, dict[str, float]] = {}
    for e in rows:
        row: dict[str, float] = {}
        for k, v in ep.items():
            if k.startswith("_"):
                continue
            a = np.asarray(v)
            if a.ndim >= 1 and a.shape[0] > e:
                row[k] = float(np.asarray(a[e]).mean())
        out[int(e)] = row
    return out


def make_batch(env_id: str, n_envs: int, n_agents: int, **env_kwargs: Any) -> AgentBatch:
    """Build the batch for ``env_id`` (native vector entry point when the id has one).

    Raises:
        ConfigError: the id is unknown or its options are invalid (the field is named).
    """
    import auvlab.envs  # noqa: F401  (registers the auvlab ids)

    try:
        spec = gym.spec(env_id)
    except gym.error.Error as exc:
        raise ConfigError("env_id", f"unknown Gymnasium id {env_id!r} ({exc})") from None
    mode = "vector_entry_point" if spec.vector_entry_point is not None else "sync"
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode=mode, **env_kwargs)
    return AgentBatch(venv, n_agents)
