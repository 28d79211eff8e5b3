"""`auvlab bench env`'s records: the fields issue 5 names, one per configuration."""

from __future__ import annotations

import json
import math

from auvlab.envs.bench import bench_env


def test_bench_env_records() -> None:
    """The quick run measures the single env and a 64-env VectorEnv (data collection, 2 AUVs,
    ES); each record carries the named fields and a finite positive rate, and is JSON."""
    recs = bench_env(quick=True)
    assert [r["n_envs"] for r in recs] == [1, 64]
    for r in recs:
        assert set(r) == {"env", "n_envs", "n_auvs", "sea", "rl_steps_per_s"}
        assert r["env"].startswith("auvlab/DataCollection-v0")
        assert (r["n_auvs"], r["sea"]) == (2, "es")
        assert math.isfinite(r["rl_steps_per_s"]) and r["rl_steps_per_s"] > 0.0
    assert json.loads(json.dumps(recs)) == recs
