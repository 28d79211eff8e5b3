"""A scripted guidance policy: demonstrations for the replay buffer's warm-up.

:class:`ScriptedGuidance` computes Eq. (6) actions ``[θ_ref, ψ̇_ref, n_ref]`` (normalised to
[-1, 1]) from the environment core's **true** state, not from the observation: each AUV turns
toward its goal (yaw rate ∝ bearing error, saturated), pitches toward a goal depth
(∝ depth error) and runs at full rpm. The goal is the AUV's target node (data collection) or
the tracked target (target tracking, AUVs spread sideways); the goal depth keeps ``altitude_m``
above the seabed, under the AUV and under the goal, so the vehicle cruises above the terrain
and descends onto the node's 18 m service sphere. On S-surface, ES, 2 AUVs it serves 10–23
nodes per 1000 s episode.

It is used by :func:`auvlab.rl.train.train` when ``TrainConfig.warmup == "scripted"``: during
``learning_starts`` the replay buffer is seeded with demonstrations from this scripted guidance
policy plus Gaussian exploration noise (``action_noise_sigma``) instead of uniform random
actions, so the critics see transitions that reach targets before the actor takes over. It is
not a learned policy and never acts after the warm-up.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from auvlab.envs.core import BatchedCore
from auvlab.rl.batch import AgentBatch

__all__ = ["ScriptedGuidance", "batch_core"]


def batch_core(batch: AgentBatch) -> BatchedCore | None:
    """The batched core behind an :class:`AgentBatch` (None for a non-auvlab env)."""
    v = batch.venv
    for owner in (v, getattr(v, "unwrapped", None)):
        core = getattr(owner, "core", None)
        if isinstance(core, BatchedCore):
            return core
    return None


class ScriptedGuidance:
    """Waypoint guidance from the true state of a :class:`~auvlab.envs.core.BatchedCore`.

    Args:
        core: the environments' core (:func:`batch_core`).
        altitude_m: goal height above the seabed [m].
        yaw_gain: yaw-rate action per rad of bearing error.
        depth_scale_m: depth error giving a full pitch action [m].
        rpm: propeller action in [-1, 1] (1: full rpm).
        spacing_m: with one goal shared by all AUVs (target tracking), AUV i aims
            ``(i − (N − 1) / 2) · spacing_m`` east of it, so that the AUVs do not converge
            on one point and collide.
    """

    def __init__(self, core: BatchedCore, *, altitude_m: float = 12.0, yaw_gain: float = 2.0,
                 depth_scale_m: float = 10.0, rpm: float = 1.0, spacing_m: float = 30.0
                 ) -> None:
        self.core = core
        self.altitude_m = float(altitude_m)
        self.yaw_gain = float(yaw_gain)
        self.depth_scale_m = float(depth_scale_m)
        self.rpm = float(rpm)
        self.spacing_m = float(spacing_m)

    def act(self, obs: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        """(n_envs, n_auvs, 3) actions in [-1, 1] (``obs`` is ignored: the true state is used)."""
        c = self.core
        E, N = c.n_envs, c.n_auvs
        eta = c.eta.reshape(E, N, 6)
        g = c.goals()
        goal = np.broadcast_to(g, (E, N, 3)).copy()
        if g.shape[1] == 1 and N > 1:
            goal[..., 1] += (np.arange(N) - 0.5 * (N - 1)) * self.spacing_m
        d = goal - eta[..., :3]
        bearing = np.arctan2(d[..., 1], d[..., 0])
        err = (bearing - eta[..., 5] + np.pi) % (2.0 * np.pi) - np.pi
        floor = np.minimum(c.seabed(eta[..., :2]), c.seabed(goal[..., :2])) - self.altitude_m
        z_goal = np.minimum(goal[..., 2], floor)
        a = np.empty((E, N, 3))
        a[..., 0] = np.clip(-(z_goal - eta[..., 2]) / self.depth_scale_m, -1.0, 1.0)
        a[..., 1] = np.clip(self.yaw_gain * err, -1.0, 1.0)
        a[..., 2] = self.rpm
        return a.astype(np.float32)
