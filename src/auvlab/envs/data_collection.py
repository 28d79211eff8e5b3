"""``auvlab/DataCollection-v0``: N REMUS 100 AUVs serve seabed sensor nodes (paper Sec. IV)."""

from __future__ import annotations

from typing import ClassVar

from auvlab.envs.base import AuvlabEnv

__all__ = ["DataCollectionEnv"]


class DataCollectionEnv(AuvlabEnv):
    """3D data collection with REMUS 100 AUVs in (extreme) seas.

    ## Description
    N AUVs (default 2) fly over a 200 × 200 m seabed 39-58 m deep and collect data from 60
    sensor nodes on it (paper Sec. IV; task rules in :mod:`auvlab.tasks.data_collection`). Each
    AUV has its own target node; within 18 m (3-D) it serves the node and holds station over it
    for the upload time ``⌈Q · fill / R(d)⌉`` s, then picks the next node. While an AUV hovers
    the environment holds it on station and ignores its action (``info["action_ignored"]``).
    Each RL step (1 s) runs 20 closed-loop sub-steps of 0.05 s of the chosen controller
    (``s-surface``, ``pid``, ``pvs``, ``pvs-paper``, ``ideal``) in the chosen sea (``calm``,
    ``es``, ``ves``).

    ## Action Space
    ``Box(-1, 1, (3 N,), float32)``; for AUV i the slice ``[3i, 3i + 3)`` is paper Eq. (6):

    | index | reference | mapping | unit |
    |-------|-----------|---------|------|
    | 3i    | pitch θ_ref (+ nose up) | a · 30° | rad |
    | 3i+1  | yaw rate ψ̇_ref (+ starboard) | a · 0.26 | rad/s |
    | 3i+2  | propeller n_ref | (a + 1)/2 · 1525 | rpm |

    ## Observation Space
    ``Box(-1, 1, (N D,), float32)``: AUV i's paper Eq. (5) vector at ``[i D, (i+1) D)``,
    ``D = 15 + S + 3 (N − 1) + 3`` (S = 11 sonar beams; D = 32 for N = 2). Blocks, in the body
    frame, normalised (table in :mod:`auvlab.tasks.observation`):

    | block | content | unit | scale |
    |-------|---------|------|-------|
    | 0-2   | offset to the target node | m | /300 |
    | 3-5   | ADCP water velocity | m/s | /4 |
    | 6-7   | depth, altitude | m | 2x/60 − 1 |
    | 8-11  | attitude quaternion (IMU) | - | unit |
    | 12-14 | angular rates p, q, r (IMU) | rad/s | /0.5 |
    | 15 …  | sonar ranges (no echo = +1) | m | 2x/60 − 1 |
    | …     | other AUVs' offsets | m | /300 |
    | last 3| target fill, hovering flag, overflows | - | [-1, 1] |

    With ``usbl=True`` own and other positions are USBL fixes from a USV following the AUVs;
    with ``noise=False`` every sensor is exact.

    ## Rewards
    Per AUV, paper Eq. (7): ``r = scale · Σ λ_i R_i`` over the terms ``waypoint`` (progress
    toward the target, (d_prev − d_now) / 285.6 m), ``service`` (1 per node served), ``energy``
    (−P [W]), ``border``, ``depth_band``, ``collision`` and ``crash`` (−1 for the AUVs that end
    the episode) (:func:`auvlab.tasks.data_collection.reward_terms`); defaults
    λ = (4000, 4000, 0.1, 6, 12, 500, 10000), scale 0.01. The returned reward is the sum over AUVs;
    ``info["reward_terms"]`` (unweighted R_i per AUV), ``info["reward_weighted"]`` and
    ``info["reward_per_auv"]`` give the parts.

    ## Starting State
    Nodes uniform in [10, 190]² m on the seabed with rates from {4, 6, 9, 12}/s; AUVs at rest
    10 m above the seabed, ≥ 20 m apart, uniform random heading; a new sea realisation
    (phases, frequency jitter) per episode.

    ## Episode End
    ``terminated``: an AUV within ``limits.seabed_contact_m`` (0.5 m) of the seabed, or two AUVs
    within 5 m, at any sub-step (``info["terminated_by"]``); optionally leaving the area or
    broaching. ``truncated``: ``episode_s`` (1000 s) elapsed. ``info["episode"]`` then holds
    SSN, EC [W], DT [s], distance, collisions and overflows.

    ## Arguments
    ``gymnasium.make("auvlab/DataCollection-v0", sea="es", controller="s-surface", n_auvs=2,
    usbl=False, noise=True, weights={"energy": 0.1}, controller_gains={}, episode_s=None,
    task={}, render_mode=None)``; all options: :class:`auvlab.envs.config.EnvOptions`. Invalid
    options raise :class:`auvlab.errors.ConfigError` naming the field.

    ## Version History
    * v0: initial version.
    """

    task: ClassVar[str] = "data_collection"
