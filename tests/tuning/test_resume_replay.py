"""Kill during iteration k and resume; replay a recorded LLM run exactly from its transcript."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from tuning_fakes import (
    Crash,
    FakeLLM,
    FakeTrack,
    FakeTrain,
    config,
    fake_evaluate,
    good_replies,
    problem,
)

from auvlab.tuning.advisors import HeuristicAdvisor, OpenAIAdvisor
from auvlab.tuning.client import ChatClient
from auvlab.tuning.errors import ReplayMissError, RunFolderError
from auvlab.tuning.loop import run_tuning
from auvlab.tuning.transcript import ReplayCache, Transcript, read_jsonl

CFG = dict(ideal_iterations=4, iterations=6, patience=2)


def _strip(recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "checkpoint"} for r in recs]


@pytest.mark.parametrize("k", [0, 2, 4])
def test_kill_during_iteration_k_then_resume(tmp_path: Path, k: int) -> None:
    ref = run_tuning(config(**CFG), problem(), FakeTrain(), fake_evaluate, FakeTrack(),
                     HeuristicAdvisor(), tmp_path / "ref")
    out = tmp_path / "run"
    crashing = FakeTrain(crash_at=k)
    with pytest.raises(Crash):
        run_tuning(config(**CFG), problem(), crashing, fake_evaluate, FakeTrack(),
                   HeuristicAdvisor(), out)
    assert len(read_jsonl(out / "iterations.jsonl")) == k  # iterations < k are all kept
    assert not (out / "summary.json").exists()
    # A kill can also leave a half-written temp file and a truncated transcript line.
    (out / ".iterations.jsonl.tmp").write_text('{"iteration": 9')
    with (out / "transcript.jsonl").open("a") as f:
        f.write('{"event": "requ')
    resumed = FakeTrain()
    res = run_tuning(config(**CFG), problem(), resumed, fake_evaluate, FakeTrack(),
                     HeuristicAdvisor(), out, resume=True)
    assert resumed.calls == list(range(k, len(ref.records)))  # nothing before k is redone
    assert _strip(res.records) == _strip(ref.records)  # and nothing is lost
    assert res.params == ref.params and res.stop_reason == ref.stop_reason
    # Resuming a finished run does no work.
    again = FakeTrain()
    run_tuning(config(**CFG), problem(), again, fake_evaluate, FakeTrack(), HeuristicAdvisor(),
               out, resume=True)
    assert again.calls == []


def test_resume_refuses_another_space(tmp_path: Path) -> None:
    with pytest.raises(Crash):
        run_tuning(config(**CFG), problem(), FakeTrain(crash_at=1), fake_evaluate, FakeTrack(),
                   HeuristicAdvisor(), tmp_path)
    other = problem()
    other = type(other)(space=type(other.space)(specs=other.space.specs[:3]),
                        preferences=other.preferences)
    with pytest.raises(RunFolderError, match="space differs"):
        run_tuning(config(**CFG), other, FakeTrain(), fake_evaluate, FakeTrack(),
                   HeuristicAdvisor(), tmp_path, resume=True)


def _scripted(module: str, body: dict[str, Any], n: int) -> tuple[int, Any, float]:
    steps = [{"changes": [{"name": "yaw.zeta1", "op": "mul", "value": 10}],
              "bottleneck": "controller", "terminate": False, "reason": "sluggish"},
             {"changes": [{"name": "yaw.zeta1", "op": "mul", "value": 2},
                          {"name": "reward.waypoint", "op": "mul", "value": 2}],
              "bottleneck": "both", "terminate": False, "reason": "near"},
             {"changes": [], "bottleneck": "none", "terminate": True, "reason": "met"}]
    if module == "parser":
        return 200, json.dumps(steps[min(n, 2)]), 0.0
    return good_replies(module, body, n)


def _llm_run(out: Path, cfg_kw: dict[str, Any], replay: ReplayCache | None = None):
    cfg = config(**cfg_kw)
    tr = Transcript(out / "transcript.jsonl")
    client = ChatClient(cfg, tr, replay=replay, sleep=lambda s: None)
    return run_tuning(cfg, problem(), FakeTrain(), fake_evaluate, FakeTrack(plots=True),
                      OpenAIAdvisor(cfg, client), out)


def test_replay_reproduces_decisions_without_network(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AUVLAB_TEST_KEY", "sk-test-replay0123456789")
    with FakeLLM(_scripted) as srv:
        rec = _llm_run(tmp_path / "rec", {"base_url": srv.base_url, "iterations": 4})
        n_live = len(srv.requests)
    assert [r["decision"]["text"] for r in rec.records] == [
        "yaw.zeta1*=10", "yaw.zeta1*=2, reward.waypoint*=2", "no change"]
    cache = ReplayCache.from_transcript(tmp_path / "rec" / "transcript.jsonl")
    assert len(cache) == n_live
    # The server is gone: replay-only must answer everything from the transcript.
    rep = _llm_run(tmp_path / "rep", {"base_url": "http://127.0.0.1:9/v1", "iterations": 4,
                                      "replay_only": True, "replay": "x"}, replay=cache)
    assert [r["decision"] for r in rep.records] == [r["decision"] for r in rec.records]
    assert [r["params"] for r in rep.records] == [r["params"] for r in rec.records]
    assert [r["reasons"] for r in rep.records] == [r["reasons"] for r in rec.records]
    events = read_jsonl(tmp_path / "rep" / "transcript.jsonl")
    assert all(e.get("replayed") for e in events if e["event"] == "response")


def test_replay_only_miss_is_an_error_not_a_network_call(tmp_path: Path) -> None:
    cfg = config(base_url="http://127.0.0.1:9/v1", replay_only=True, replay="x")
    client = ChatClient(cfg, Transcript(tmp_path / "t.jsonl"), replay=ReplayCache())
    with pytest.raises(ReplayMissError):
        client.chat("parser", "m", "sys", "user")
