"""``bench_train`` pieces return the documented records (tiny windows)."""

from __future__ import annotations

from auvlab.rl.bench import bench_collect, bench_updates


def test_bench_records() -> None:
    u = bench_updates(seconds=0.2, n_agents=2)
    assert u["case"] == "td3_updates" and u["threads"] == 1 and u["updates_per_s"] > 0
    c = bench_collect(2, seconds=0.2)
    assert c["case"] == "collect" and c["samples_per_s"] > 0
