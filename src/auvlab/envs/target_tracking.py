"""``auvlab/TargetTracking-v0``: N REMUS 100 AUVs follow a manoeuvring target (paper Fig. 6b)."""

from __future__ import annotations

from typing import ClassVar

from auvlab.envs.base import AuvlabEnv

__all__ = ["TargetTrackingEnv"]


class TargetTrackingEnv(AuvlabEnv):
    """3D target tracking with REMUS 100 AUVs among cylindrical obstacles.

    ## Description
    N AUVs (default 2) must keep a target moving near 20 m depth, with seeded unpredictable
    turns and speed changes, within 30 m, while avoiding the seabed (40-55 m deep), three
    vertical cylinders and each other, keeping a safe depth and staying within 100 m of each
    other (acoustic link) in a 350 × 300 m region (task rules in
    :mod:`auvlab.tasks.target_tracking`). A USV on the surface follows the AUVs and fixes
    their (and the target's) positions by USBL when ``usbl=True``. RL step 1 s, 20 controller
    sub-steps, controller and sea as in :class:`~auvlab.envs.data_collection.DataCollectionEnv`.

    ## Action Space
    ``Box(-1, 1, (3 N,), float32)``, paper Eq. (6) per AUV: θ_ref = a · 30° [rad],
    ψ̇_ref = a · 0.26 [rad/s], n_ref = (a + 1)/2 · 1525 [rpm].

    ## Observation Space
    ``Box(-1, 1, (N D,), float32)``, D = 15 + S + 3 (N − 1) + 3 (32 for N = 2): the blocks of
    :class:`~auvlab.envs.data_collection.DataCollectionEnv` with the goal offset pointing at the
    target and the task block the target's velocity in the AUV's body frame / 1.5 m/s.

    ## Rewards
    Per AUV ``r = scale · Σ λ_i R_i`` over ``tracking`` (1 in range, −(d − 30)/30 beyond),
    ``collision`` (AUV, obstacle and seabed intrusion [m]), ``depth_band``, ``communication``,
    ``connectivity`` (N > 2, Fiedler value) and ``energy`` (−P [W])
    (:func:`auvlab.tasks.target_tracking.reward_terms`); the returned reward is the sum over
    AUVs, the parts are in ``info`` as for data collection.

    ## Starting State
    Target uniform inside a 40 m border margin, clear of the obstacles; AUVs at rest on a
    10-25 m ring around it at its depth, ≥ 10 m apart, random heading.

    ## Episode End
    ``terminated``: seabed contact, two AUVs within 5 m, or an AUV inside an obstacle;
    ``truncated``: ``episode_s`` (1000 s). ``info["episode"]``: mean tracking distance, time
    in range, time connected, EC, DT, distance, collisions.

    ## Arguments
    As :class:`~auvlab.envs.data_collection.DataCollectionEnv`
    (:class:`auvlab.envs.config.EnvOptions`); ``task={...}`` overrides
    :class:`~auvlab.tasks.target_tracking.TargetTrackingConfig` fields.

    ## Version History
    * v0: initial version.
    """

    task: ClassVar[str] = "target_tracking"
