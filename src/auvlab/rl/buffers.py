"""A replay buffer that samples from its own seeded generator (STYLE rule 8).

SB3's :class:`~stable_baselines3.common.buffers.ReplayBuffer` samples indices with the global
``np.random``; this subclass draws them from ``self.rng`` instead, so a run's replay sampling
depends only on its seed, and the generator's state travels with the pickled buffer into every
checkpoint (resume continues the same stream). The trainer writes flat rows
(:meth:`SeededReplayBuffer.add_batch`): one per valid environment (independent learners) or per
valid environment and AUV (shared learner).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples

__all__ = ["SeededReplayBuffer"]


class SeededReplayBuffer(ReplayBuffer):
    """SB3 replay buffer with generator-based sampling and a batched :meth:`add_batch`.

    Args:
        buffer_size: capacity in transitions, summed over the ``n_envs`` slots.
        observation_space: one agent's observation space.
        action_space: one agent's action space.
        n_envs: parallel slots written per :meth:`add_batch` call.
        seed: seed of the sampling generator.
        **kwargs: passed to :class:`ReplayBuffer` (``device``).
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        n_envs: int = 1,
        seed: int = 0,
        **kwargs: Any,
    ) -> None:
        kwargs.pop("optimize_memory_usage", None)
        kwargs.pop("handle_timeout_termination", None)
        kwargs.setdefault("device", "cpu")
        super().__init__(
            buffer_size, observation_space, action_space, n_envs=n_envs,
            optimize_memory_usage=False, handle_timeout_termination=True, **kwargs,
        )
        self.rng = np.random.default_rng(seed)

    def n_transitions(self) -> int:
        """Transitions stored (all slots)."""
        return (self.buffer_size if self.full else self.pos) * self.n_envs

    def add_batch(
        self,
        obs: NDArray[np.float32],
        next_obs: NDArray[np.float32],
        action: NDArray[np.float32],
        reward: NDArray[np.float64],
        terminated: NDArray[np.bool_],
    ) -> None:
        """Store ``k`` transitions in consecutive positions of slot 0 (needs ``n_envs == 1``).

        Args:
            obs: (k, D) observations.
            next_obs: (k, D) the true next observations (the final one at an episode end,
                never the autoreset one).
            action: (k, A) actions in the policy's [-1, 1] scale.
            reward: (k,) rewards.
            terminated: (k,) true terminations (time-limit ends are *not* terminations: the
                target bootstraps through them).
        """
        if self.n_envs != 1:
            raise ValueError("add_batch writes flat rows; build the buffer with n_envs=1")
        k = int(np.shape(reward)[0])
        if k > self.buffer_size:  # keep the newest ones
            obs, next_obs, action = obs[-self.buffer_size:], next_obs[-self.buffer_size:], \
                action[-self.buffer_size:]
            reward, terminated = reward[-self.buffer_size:], terminated[-self.buffer_size:]
            k = self.buffer_size
        idx = (self.pos + np.arange(k)) % self.buffer_size
        self.observations[idx, 0] = obs
        self.next_observations[idx, 0] = next_obs
        self.actions[idx, 0] = action
        self.rewards[idx, 0] = reward
        self.dones[idx, 0] = terminated
        self.timeouts[idx, 0] = 0.0
        if self.pos + k >= self.buffer_size:
            self.full = True
        self.pos = int((self.pos + k) % self.buffer_size)

    def sample(self, batch_size: int, env: Any = None) -> ReplayBufferSamples:
        """``batch_size`` transitions drawn uniformly (with replacement) over all stored ones."""
        upper = self.buffer_size if self.full else self.pos
        flat = self.rng.integers(0, upper * self.n_envs, size=batch_size)
        t = flat // self.n_envs
        # the trainer's flat rows (one slot): a scalar slot index, so one index array
        e = 0 if self.n_envs == 1 else flat % self.n_envs
        data = (
            self.observations[t, e],
            self.actions[t, e],
            self.next_observations[t, e],
            (self.dones[t, e] * (1.0 - self.timeouts[t, e])).reshape(-1, 1),
            self.rewards[t, e].reshape(-1, 1),
        )
        if self.device.type == "cpu":
            # fancy indexing made fresh arrays, so torch may share them instead of copying:
            # the same values and dtypes as SB3's to_torch
            return ReplayBufferSamples(*(th.from_numpy(x) for x in data))
        return ReplayBufferSamples(*tuple(map(self.to_torch, data)))
