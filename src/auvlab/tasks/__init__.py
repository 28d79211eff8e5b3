"""The two tasks as pure, batched functions: 3D data collection and 3D target tracking.

* :mod:`auvlab.tasks.data_collection` — sensor nodes, service, hovering, rewards, SSN/EC/DT;
* :mod:`auvlab.tasks.target_tracking` — moving target, obstacles, connectivity, rewards, metrics;
* :mod:`auvlab.tasks.observation` — paper Eq. (5) in the body frame, normalised;
* :mod:`auvlab.tasks.rewards` — shared reward terms and the weighted sum of paper Eq. (7);
* :mod:`auvlab.tasks.metrics` — shared episode accumulators (EC, DT, distance, collisions);
* :mod:`auvlab.tasks.acoustics` and :mod:`auvlab.tasks.energy` — link rate and power models.

The Gymnasium/PettingZoo adapters in :mod:`auvlab.envs` call these once per RL step.
"""

__all__: list[str] = []
