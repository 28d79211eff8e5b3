"""`auvlab bench env`'s records: the fields issue 5 names, one per configuration."""

from __future__ import annotations

import json
import math

from auvlab.envs.bench import bench_env


def test_bench_env_records() -> None:
    """The quick run measures the single env and a 64-env VectorEnv (data collection, 2 AUVs,
    ES), exact and with the flow every 4 sub-steps; each record carries the named fields and a
    finite positive rate, only the approximate one a flow error, and all are JSON."""
    recs = bench_env(quick=True)
    assert [(r["n_envs"], r["flow_every"]) for r in recs] == [(1, 1), (64, 1), (64, 4)]
    for r in recs:
        assert set(r) == {"env", "n_envs", "n_auvs", "sea", "flow_every", "rl_steps_per_s",
                          "x_exact", "flow_error_rms_mps", "flow_error_max_mps"}
        assert r["env"].startswith("auvlab/DataCollection-v0")
        assert (r["n_auvs"], r["sea"]) == (2, "es")
        assert math.isfinite(r["rl_steps_per_s"]) and r["rl_steps_per_s"] > 0.0
        exact = r["flow_every"] == 1
        assert (r["flow_error_rms_mps"] is None) == exact == (r["x_exact"] is None)
        if not exact:
            assert 0.0 < r["flow_error_rms_mps"] <= r["flow_error_max_mps"] < 1e-2
            assert math.isfinite(r["x_exact"]) and r["x_exact"] > 0.0
    assert json.loads(json.dumps(recs)) == recs
