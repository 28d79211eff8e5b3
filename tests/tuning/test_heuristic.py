"""The heuristic expert on a simulated yaw loop reproduces Fig. 3's steps and stops by itself."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tuning_fakes import FakeTrack, FakeTrain, config, fake_evaluate, problem

from auvlab.tuning.advisors import HeuristicAdvisor, OptunaAdvisor
from auvlab.tuning.errors import RunFolderError
from auvlab.tuning.figures import summary_figure
from auvlab.tuning.loop import run_tuning


def test_fig3_steps_from_under_regulated_yaw(tmp_path: Path) -> None:
    train = FakeTrain()
    res = run_tuning(config(ideal_iterations=4, iterations=6, patience=2), problem(), train,
                     fake_evaluate, FakeTrack(), HeuristicAdvisor(), tmp_path)
    recs = res.records
    ideal = [r for r in recs if r["stage"] == "ideal"]
    ctrl = [r for r in recs if r["stage"] == "controlled"]
    # Preliminary reward-only stage: only λ changes, then it stops once requirements are met.
    assert [r["params"]["lambda"]["reward.safety"] for r in ideal] == [1.0, 2.0, 4.0]
    assert all(r["params"]["zeta"] == {"yaw.zeta1": 0.1, "yaw.zeta2": 1.0} for r in ideal)
    assert ideal[-1]["stop"] == "advisor" and ideal[-1]["tracking"] is None
    # Controlled stage: (0.1, 1) -> ζ1×10 -> ζ1×2 -> ζ2×2 with waypoint weight ×2 -> stop.
    zetas = [tuple(r["params"]["zeta"].values()) for r in ctrl]
    assert zetas == [(0.1, 1.0), (1.0, 1.0), (2.0, 1.0), (2.0, 2.0)]
    assert [r["decision"]["text"] for r in ctrl] == [
        "yaw.zeta1*=10", "yaw.zeta1*=2", "yaw.zeta2*=2, reward.waypoint*=2", "no change"]
    assert [r["decision"]["bottleneck"] for r in ctrl] == ["controller", "controller", "both",
                                                           "none"]
    assert ctrl[-1]["stop"] == "advisor" and res.stop_reason == "advisor"
    assert ctrl[-1]["params"]["lambda"]["reward.waypoint"] == 2.0
    # Tracking metrics and SSN improve over the iterations; Υ rises to 1.
    ssn = [r["metrics"]["ssn"] for r in ctrl]
    rise = [r["metrics"]["yaw.rise_time"] for r in ctrl]
    lag = [r["metrics"]["yaw.lag"] for r in ctrl]
    u = [r["utility"] for r in ctrl]
    assert ssn == sorted(ssn) and ssn[-1] > 3 * ssn[0]
    # at ζ1 = 0.1 no step reaches 90 % (rise time undefined), then it falls
    assert ctrl[0]["metrics"]["yaw.rise_reached"] == 0.0 and rise[0] is None
    assert rise[2] < rise[1] and ctrl[1]["metrics"]["yaw.rise_reached"] == 1.0
    assert lag[2] < lag[1] < lag[0]
    assert ctrl[-1]["metrics"]["yaw.settling_time"] < ctrl[0]["metrics"]["yaw.settling_time"]
    assert u == sorted(u) and u[-1] == pytest.approx(1.0)
    assert res.params == {"reward.waypoint": 2.0, "reward.safety": 4.0, "yaw.zeta1": 2.0,
                          "yaw.zeta2": 2.0}
    # Every iteration trained once; the record says the advisor is not an LLM.
    assert train.calls == list(range(len(recs)))
    assert all(r["advisor"] == "heuristic" and r["is_llm"] is False for r in recs)
    assert "sluggish" in recs[3]["reasons"]["proposal"] and "far" in recs[3]["reasons"]["proposal"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["done"] and summary["params"]["zeta"]["yaw.zeta1"] == 2.0
    png = summary_figure(tmp_path)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_patience_stops_when_nothing_improves(tmp_path: Path) -> None:
    prob = problem(rise_time=1.0)  # unreachable spec: ζ1 keeps rising until the loop gives up
    res = run_tuning(config(iterations=10, patience=2), prob, FakeTrain(), fake_evaluate,
                     FakeTrack(), HeuristicAdvisor(), tmp_path)
    assert res.records[-1]["stop"] in {"patience", "advisor"}
    assert len(res.records) < 10


def test_clamped_gain_at_bound_is_recorded(tmp_path: Path) -> None:
    # only the unreachable rise-time spec: ζ1 rises to its bound
    prob = problem(rise_time=1.0, overshoot=None, settling_time=None, oscillation_index=None)
    res = run_tuning(config(iterations=6, patience=6), prob, FakeTrain(), fake_evaluate,
                     FakeTrack(), HeuristicAdvisor(), tmp_path)
    clamps = [c for r in res.records for c in r["clamps"]]
    assert clamps and clamps[0]["name"] == "yaw.zeta1" and clamps[0]["applied"] == 20.0
    assert max(r["params"]["zeta"]["yaw.zeta1"] for r in res.records) <= 20.0


def test_existing_records_need_resume(tmp_path: Path) -> None:
    args = (problem(), FakeTrain(), fake_evaluate, FakeTrack(), HeuristicAdvisor(), tmp_path)
    run_tuning(config(iterations=1), *args)
    with pytest.raises(RunFolderError, match="resume"):
        run_tuning(config(iterations=1), *args)


def test_optuna_same_space_and_budget_deterministic(tmp_path: Path) -> None:
    runs = []
    for k in range(2):
        res = run_tuning(config(iterations=4, patience=10), problem(), FakeTrain(),
                         fake_evaluate, FakeTrack(), OptunaAdvisor(seed=3), tmp_path / str(k))
        runs.append([r["params"] for r in res.records])
        prob = problem()
        for r in res.records:
            for name, v in {**r["params"]["lambda"], **r["params"]["zeta"]}.items():
                assert prob.space[name].lower <= v <= prob.space[name].upper
        assert len(res.records) == 4 and all(r["is_llm"] is False for r in res.records)
    assert runs[0] == runs[1]


def test_oscillation_lowers_zeta1_and_raises_zeta2(tmp_path: Path) -> None:
    prob = problem()
    start = {**prob.space.defaults(), "yaw.zeta1": 20.0, "yaw.zeta2": 0.2}
    prob = type(prob)(space=prob.space, preferences=prob.preferences, initial=start)
    res = run_tuning(config(iterations=2, patience=5), prob, FakeTrain(), fake_evaluate,
                     FakeTrack(), HeuristicAdvisor(), tmp_path)
    first = res.records[0]
    assert first["metrics"]["yaw.oscillation_index"] > 4.0
    # (danger time also lags its requirement, so its weight rises in the same step: "both")
    assert first["decision"]["text"] == "yaw.zeta1*=0.5, yaw.zeta2*=2, reward.safety*=2"
    assert first["decision"]["bottleneck"] == "both"
    assert res.records[1]["params"]["zeta"] == {"yaw.zeta1": 10.0, "yaw.zeta2": 0.4}
    assert (res.records[1]["metrics"]["yaw.oscillation_index"]
            < first["metrics"]["yaw.oscillation_index"])
