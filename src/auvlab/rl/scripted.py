"""A scripted guidance policy: demonstrations for the replay buffer's warm-up.

:class:`ScriptedGuidance` computes Eq. (6) actions ``[θ_ref, ψ̇_ref, n_ref]`` (normalised to
[-1, 1]) from the environment core's **true** state, not from the observation: each AUV turns
toward its goal (yaw rate ∝ bearing error, saturated), pitches toward a goal depth
(∝ depth error) and runs at full rpm. The goal is the AUV's target node (data collection) or
the tracked target (target tracking); the goal depth keeps ``altitude_m`` above the seabed,
under the AUV and under the goal, so the vehicle cruises above the terrain and descends onto
the node's 18 m service sphere. On S-surface, ES, 2 AUVs it serves 10–23 nodes per 1000 s
episode.

With one goal shared by the AUVs (target tracking) each AUV keeps its own slot beside and
above or below the target, slows down near it, and steers around the obstacles. In 20 ES
episodes on S-surface (2026-12-18, a script outside the repo): one depth for both, no
obstacle terms and full rpm, as before, crashed all 20, after 194 s on average; the obstacle
terms alone still crashed 19 (the AUVs' loops around their slots crossed); the vertical slots
and slowing alone crashed 16, into the cylinders (the S-surface turns at ~0.1 rad/s, a ~25 m
circle at cruise); all three ran 20 of 20 for the full 1000 s, with the target in range
~850 s.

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
            ``o_i · spacing_m`` east of it, ``o_i = i − (N − 1) / 2``, so that the AUVs do not
            converge on one point and collide.
        depth_spacing_m: ... and ``o_i · depth_spacing_m`` deeper: more than the 10 m safe
            distance between AUVs, so horizontal paths that cross do not meet.
        slow_radius_m: with a shared goal, the rpm fraction falls linearly from 1 at this
            horizontal distance from the slot to ``slow_rpm`` (less overshoot around it).
        slow_rpm: the smallest rpm fraction near the slot (the fins need speed).
        obstacle_margin_m: around each cylinder: a slot within this distance of its surface
            moves radially out to it, and inside it the AUV's heading is pushed away from the
            axis, by ``obstacle_gain · ((m − s) / m)² · m / max(s, 1 m)`` (s the distance to
            the surface, m the margin) added to the unit vector toward the goal.
        obstacle_gain: strength of that push.
    """

    def __init__(self, core: BatchedCore, *, altitude_m: float = 12.0, yaw_gain: float = 2.0,
                 depth_scale_m: float = 10.0, rpm: float = 1.0, spacing_m: float = 30.0,
                 depth_spacing_m: float = 11.0, slow_radius_m: float = 15.0,
                 slow_rpm: float = 0.8, obstacle_margin_m: float = 40.0,
                 obstacle_gain: float = 3.0) -> None:
        self.core = core
        self.altitude_m = float(altitude_m)
        self.yaw_gain = float(yaw_gain)
        self.depth_scale_m = float(depth_scale_m)
        self.rpm = float(rpm)
        self.spacing_m = float(spacing_m)
        self.depth_spacing_m = float(depth_spacing_m)
        self.slow_radius_m = float(slow_radius_m)
        self.slow_rpm = float(slow_rpm)
        self.obstacle_margin_m = float(obstacle_margin_m)
        self.obstacle_gain = float(obstacle_gain)

    def act(self, obs: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        """(n_envs, n_auvs, 3) actions in [-1, 1] (``obs`` is ignored: the true state is used)."""
        c = self.core
        E, N = c.n_envs, c.n_auvs
        eta = c.eta.reshape(E, N, 6)
        g = c.goals()
        goal = np.broadcast_to(g, (E, N, 3)).copy()
        shared = g.shape[1] == 1 and N > 1
        if shared:
            o = np.arange(N) - 0.5 * (N - 1)
            goal[..., 1] += o * self.spacing_m
            goal[..., 2] += o * self.depth_spacing_m
        ob, m = c.obstacles, self.obstacle_margin_m
        avoid = ob.count > 0 and m > 0.0
        if avoid:  # slots out of the margin
            rg = goal[..., None, :2] - ob.center  # (E, N, M, 2)
            dg = np.hypot(rg[..., 0], rg[..., 1])
            out = np.clip(ob.radius + m - dg, 0.0, None) / np.maximum(dg, 1e-9)
            goal[..., :2] += (rg * out[..., None]).sum(axis=-2)
        d = goal - eta[..., :3]
        dh = np.hypot(d[..., 0], d[..., 1])
        if avoid:  # the heading pushed away from the axes inside the margin
            dhm = np.maximum(dh, 1e-9)
            hx, hy = d[..., 0] / dhm, d[..., 1] / dhm
            rel = eta[..., None, :2] - ob.center
            dist = np.hypot(rel[..., 0], rel[..., 1])
            sd = dist - ob.radius
            w = (self.obstacle_gain * np.clip((m - sd) / m, 0.0, None) ** 2 * m
                 / np.maximum(sd, 1.0) / np.maximum(dist, 1e-9))
            bearing = np.arctan2(hy + (w * rel[..., 1]).sum(axis=-1),
                                 hx + (w * rel[..., 0]).sum(axis=-1))
        else:
            bearing = np.arctan2(d[..., 1], d[..., 0])
        err = (bearing - eta[..., 5] + np.pi) % (2.0 * np.pi) - np.pi
        floor = np.minimum(c.seabed(eta[..., :2]), c.seabed(goal[..., :2])) - self.altitude_m
        z_goal = np.minimum(goal[..., 2], floor)
        a = np.empty((E, N, 3))
        a[..., 0] = np.clip(-(z_goal - eta[..., 2]) / self.depth_scale_m, -1.0, 1.0)
        a[..., 1] = np.clip(self.yaw_gain * err, -1.0, 1.0)
        if shared and self.slow_radius_m > 0.0:  # rpm fraction f -> action 2 f - 1
            f = np.clip(dh / self.slow_radius_m, self.slow_rpm, 1.0)
            a[..., 2] = np.clip(2.0 * f - 1.0, -1.0, self.rpm)
        else:
            a[..., 2] = self.rpm
        return a.astype(np.float32)
