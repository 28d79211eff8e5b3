"""``run_tune`` on the real task: tiny heuristic runs end to end, kill and resume, and (slow) the
issue's requirement at a budget where SSN means something."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from auvlab.control.s_surface import SSurfaceConfig
from auvlab.errors import AuvlabError, ConfigError
from auvlab.experiments import tune
from auvlab.experiments.tune import (
    UNDER_REGULATED,
    build_space,
    run_tune,
)
from auvlab.rl.config import TrainConfig
from auvlab.tuning.config import TuneConfig
from auvlab.tuning.transcript import read_jsonl

# Reduced task: one AUV, 60-s episodes, a few hundred TD3 steps per iteration.
TINY = TrainConfig(n_auvs=1, episode_s=60.0, profile="fast",
                   hyperparams={"learning_starts": 100, "updates_per_step": 0.25,
                                "buffer_size": 5000})
KEYS = {"iteration", "stage", "params", "metrics", "utility", "decision", "reasons", "stop",
        "tracking", "tracking_info", "trajectories", "checkpoint"}


def _tiny(out: Path, iterations: int = 4, **kw: Any) -> Any:
    cfg = TuneConfig(iterations=iterations, ideal_iterations=0, train_steps=300, patience=3)
    return run_tune("data-collection", "es", "heuristic", out, config=cfg, train_config=TINY,
                    initial=UNDER_REGULATED, eval_episodes=1, track_duration_s=120.0, **kw)


def test_space_comes_from_the_config_models() -> None:
    from auvlab.tasks.data_collection import RewardWeights

    space = build_space("data-collection", "s-surface")
    weights = {s.name for s in space.specs if s.kind == "reward_weight"}
    assert weights == {f"reward.{k}" for k, v in RewardWeights().model_dump().items()
                       if k != "scale" and v > 0}
    z1 = space["yaw.zeta1"]
    assert (z1.kind, z1.channel, z1.role, z1.default) == ("controller_gain", "yaw", "zeta1", 2.0)
    # default 2 -> [0.02, 200], tightened by SChannel's own bounds [0.01, 20]
    assert (z1.lower, z1.upper) == (0.02, 20.0)
    assert space["pitch.zeta2"].channel == "depth"
    pid = build_space("data-collection", "pid")
    assert {"yaw.kp", "yaw.kd", "depth.kp", "pitch.ki"} <= set(pid.names)
    assert "K_d" in build_space("data-collection", "pvs").names
    with pytest.raises(ConfigError, match="controller"):
        build_space("data-collection", "ideal")
    assert tune.gains_to_config("s-surface", {"yaw.zeta1": 3.0}) == SSurfaceConfig(
        yaw={"zeta1": 3.0, "zeta2": 1.0, "e_scale": 0.5, "e_dot_scale": 0.26})


def test_tiny_heuristic_run_raises_yaw_zeta1_and_stops(tmp_path: Path) -> None:
    res = _tiny(tmp_path)
    recs = read_jsonl(tmp_path / "iterations.jsonl")
    assert recs == json.loads(json.dumps(res.records)) and len(recs) >= 2
    for r in recs:
        assert KEYS <= set(r), KEYS - set(r)
        assert set(r["params"]) == {"lambda", "zeta"} and "reward.waypoint" in r["params"]["lambda"]
        assert {"ssn", "ec", "dt", "yaw.nrmse", "depth.nrmse"} <= set(r["metrics"])
        assert (tmp_path / r["tracking"]["yaw"]["plot"]).is_file()
        assert r["tracking_info"]["reference"] in {"policy", "fig4"}
        if r["tracking_info"]["reference"] == "fig4":  # a fallback says why
            assert r["tracking_info"]["why"]
    zeta1 = [r["params"]["zeta"]["yaw.zeta1"] for r in recs]
    assert zeta1[0] == 0.1 and zeta1[1] > zeta1[0] and max(zeta1) >= 1.0
    assert recs[0]["decision"]["text"].startswith("yaw.zeta1*=10")
    assert recs[1]["metrics"]["yaw.nrmse"] < recs[0]["metrics"]["yaw.nrmse"]
    # it stops by itself (the advisor's stop or the iteration limit), and says why
    assert recs[-1]["stop"] in {"advisor", "patience", "max_iterations"}
    assert json.loads((tmp_path / "summary.json").read_text())["done"]
    assert (tmp_path / "summary.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "transcript.jsonl").is_file()
    assert (tmp_path / "iter_000" / "eval" / "metrics.json").is_file()


class _Kill(AuvlabError):
    pass


def test_kill_then_resume_redoes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []
    real = tune.TrainStep.__call__

    def counting(self: Any, params: Any, budget: int, workdir: Path, state: Any) -> Any:
        calls.append(state.iteration)
        if state.iteration == 1 and kill:
            (workdir / "train").mkdir(parents=True, exist_ok=True)  # a half-done attempt
            raise _Kill("killed during iteration 1")
        return real(self, params, budget, workdir, state)

    monkeypatch.setattr(tune.TrainStep, "__call__", counting)
    kill = True
    with pytest.raises(_Kill):
        _tiny(tmp_path, iterations=2)
    before = read_jsonl(tmp_path / "iterations.jsonl")
    assert [r["iteration"] for r in before] == [0]
    kill = False
    calls.clear()
    res = _tiny(tmp_path, iterations=2, resume=True)
    assert calls == [1]  # iteration 0 was not redone
    assert res.records[0] == before[0] and len(res.records) == 2
    assert res.records[1]["params"]["zeta"]["yaw.zeta1"] == pytest.approx(1.0)
    calls.clear()
    _tiny(tmp_path, iterations=2, resume=True)  # a finished run does no work
    assert calls == []


@pytest.mark.slow
def test_heuristic_from_under_regulated_yaw_improves_and_stops(tmp_path: Path) -> None:
    """The issue's requirement on the real task (1.4-1.5 min on 2 cores on 2026-12-18; 19 min on
    2026-12-15, before the stacked TD3 engine and the compiled environment step).

    "It stops by itself" is checked against the issue's termination criteria (the selector's
    stop, the iteration maximum, or no improvement for ``patience`` iterations): whichever
    ended the run must be the one its numbers call for. Which one it is depends on the
    trained policies: on 2026-12-15 the advisor stopped at the fifth controlled iteration; on
    2026-12-18 (a new TD3 engine and, since 2026-12-17, a simulation rounded differently) SSN
    is still rising there (0 -> 0.5 -> 0.75), the heuristic still raises a reward weight, and
    the iteration maximum ends the run.
    """
    res = tune.small_real_run("heuristic", tmp_path)
    ctrl = [r for r in res.records if r["stage"] == "controlled"]
    zeta1 = [r["params"]["zeta"]["yaw.zeta1"] for r in ctrl]
    assert zeta1[0] == 0.1 and max(zeta1) > 0.1 and zeta1[1] > zeta1[0]
    nrmse = [r["metrics"]["yaw.nrmse"] for r in ctrl]
    assert min(nrmse[1:]) < nrmse[0]
    ssn = [r["metrics"]["ssn"] for r in ctrl]
    assert max(ssn[1:]) > ssn[0]
    last, stop = ctrl[-1], ctrl[-1]["stop"]
    assert [r["stop"] for r in ctrl[:-1]] == [None] * (len(ctrl) - 1)
    assert stop in {"advisor", "patience", "max_iterations"}
    u = [r["utility"] for r in ctrl]

    def patience_due(i: int) -> bool:  # none of the 3 utilities up to i beat the best before
        return i >= 3 and all(u[j] <= max(u[:j]) + ctrl[j]["min_improvement"]
                              for j in range(i - 2, i + 1))

    # an advisor stop comes first; otherwise patience ends the run as soon as it is due
    assert not any(patience_due(i) for i in range(len(ctrl) - 1))
    if stop == "advisor":
        assert last["decision"]["terminate"]
    else:  # the advisor still had changes to make
        assert not last["decision"]["terminate"] and last["decision"]["changes"]
        assert patience_due(len(ctrl) - 1) == (stop == "patience")
    if stop == "max_iterations":
        assert len(ctrl) == 5
