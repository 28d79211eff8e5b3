"""Native batched ``gymnasium.vector.VectorEnv``s: all environments in one batched core call.

``gymnasium.make_vec("auvlab/DataCollection-v0", num_envs=64,
vectorization_mode="vector_entry_point")`` (or the classes directly) steps every environment
with one :meth:`BatchedCore.step`: one compiled kernel call for all vehicles' sub-steps and
vectorised task, reward and observation code, not a loop over copies. Spaces are the single
environment's, batched with :func:`gymnasium.vector.utils.batch_space`.

**Autoreset**: :attr:`AutoresetMode.NEXT_STEP` (Gymnasium 1.x's default): the step after an
episode ends resets that environment, ignores its action and returns its first observation
with reward 0 and ``terminated = truncated = False``.

**Seeding**: ``reset(seed=s)`` seeds environment i with ``s + i`` (a list gives one seed each),
exactly as ``SyncVectorEnv`` would seed its copies, and environment i then plays bit for bit the
episode of a single environment reset with that seed.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from auvlab.envs.base import render_record
from auvlab.envs.config import build_options
from auvlab.envs.core import CORES, BatchedCore
from auvlab.errors import ConfigError

__all__ = ["AuvlabVectorEnv", "DataCollectionVectorEnv", "TargetTrackingVectorEnv"]


class AuvlabVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]):
    """Base of the two batched environments.

    Args:
        num_envs: number of environments.
        render_mode: None or ``"rgb_array"`` (renders environment 0).
        **options: see :class:`~auvlab.envs.config.EnvOptions`.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4,
                                          "autoreset_mode": AutoresetMode.NEXT_STEP}
    task: ClassVar[str]
    core: BatchedCore

    def __init__(self, num_envs: int = 1, render_mode: str | None = None,
                 max_episode_steps: int | None = None, **options: Any) -> None:
        if render_mode is not None and render_mode != "rgb_array":
            raise ConfigError("render_mode", f"unsupported {render_mode!r}; use 'rgb_array'")
        self.render_mode = render_mode
        self.num_envs = int(num_envs)
        self.options = build_options(**options)
        self.core = CORES[self.task](self.num_envs, self.options)
        self.core.record_env = 0
        self.max_episode_steps = max_episode_steps
        n, d = self.core.n_auvs, self.core.obs_dim
        self.n_auvs = n
        self.single_observation_space = spaces.Box(-1.0, 1.0, (n * d,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (3 * n,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._gens: list[np.random.Generator] | None = None
        self._started = False

    def _seed_gens(self, seed: int | list[int | None] | None) -> list[np.random.Generator]:
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ConfigError("seed", f"expected {self.num_envs} seeds, got {len(seeds)}")
        return [seeding.np_random(s)[0] for s in seeds]

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every environment (a seed re-seeds their generators)."""
        if seed is not None or self._gens is None:
            self._gens = self._seed_gens(seed)
        obs = self.core.reset(np.arange(self.num_envs), self._gens)
        self._autoreset[:] = False
        self._started = True
        return obs.reshape(self.num_envs, -1), {}

    def step(self, actions: NDArray[Any]) -> tuple[NDArray[np.float32], NDArray[np.float64],
                                                   NDArray[np.bool_], NDArray[np.bool_],
                                                   dict[str, Any]]:
        """One RL step of every environment (NEXT_STEP autoreset)."""
        if not self._started:
            raise ConfigError("reset", "call reset() before step()")
        E, N = self.num_envs, self.n_auvs
        a = np.asarray(actions, dtype=np.float64).reshape(E, N, 3)
        reset_rows = np.flatnonzero(self._autoreset)
        r = self.core.step(a, active=~self._autoreset)
        obs = r.obs.reshape(E, -1)
        reward = r.reward.sum(axis=1)
        term, trunc = r.terminated.copy(), r.truncated.copy()
        if self.max_episode_steps is not None:
            trunc |= (self.core.steps >= self.max_episode_steps) & ~term
        if reset_rows.size:
            obs[reset_rows] = self.core.reset(
                reset_rows, [self.core.rngs[e] for e in reset_rows]).reshape(reset_rows.size, -1)
            reward[reset_rows] = 0.0
            term[reset_rows] = False
            trunc[reset_rows] = False
        self._autoreset = term | trunc
        info = dict(r.info)
        info["reward_per_auv"] = r.reward
        return obs, reward, term, trunc, info

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:  # type: ignore[override]
        """``rgb_array`` of environment 0 (top view and depth profile)."""
        if self.render_mode is None:
            return None
        return (render_record(self.core.record()),)

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release."""


class DataCollectionVectorEnv(AuvlabVectorEnv):
    """Batched :class:`~auvlab.envs.data_collection.DataCollectionEnv` (same spaces per env)."""

    task: ClassVar[str] = "data_collection"


class TargetTrackingVectorEnv(AuvlabVectorEnv):
    """Batched :class:`~auvlab.envs.target_tracking.TargetTrackingEnv` (same spaces per env)."""

    task: ClassVar[str] = "target_tracking"
