"""Schemas, context, features, memory, transcript and client parts of the tuning loop."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError
from tuning_fakes import config, problem, simulate_yaw, yaw_features

from auvlab.control.metrics import channel_features
from auvlab.errors import ConfigError
from auvlab.tuning.advisors import HeuristicAdvisor, OptunaAdvisor, make_advisor
from auvlab.tuning.client import NO_KEY, read_api_key
from auvlab.tuning.context import environment_abstract, summarise_series
from auvlab.tuning.memory import Memory, MemoryRecord
from auvlab.tuning.preferences import load_preferences, utility
from auvlab.tuning.schemas import MAX_REASON_CHARS, ParamSpec, Proposal, apply_proposal
from auvlab.tuning.templates import MODULES, render
from auvlab.tuning.transcript import REDACTED, Transcript, read_jsonl, redact


def _validate(data: dict, allowed: tuple[str, ...] | None = None) -> Proposal:
    space = problem().space
    return Proposal.model_validate(data, context={"space": space, "allowed": allowed})


def test_proposal_rejects_unknown_out_of_stage_bad_op_and_nonpositive() -> None:
    ok = _validate({"changes": [{"name": "yaw.zeta1", "op": "mul", "value": 10}]})
    assert ok.describe() == "yaw.zeta1*=10"
    with pytest.raises(ValidationError, match="unknown parameter 'x'.*valid names"):
        _validate({"changes": [{"name": "x", "op": "mul", "value": 2}]})
    with pytest.raises(ValidationError, match="may not change in this stage"):
        _validate({"changes": [{"name": "yaw.zeta1", "op": "mul", "value": 2}]},
                  allowed=("reward.waypoint",))
    with pytest.raises(ValidationError, match="op"):
        _validate({"changes": [{"name": "yaw.zeta1", "op": "exec", "value": 2}]})
    with pytest.raises(ValidationError, match="> 0"):
        _validate({"changes": [{"name": "yaw.zeta1", "op": "mul", "value": -1}]})
    with pytest.raises(ValidationError, match="twice"):
        _validate({"changes": [{"name": "yaw.zeta1", "op": "mul", "value": 2},
                               {"name": "yaw.zeta1", "op": "set", "value": 2}]})
    long = _validate({"reason": "a" * (MAX_REASON_CHARS + 50)})
    assert long.reason.endswith("[truncated]") and len(long.reason) < MAX_REASON_CHARS + 20


def test_apply_clamps_and_records() -> None:
    space = problem().space
    p = _validate({"changes": [{"name": "yaw.zeta1", "op": "mul", "value": 1e6},
                               {"name": "yaw.zeta2", "op": "set", "value": 1e-9}]})
    a = apply_proposal(space.defaults(), p, space)
    assert a.params["yaw.zeta1"] == 20.0 and a.params["yaw.zeta2"] == 0.1
    assert [(c.name, c.bound) for c in a.clamps] == [("yaw.zeta1", "upper"), ("yaw.zeta2", "lower")]
    with pytest.raises(ValidationError):
        ParamSpec(name="a", kind="reward_weight", default=5.0, lower=1.0, upper=2.0)


def test_erfsl_summary_and_environment_abstract() -> None:
    s = summarise_series("ssn", list(range(100)), True)
    assert len(s.avg) == 10 and s.avg[0] == pytest.approx(4.5) and s.avg[-1] == pytest.approx(94.5)
    assert s.render().startswith("[HGH] ssn | AVG: 4.5, 14.5")
    assert summarise_series("d", [3.0, 1.0], False).render() == "[LOW] d | AVG: 3, 1 | STD: 0, 0"
    env = environment_abstract({"sea": {"preset": "ES", "hs_m": 5.7}, "auvs": 2})
    assert env.splitlines() == ["- sea.preset: ES", "- sea.hs_m: 5.7", "- auvs: 2"]


def test_features_on_the_simulated_plant() -> None:
    t, ref, y, u = simulate_yaw(2.0, 1.0)
    f = yaw_features(t, ref, y, u)
    slow = yaw_features(*simulate_yaw(0.1, 1.0))
    assert slow["rise_reached"] == 0.0 and f["rise_reached"] == 1.0 and f["rise_time"] < 9.0
    assert slow["lag"] > f["lag"] and slow["nrmse"] > f["nrmse"]
    # the slow loop never settles within a 20-s hold (counts the full hold); the fast one does
    assert slow["settling_time"] == pytest.approx(20.0) and f["settling_time"] < 20.0
    assert 0 <= f["saturation"] <= 1
    # A pure delayed copy has the delay as lag and no overshoot.
    tt = np.arange(400) * 0.1
    r = np.where(tt > 10, 1.0, 0.0)
    g = channel_features(tt, r, np.roll(r, 20), min_hold=5.0)
    assert g["lag"] == pytest.approx(2.0) and g["overshoot"] == 0.0


def test_memory_keeps_latest_plus_best() -> None:
    m = Memory(size=2)
    for i, u in enumerate([0.9, 0.1, 0.2, 0.3]):
        m.add(MemoryRecord(i, {"a": i}, {"m": u}, u))
    assert [r.iteration for r in m.records()] == [0, 2, 3]
    assert m.best().iteration == 0


def test_redaction_and_transcript(tmp_path: Path) -> None:
    obj = {"a": "key sk-abcdefghijklmnop here", "b": ["Bearer abcdefghijk123"],
           "c": 'api_key="zzzzzzzzzzzz"', "d": "my-secret-value", "n": 3,
           "img": "data:image/png;base64,iVBORw0KGgo="}
    out = redact(obj, ["my-secret-value"])
    assert REDACTED in out["a"] and "sk-abc" not in out["a"]
    assert out["b"] == [REDACTED] and out["c"] == f'api_key="{REDACTED}"'
    assert out["d"] == REDACTED and out["n"] == 3 and out["img"].startswith("<image/png sha256=")
    tr = Transcript(tmp_path / "t.jsonl", secrets=["hunter2hunter2"])
    tr.write("request", text="pw hunter2hunter2")
    with (tmp_path / "t.jsonl").open("a") as f:
        f.write('{"event": "resp')  # a kill mid-line
    assert read_jsonl(tmp_path / "t.jsonl") == [{"event": "request", "text": f"pw {REDACTED}"}]


def test_api_key_only_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("AUVLAB_TEST_KEY", raising=False)
    with pytest.raises(ConfigError, match="AUVLAB_TEST_KEY"):
        read_api_key(config())
    assert read_api_key(config(base_url="http://127.0.0.1:1/v1")) == NO_KEY
    monkeypatch.setenv("AUVLAB_TEST_KEY", "sk-x")
    assert read_api_key(config()) == "sk-x"
    with pytest.raises(ValidationError):
        config(api_key="sk-x")  # the key is never a config value


def test_default_preferences_templates_and_factory(tmp_path: Path) -> None:
    prefs = load_preferences()
    assert prefs.task == "data-collection" and prefs.tracking["yaw"].nrmse == 0.05
    assert utility(prefs, {"ssn": 9.0, "dt": 10.0, "ec": 200.0}) == 1.0
    assert 0 < utility(prefs, {"ssn": 4.5, "dt": 100.0, "ec": 200.0}) < 1
    bad = tmp_path / "p.toml"
    bad.write_text('task = "x"\n[[requirements]]\nmetric = "ssn"\ngoal = "up"\ntarget = 1\n')
    with pytest.raises(ConfigError, match="requirements.0.goal"):
        load_preferences(bad)
    keys = {"iteration", "stage", "environment", "task", "requirements", "preferences",
            "domain", "weights", "gains", "allowed", "training_log", "metrics", "utility",
            "tracking", "memory", "log_analysis", "tracking_analysis", "selection"}
    for m in MODULES:
        assert "$" not in render(m, {k: "v" for k in keys})
    assert "MODULE: parser" in render("system", {"module": "parser"})
    tr = Transcript(tmp_path / "t.jsonl")
    assert isinstance(make_advisor(config(advisor="heuristic"), tr), HeuristicAdvisor)
    assert isinstance(make_advisor(config(advisor="optuna"), tr), OptunaAdvisor)
    assert json.loads(config().model_dump_json())["temperature"] == 0.5
