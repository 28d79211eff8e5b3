"""Gymnasium and PettingZoo adapters of the tasks, registered on import.

Ids (entry points are lazy ``"module:Class"`` strings, so importing this package loads only
Gymnasium's registry, not the simulation):

* ``auvlab/DataCollection-v0`` → :class:`~auvlab.envs.data_collection.DataCollectionEnv`,
  vector entry point :class:`~auvlab.envs.vector.DataCollectionVectorEnv`;
* ``auvlab/TargetTracking-v0`` → :class:`~auvlab.envs.target_tracking.TargetTrackingEnv`,
  vector entry point :class:`~auvlab.envs.vector.TargetTrackingVectorEnv`.

Both have ``max_episode_steps=1000`` (the 1000-s episode at 1 s per step); the environments
truncate at ``episode_s`` themselves too. PettingZoo: :mod:`auvlab.envs.parallel`.
"""

from __future__ import annotations

import gymnasium

__all__ = ["ENV_IDS", "register_envs"]

ENV_IDS = ("auvlab/DataCollection-v0", "auvlab/TargetTracking-v0")

_SPECS = {
    "auvlab/DataCollection-v0": ("auvlab.envs.data_collection:DataCollectionEnv",
                                 "auvlab.envs.vector:DataCollectionVectorEnv"),
    "auvlab/TargetTracking-v0": ("auvlab.envs.target_tracking:TargetTrackingEnv",
                                 "auvlab.envs.vector:TargetTrackingVectorEnv"),
}


def register_envs() -> None:
    """Register the auvlab ids with Gymnasium (idempotent)."""
    for env_id, (entry, vector_entry) in _SPECS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(id=env_id, entry_point=entry, vector_entry_point=vector_entry,
                           max_episode_steps=1000)


register_envs()
