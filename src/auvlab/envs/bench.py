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

__all__ = ["bench_env", "flow_error"]

_ENV = "auvlab/DataCollection-v0"
_FLOW_EVERY = 4  # the approximate record's flow_every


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


def flow_error(flow_every: int, n_envs: int = 8, steps: int = 30, sea: str = "es",
               seed: int = 0, n_auvs: int = 2, **options: Any) -> dict[str, float]:
    """The error of the flow the vehicles used, against the flow where and when they were.

    Steps a data-collection core (random actions, no resets) with ``flow_every`` and compares
    the NED water velocity of each vehicle sub-step (``log_vw``) with the wave field evaluated
    exactly at that sub-step's start pose and time.

    Args:
        flow_every: the option under test (1 gives exactly 0).
        n_envs, steps: environments and RL steps measured.
        sea: sea preset; seed: the environments' and the actions' seed.
        n_auvs: AUVs per environment.
        **options: further environment options (e.g. ``task={"control_step_s": 0.2}``).

    Returns:
        ``rms`` and ``max`` of the error's norm, and ``flow_rms`` of the flow's norm [m/s].
    """
    from auvlab.sim.sea.kernels import water_velocity_batch

    venv = DataCollectionVectorEnv(num_envs=n_envs, sea=sea, n_auvs=n_auvs,
                                   flow_every=flow_every, **options)
    venv.reset(seed=seed)
    core, rng = venv.core, np.random.default_rng(seed)
    N, K, dt = core.n_auvs, core.n_sub, core.dt
    err, flow = [], []
    for _ in range(steps):
        start, t0 = core.eta.copy(), core.time_s.copy()
        core.step(rng.uniform(-1.0, 1.0, (n_envs, N, 3)))
        at = np.concatenate([start[:, None, :3], core.log_eta[:, :-1, :3]], axis=1)
        for e in range(n_envs):
            rows = slice(e * N, (e + 1) * N)
            for k in range(K):
                exact = water_velocity_batch(core.seas[e], np.ascontiguousarray(at[rows, k]),
                                             t0[e] + k * dt)
                err.append(np.linalg.norm(core.log_vw[rows, k] - exact, axis=-1))
                flow.append(np.linalg.norm(exact, axis=-1))
    d, f = np.concatenate(err), np.concatenate(flow)
    return {"rms": float(np.sqrt(np.mean(d * d))), "max": float(d.max()),
            "flow_rms": float(np.sqrt(np.mean(f * f)))}


def bench_env(quick: bool = False, n_auvs: int = 2, sea: str = "es") -> list[dict[str, Any]]:
    """Throughput of the data-collection environment.

    Args:
        quick: short measurements (about 1 s each) and batches of 64 only.
        n_auvs: AUVs per environment.
        sea: sea preset.

    Returns:
        One record per configuration: ``env``, ``n_envs``, ``n_auvs``, ``sea``, ``flow_every``,
        ``rl_steps_per_s`` (summed over the batch), ``x_exact`` (the rate over the exact
        flow's, in alternating turns), ``flow_error_rms_mps`` and ``flow_error_max_mps``
        (:func:`flow_error`); the last three None where the flow is exact.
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

    def rec(env_id: str, n: int, rate: float, every: int = 1,
            x_exact: float | None = None) -> dict[str, Any]:
        r = {"env": env_id, "n_envs": n, "n_auvs": n_auvs, "sea": sea, "flow_every": every,
             "rl_steps_per_s": rate, "x_exact": x_exact, "flow_error_rms_mps": None,
             "flow_error_max_mps": None}
        if every > 1:  # the error is the sea's and the paths', measured on a smaller batch
            e = flow_error(every, n_envs=4 if quick else 16, steps=10 if quick else 30, sea=sea,
                           n_auvs=n_auvs)
            r["flow_error_rms_mps"], r["flow_error_max_mps"] = e["rms"], e["max"]
        return r

    def vector(n: int, every: int = 1) -> DataCollectionVectorEnv:
        venv = DataCollectionVectorEnv(num_envs=n, sea=sea, n_auvs=n_auvs, flow_every=every)
        venv.reset(seed=0)
        return venv

    out.append(rec(_ENV, 1, _rate(single, acts, seconds, 1)))
    for n in (64,) if quick else (64, 256, 1024):
        vacts = rng.uniform(-1.0, 1.0, (8, n, 3 * n_auvs))
        out.append(rec(_ENV + " (VectorEnv)", n, _rate(vector(n).step, vacts, seconds, n)))
    # the approximate flow against the exact, in alternating turns (this machine drifts)
    n = 64 if quick else 256
    pair = {every: vector(n, every) for every in (1, _FLOW_EVERY)}
    vacts = rng.uniform(-1.0, 1.0, (8, n, 3 * n_auvs))
    rates: dict[int, list[float]] = {every: [] for every in pair}
    for _ in range(3 if quick else 12):
        for every, venv in pair.items():
            rates[every].append(_rate(venv.step, vacts, seconds / 6, n))
    ratio = np.median(np.divide(rates[_FLOW_EVERY], rates[1]))
    out.append(rec(_ENV + " (VectorEnv)", n, float(np.median(rates[_FLOW_EVERY])), _FLOW_EVERY,
                   float(ratio)))
    return out
