"""Smoke test of the simulation benchmark (fields and positive numbers; no timing asserts)."""

from __future__ import annotations

import math

from auvlab.bench import SIM_CASES, bench_sim


def test_bench_sim_quick_records() -> None:
    records = bench_sim(quick=True)
    assert {"pvs_compat_call", "dynamics", "top_speed"} <= set(SIM_CASES)
    for r in records:
        assert isinstance(r["case"], str)
        assert isinstance(r["batch"], int) and r["batch"] >= 1
        assert isinstance(r["waves"], bool)
        assert r["backend"] in ("numba", "numpy")
        assert isinstance(r["vehicle_substeps_per_s"], float)
        assert r["vehicle_substeps_per_s"] > 0 and math.isfinite(r["vehicle_substeps_per_s"])
        assert r["x_pvs_compat"] > 0
    cases = {(r["case"], r["backend"], r["batch"]) for r in records}
    for backend in ("numba", "numpy"):
        assert ("dynamics", backend, 1) in cases and ("dynamics", backend, 1024) in cases
    for batch in (1, 1024):  # the full vehicle sub-step with waves, and with the controller
        assert ("vehicle_in_sea", "numba", batch) in cases
        assert ("closed_loop_s-surface", "numba", batch) in cases
    top = next(r for r in records if r["case"] == "top_speed_1525rpm")
    assert 2.3 <= top["top_speed_m_s"] <= 2.6
    # the controller-cost case: every law, the lanes, the sub-step's libm calls, against the
    # vehicle sub-step of the same run
    cost = {r["case"]: r for r in records if r.get("cost_vs_dynamics") is not None}
    assert {"dynamics_serial", "controller_law_s-surface", "controller_law_pid",
            "controller_law_pvs", "controller_lanes_s-surface", "libm_substep"} <= set(cost)
    assert cost["dynamics_serial"]["cost_vs_dynamics"] == 1.0
    assert all(r["cost_vs_dynamics"] > 0 and r["threads"] == 1 for r in cost.values())
