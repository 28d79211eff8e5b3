"""Environment throughput: RL steps per second of data collection, 2 AUVs, ES waves.

:func:`bench_env` measures the single Gymnasium environment and the native batched VectorEnv
(RL steps summed over the batch, at 64, 256 and 1024 environments: where the batch stops
paying), random actions, S-surface control, sensor noise on. The first steps (numba
compilation, cached on disk) are excluded. Records:
``{env, n_envs, n_auvs, sea, rl_steps_per_s}``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from auvlab.envs.data_collection import DataCollectionEnv
from auvlab.envs.vector import DataCollectionVectorEnv

__all__ = ["bench_env"]

_ENV = "auvlab/DataCollection-v0"


def _rate(step: Any, actions: np.ndarray, seconds: float, per_step: int) -> float:
    for a in actions[:3]:  # warm-up (compilation, caches)
        step(a)
    n, t0 = 0, time.perf_counter()
    while True:
        step(actions[n % len(actions)])
        n += 1
        dt = time.perf_counter() - t0
        if dt >= seconds and n >= 5:
            return n * per_step / dt


def bench_env(quick: bool = False, n_auvs: int = 2, sea: str = "es") -> list[dict[str, Any]]:
    """Throughput of the data-collection environment.

    Args:
        quick: short measurements (about 1 s each) and batches of 64 only.
        n_auvs: AUVs per environment.
        sea: sea preset.

    Returns:
        One record per configuration: ``env``, ``n_envs``, ``n_auvs``, ``sea``,
        ``rl_steps_per_s`` (summed over the batch).
    """
    seconds = 1.0 if quick else 3.0
    rng = np.random.default_rng(0)
    out: list[dict[str, Any]] = []
    env = DataCollectionEnv(sea=sea, n_auvs=n_auvs)
    env.reset(seed=0)
    acts = rng.uniform(-1.0, 1.0, (64, 3 * n_auvs))

    def single(a: np.ndarray) -> None:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()

    out.append({"env": _ENV, "n_envs": 1, "n_auvs": n_auvs, "sea": sea,
                "rl_steps_per_s": _rate(single, acts, seconds, 1)})
    for n in (64,) if quick else (64, 256, 1024):
        venv = DataCollectionVectorEnv(num_envs=n, sea=sea, n_auvs=n_auvs)
        venv.reset(seed=0)
        vacts = rng.uniform(-1.0, 1.0, (8, n, 3 * n_auvs))
        out.append({"env": _ENV + " (VectorEnv)", "n_envs": n, "n_auvs": n_auvs, "sea": sea,
                    "rl_steps_per_s": _rate(venv.step, vacts, seconds, n)})
    return out
