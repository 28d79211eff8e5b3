"""TD3 training and evaluation over the low-level controllers (paper Sec. III-B).

Modules (import them directly; this package imports nothing heavy):

* :mod:`.config`: :class:`~auvlab.rl.config.TrainConfig` (TOML) and the TD3 profiles of
  ``data/hyperparams/td3.yml``;
* :mod:`.batch`: the VectorEnv seen as (envs, agents) arrays;
* :mod:`.buffers`: SB3's replay buffer with seeded sampling;
* :mod:`.agents`: independent (one TD3 per AUV) or shared SB3 TD3 learners, policy archives;
* :mod:`.train`: :func:`~auvlab.rl.train.train` and :func:`~auvlab.rl.train.resume`;
* :mod:`.evaluate`: :func:`~auvlab.rl.evaluate.evaluate` (metrics.json / metrics.md);
* :mod:`.zoo`: shipped policies by name and :func:`~auvlab.rl.zoo.train_shipped`;
* :mod:`.bench`: :func:`~auvlab.rl.bench.bench_train`.
"""

__all__ = ["agents", "batch", "bench", "buffers", "config", "evaluate", "train", "zoo"]
