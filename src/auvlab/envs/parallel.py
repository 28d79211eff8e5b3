"""Multi-AUV PettingZoo ``ParallelEnv``s: one agent per AUV (``"auv_0"`` … ``"auv_{N-1}"``).

Each agent observes its own paper Eq. (5) vector (D,), acts with its own Eq. (6) action (3,)
and gets its own Eq. (7) reward; spaces, rewards and episode ends are those of the Gymnasium
environments (:class:`~auvlab.envs.data_collection.DataCollectionEnv`,
:class:`~auvlab.envs.target_tracking.TargetTrackingEnv`), on the same batched core. An episode
ends for all agents together (a collision or the time limit ends the task); a missing agent's
action counts as zeros (an AUV that hovers ignores its action anyway).
"""

from __future__ import annotations

import functools
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from auvlab.envs.base import _first, render_record
from auvlab.envs.config import build_options
from auvlab.envs.core import CORES, BatchedCore
from auvlab.errors import ConfigError
from auvlab.viz.record import EpisodeRecord

__all__ = ["AuvlabParallelEnv", "DataCollectionParallelEnv", "TargetTrackingParallelEnv"]


class AuvlabParallelEnv(ParallelEnv[str, NDArray[np.float32], NDArray[np.float32]]):
    """Base of the two parallel environments.

    Args:
        render_mode: None or ``"rgb_array"``.
        **options: see :class:`~auvlab.envs.config.EnvOptions`.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "name": "auvlab",
                                          "is_parallelizable": True, "render_fps": 4}
    task: ClassVar[str]
    core: BatchedCore

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None and render_mode != "rgb_array":
            raise ConfigError("render_mode", f"unsupported {render_mode!r}; use 'rgb_array'")
        self.render_mode = render_mode
        self.options = build_options(**options)
        self.core = CORES[self.task](1, self.options)
        self.possible_agents = [f"auv_{i}" for i in range(self.core.n_auvs)]
        self.agents: list[str] = []
        self._obs_space = spaces.Box(-1.0, 1.0, (self.core.obs_dim,), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        #: PettingZoo's global state: every AUV's observation, concatenated in agent order.
        self.state_space = spaces.Box(-1.0, 1.0, (self.core.n_auvs * self.core.obs_dim,),
                                      np.float32)
        self._last_obs: NDArray[np.float32] | None = None
        self._np_random: np.random.Generator | None = None

    @functools.cache  # noqa: B019 - PettingZoo's documented idiom
    def observation_space(self, agent: str) -> spaces.Box:
        """Each AUV's Eq. (5) observation, Box(-1, 1, (D,))."""
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        """Each AUV's Eq. (6) action, Box(-1, 1, (3,))."""
        return self._act_space

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict[str, Any]]]:
        """Start an episode; a seed re-seeds the environment's generator."""
        if seed is not None or self._np_random is None:
            self._np_random, _ = seeding.np_random(seed)
        obs = self.core.reset([0], [self._np_random])[0]
        self._last_obs = obs
        self.agents = list(self.possible_agents)
        return ({a: obs[i] for i, a in enumerate(self.agents)},
                {a: {"time_s": 0.0} for a in self.agents})

    def step(self, actions: dict[str, Any]) -> tuple[dict[str, Any], dict[str, float],
                                                     dict[str, bool], dict[str, bool],
                                                     dict[str, dict[str, Any]]]:
        """One RL step of every AUV."""
        if not self.agents:
            raise ConfigError("reset", "the episode has ended: call reset()")
        act = np.zeros((1, self.core.n_auvs, 3))
        for i, a in enumerate(self.possible_agents):
            if a in actions:
                act[0, i] = np.asarray(actions[a], dtype=np.float64).reshape(3)
        r = self.core.step(act)
        info = _first(r.info)
        self._last_obs = r.obs[0]
        term, trunc = bool(r.terminated[0]), bool(r.truncated[0])
        obs, rew, terms, truncs, infos = {}, {}, {}, {}, {}
        for a in self.agents:
            idx = self.possible_agents.index(a)
            obs[a] = r.obs[0, idx]
            rew[a] = float(r.reward[0, idx])
            terms[a] = term
            truncs[a] = trunc
            infos[a] = {k: (v[idx] if isinstance(v, np.ndarray) and v.shape[:1] == (
                self.core.n_auvs,) else v) for k, v in info.items() if k != "reward_terms"}
            infos[a]["reward_terms"] = {k: float(v[idx]) for k, v in
                                        info["reward_terms"].items()}
        if term or trunc:
            self.agents = []
        return obs, rew, terms, truncs, infos

    def record(self) -> EpisodeRecord:
        """The episode so far as an :class:`~auvlab.viz.record.EpisodeRecord`."""
        return self.core.record({"env": type(self).__name__})

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        """``rgb_array``: top view and depth profile, (H, W, 3) uint8."""
        if self.render_mode is None:
            return None
        return render_record(self.core.record())

    def close(self) -> None:
        """Nothing to release."""

    def state(self) -> NDArray[np.float32]:
        """Global state: every AUV's latest observation concatenated in agent order, (N D,).

        What a centralised critic (MADDPG, MAPPO) reads; it stays the final observations after
        the episode ends, until the next reset.
        """
        if self._last_obs is None:
            raise ConfigError("reset", "no state before the first reset()")
        return np.asarray(self._last_obs, dtype=np.float32).reshape(-1)


class DataCollectionParallelEnv(AuvlabParallelEnv):
    """3D data collection, one PettingZoo agent per AUV.

    Spaces, rewards, start and end as :class:`~auvlab.envs.data_collection.DataCollectionEnv`,
    split per AUV: observation Box(-1, 1, (D,)), action Box(-1, 1, (3,)), own Eq. (7) reward.
    """

    task: ClassVar[str] = "data_collection"


class TargetTrackingParallelEnv(AuvlabParallelEnv):
    """3D target tracking, one PettingZoo agent per AUV.

    Spaces, rewards, start and end as :class:`~auvlab.envs.target_tracking.TargetTrackingEnv`,
    split per AUV.
    """

    task: ClassVar[str] = "target_tracking"
