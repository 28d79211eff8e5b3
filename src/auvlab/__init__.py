"""auvlab: REMUS 100 AUV simulation in extreme seas, RL over S-surface control, LLM-enhanced tuning.

The package mirrors the paper's three modules ("Never too Prim to Swim", IROS 2025):

* :mod:`auvlab.sim` — simulation and environment awareness (vehicle, sea, terrain, sensors);
* :mod:`auvlab.control` and :mod:`auvlab.rl` — RL-based S-surface control and its baselines;
* :mod:`auvlab.tuning` — LLM-enhanced joint optimisation of reward weights and gains;

with :mod:`auvlab.tasks`/:mod:`auvlab.envs` (the two tasks) and :mod:`auvlab.experiments`
(Table II, Figs. 3-6) on top.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]

# Register the Gymnasium ids (auvlab/DataCollection-v0, auvlab/TargetTracking-v0); the entry
# points are lazy strings, so this imports no simulator code.
from auvlab import envs as _envs  # noqa: E402,F401
