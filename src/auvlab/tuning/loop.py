"""The iterative joint optimisation loop (paper Sec. III-C), generic over train/evaluate/track.

Per iteration: ``train`` → ``evaluate`` → ``track`` (controlled stage only) → build the context →
``advisor.propose`` → validate and clamp → apply. The run folder holds:

- ``run.json``: config, parameter space, preferences, stages, advisor (checked on resume);
- ``iterations.jsonl``: one object per finished iteration (``iteration``, ``stage``, ``params``
  as ``{"lambda": {...}, "zeta": {...}}``, ``metrics``, ``utility``, ``decision``, ``reasons``,
  ``clamps``, ``errors``, ``next_params``, ``stop``), rewritten atomically (temp file + rename)
  after each iteration, so a kill at any point loses at most the iteration in progress;
- ``transcript.jsonl``: every prompt and response (keys redacted), plus one ``advice`` event per
  iteration for every advisor;
- ``iter_NNN/``: the work folder handed to the callables (plots, checkpoints);
- ``summary.json`` when the run ends.

Stages: a preliminary reward-only stage in the Ideal setting (no control characteristics, no
tracking), then controller-constrained iterations where λ and ζ may change. A stage ends on the
advisor's stop, its iteration maximum, or ``patience`` iterations without Υ improving by
``min_improvement``. Changes that come with a stop are recorded but not applied; the next stage
(and the final result) start from the stage's best evaluated parameters.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from auvlab.tuning.advisors import Advisor, keep_last
from auvlab.tuning.config import TuneConfig
from auvlab.tuning.context import Context, environment_abstract, summarise_log
from auvlab.tuning.errors import RunFolderError
from auvlab.tuning.memory import Memory, MemoryRecord
from auvlab.tuning.preferences import Preferences, requirement_status, utility
from auvlab.tuning.protocols import (
    Evaluate,
    Evaluation,
    IterationState,
    Track,
    TrackingResult,
    Train,
)
from auvlab.tuning.schemas import ParamKind, ParamSpace, Proposal, apply_proposal
from auvlab.tuning.transcript import Transcript, read_jsonl

__all__ = ["Stage", "TuningProblem", "TuningResult", "default_stages", "run_tuning",
           "atomic_write"]

MAX_TRAJ_POINTS = 400


@dataclass(frozen=True, slots=True)
class Stage:
    """One stage of the run.

    Attributes:
        name: ``"ideal"`` or ``"controlled"``.
        ideal: the Ideal setting (policy moves the vehicle directly; no tracking).
        kinds: parameter kinds the advisor may change.
        iterations: maximum iterations of the stage.
    """

    name: str
    ideal: bool
    kinds: tuple[ParamKind, ...]
    iterations: int


def default_stages(config: TuneConfig) -> list[Stage]:
    """Ideal reward-only stage (if ``ideal_iterations`` > 0), then the controlled stage."""
    out = []
    if config.ideal_iterations > 0:
        out.append(Stage("ideal", True, ("reward_weight",), config.ideal_iterations))
    out.append(Stage("controlled", False, ("reward_weight", "controller_gain"), config.iterations))
    return out


@dataclass(frozen=True, slots=True)
class TuningProblem:
    """What is tuned and for what.

    Attributes:
        space: the declared parameters (λ and ζ) with bounds.
        preferences: requirements (define Υ), preferences, tracking specs, term meanings.
        env_facts: config facts for the environment abstract (sea state, currents, terrain,
            vehicle limits), nested dicts allowed.
        initial: starting values (default: the space's defaults).
    """

    space: ParamSpace
    preferences: Preferences
    env_facts: Mapping[str, Any] = field(default_factory=dict)
    initial: Mapping[str, float] | None = None


@dataclass(frozen=True, slots=True)
class TuningResult:
    """The outcome of a run.

    Attributes:
        out_dir: the run folder.
        records: every iteration record, in order.
        params: the final parameters (the last stage's best evaluated ones).
        best_iteration: iteration that gave them.
        stop_reason: why the run ended.
    """

    out_dir: Path
    records: list[dict[str, Any]]
    params: dict[str, float]
    best_iteration: int | None
    stop_reason: str


@dataclass(slots=True)
class _State:
    """The loop's state; rebuilt on resume by folding the records through :meth:`fold`."""

    stages: Sequence[Stage]
    params: dict[str, float]
    memory_size: int
    stage_idx: int = 0
    in_stage: int = 0
    best_u: float = -math.inf
    best_params: dict[str, float] | None = None
    best_iteration: int | None = None
    since_best: int = 0
    failures: int = 0
    checkpoint: str | None = None
    stop_reason: str = ""
    records: list[dict[str, Any]] = field(default_factory=list)
    memory: Memory = field(default_factory=Memory)
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)

    @property
    def done(self) -> bool:
        return self.stage_idx >= len(self.stages)

    @property
    def stage(self) -> Stage:
        return self.stages[self.stage_idx]

    def fold(self, rec: dict[str, Any]) -> None:
        """Advance the state past one finished iteration record."""
        self.records.append(rec)
        flat = {k: float(v) for grp in rec["params"].values() for k, v in grp.items()}
        u = float(rec["utility"])
        self.in_stage += 1
        self.checkpoint = rec.get("checkpoint") or self.checkpoint
        self.failures = self.failures + 1 if rec.get("advisor_failed") else 0
        self.history.append((flat, u))
        self.memory.add(MemoryRecord(rec["iteration"], flat, _finite(rec["metrics"]), u,
                                     rec.get("memory_summary", "")))
        if self.best_params is None or u > self.best_u:
            self.best_params, self.best_iteration = flat, rec["iteration"]
        if u > self.best_u + rec.get("min_improvement", 0.0) or self.best_u == -math.inf:
            self.since_best = 0
        else:
            self.since_best += 1
        self.best_u = max(self.best_u, u)
        self.params = {k: float(v) for k, v in rec["next_params"].items()}
        if rec.get("stop"):
            self.stop_reason = rec["stop"]
            if rec["stop"] == "advisor_failures":
                self.stage_idx = len(self.stages)
            else:
                self.params = dict(self.best_params)
                self.stage_idx += 1
            self.in_stage, self.best_u, self.since_best = 0, -math.inf, 0
            if not self.done:
                self.best_params, self.best_iteration = None, None
                self.memory = Memory(self.memory_size)
                self.history = []


def run_tuning(
    config: TuneConfig,
    problem: TuningProblem,
    train: Train,
    evaluate: Evaluate,
    track: Track,
    advisor: Advisor,
    out_dir: str | Path,
    *,
    resume: bool = False,
    stages: Sequence[Stage] | None = None,
    transcript: Transcript | None = None,
) -> TuningResult:
    """Run (or resume) the joint optimisation of λ and ζ.

    Args:
        config: loop settings (iterations, patience, train_steps, ...).
        problem: parameter space, preferences (Υ), environment facts.
        train: ``train(params, budget, workdir, state) -> TrainResult``.
        evaluate: ``evaluate(params, train_result, workdir, state) -> Evaluation | metrics``.
        track: ``track(params, workdir, state) -> TrackingResult`` (not called in Ideal stages).
        advisor: any :class:`~auvlab.tuning.advisors.Advisor`.
        out_dir: the run folder.
        resume: continue a folder's run; finished iterations are not redone.
        stages: stages to run (default :func:`default_stages`).
        transcript: transcript to write (default: the advisor's client's, else
            ``out_dir/transcript.jsonl``); its secrets are redacted from every record.

    Returns:
        The run's records and final parameters.

    Raises:
        RunFolderError: the folder holds records but ``resume`` is False, or it holds another
            run (different parameter space, stages or advisor).
        AuvlabError: whatever the injected callables raise (the iteration is lost, not the run).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stages = list(stages) if stages is not None else default_stages(config)
    header = _header(config, problem, stages, advisor)
    _check_folder(out, header, resume)
    # One transcript for the loop and the advisor's client, so the key it knows is redacted
    # from every file the loop writes.
    transcript = (transcript or getattr(getattr(advisor, "client", None), "transcript", None)
                  or Transcript(out / "transcript.jsonl"))
    st = _State(stages, dict(problem.initial or problem.space.defaults()), config.memory_size,
                memory=Memory(config.memory_size))
    for rec in read_jsonl(out / "iterations.jsonl"):
        st.fold(rec)
    env_text = environment_abstract(problem.env_facts)
    while not st.done:
        rec = _iteration(config, problem, st, train, evaluate, track, advisor, out, transcript,
                         env_text)
        st.fold(transcript.redact(rec))  # what is folded is exactly what a resume reads back
        atomic_write(out / "iterations.jsonl",
                     "".join(json.dumps(r, ensure_ascii=False) + "\n" for r in st.records))
    final = st.best_params or st.params
    summary = {"done": True, "stop_reason": st.stop_reason, "iterations": len(st.records),
               "best_iteration": st.best_iteration, "params": problem.space.split(final),
               "advisor": advisor.name, "is_llm": advisor.is_llm}
    summary = transcript.redact(summary)
    atomic_write(out / "summary.json", json.dumps(summary, indent=2, ensure_ascii=False) + "\n")
    return TuningResult(out, st.records, dict(final), st.best_iteration, st.stop_reason)


def _iteration(config: TuneConfig, problem: TuningProblem, st: _State, train: Train,
               evaluate: Evaluate, track: Track, advisor: Advisor, out: Path,
               transcript: Transcript, env_text: str) -> dict[str, Any]:
    stage, space = st.stage, problem.space
    i = len(st.records)
    work = out / f"iter_{i:03d}"
    work.mkdir(parents=True, exist_ok=True)
    params = dict(st.params)
    state = IterationState(i, stage.name, stage.ideal, config.seed, st.checkpoint)
    tr = train(dict(params), config.train_steps, work, state)
    state = replace(state, checkpoint=tr.checkpoint or st.checkpoint)
    ev = evaluate(dict(params), tr, work, state)
    ev = ev if isinstance(ev, Evaluation) else Evaluation(metrics=dict(ev))
    metrics = {k: float(v) for k, v in ev.metrics.items()}
    tracking: TrackingResult | None = None
    if not stage.ideal:
        tracking = track(dict(params), work, state)
        for ch, ct in tracking.channels.items():
            metrics.update({f"{ch}.{k}": float(v) for k, v in ct.features.items()})
    u = utility(problem.preferences, metrics)
    allowed = tuple(s.name for s in space.of_kind(stage.kinds))
    ctx = Context(
        iteration=i, stage=stage.name, ideal=stage.ideal, space=space, allowed=allowed,
        params=params, metrics=metrics, utility=u,
        status=tuple(requirement_status(problem.preferences, metrics)),
        log=tuple(summarise_log(tr)), tracking=tracking, memory=tuple(st.memory.records()),
        history=tuple(st.history), preferences=problem.preferences, env_abstract=env_text,
    )
    errors: list[str] = []
    proposal = advisor.propose(ctx)
    notes = dict(getattr(advisor, "last_notes", {}) or {})
    try:  # every advisor's output passes the same gate as the LLM's
        proposal = Proposal.model_validate(proposal.model_dump(),
                                           context={"space": space, "allowed": allowed})
    except ValidationError as exc:
        errors.append(f"proposal rejected: {exc.errors()[0].get('msg')}")
        proposal = keep_last("the proposal named parameters outside this stage's space")
    if notes.get("error"):
        errors.append(str(notes["error"]))
    applied = apply_proposal(params, proposal, space)
    stop = _stop(config, st, stage, proposal, u, advisor_failed=bool(notes.get("error")))
    next_params = params if proposal.terminate else applied.params
    rec: dict[str, Any] = {
        "iteration": i,
        "stage": stage.name,
        "ideal": stage.ideal,
        "params": space.split(params),
        "metrics": _json_numbers(metrics),
        "utility": u,
        "requirements": {s.requirement.metric: s.met for s in ctx.status},
        "log": {s.name: {"higher_is_better": s.higher_is_better, "avg": list(s.avg),
                         "std": list(s.std)} for s in ctx.log},
        "tracking": None if tracking is None else {
            ch: {"features": _json_numbers(dict(ct.features)),
                 "plot": _rel(ct.plot, out)} for ch, ct in tracking.channels.items()},
        "decision": {"bottleneck": proposal.bottleneck, "terminate": proposal.terminate,
                     "changes": [c.model_dump() for c in proposal.changes],
                     "applied": not proposal.terminate, "text": proposal.describe()},
        "reasons": {"proposal": proposal.reason,
                    **{k: v for k, v in notes.items() if k in _NOTE_KEYS}},
        "clamps": [{"name": c.name, "requested": c.requested, "applied": c.applied,
                    "bound": c.bound} for c in applied.clamps],
        "errors": errors,
        "advisor": advisor.name,
        "is_llm": advisor.is_llm,
        "advisor_failed": bool(notes.get("error")),
        "memory_summary": str(notes.get("memory_summary") or proposal.reason)[:1000],
        "next_params": next_params,
        "checkpoint": tr.checkpoint,
        "train_info": dict(tr.info),
        "min_improvement": config.min_improvement,
        "stop": stop,
    }
    if tracking is not None and tracking.info:
        rec["tracking_info"] = dict(tracking.info)
    if ev.trajectories:
        rec["trajectories"] = {k: _decimate(v) for k, v in ev.trajectories.items()}
    transcript.write("advice", iteration=i, stage=stage.name, advisor=advisor.name,
                     is_llm=advisor.is_llm, context=ctx.sections(),
                     proposal=proposal.model_dump(), notes=notes)
    return rec


_NOTE_KEYS = ("log_analyzer", "parameter_tracking", "selector", "vision", "controller_limits")


def _stop(config: TuneConfig, st: _State, stage: Stage, proposal: Proposal, u: float,
          advisor_failed: bool) -> str | None:
    if advisor_failed and st.failures + 1 >= config.max_advisor_failures:
        return "advisor_failures"
    if proposal.terminate:
        return "advisor"
    improved = u > st.best_u + config.min_improvement or st.best_u == -math.inf
    if not improved and st.since_best + 1 >= config.patience:
        return "patience"
    if st.in_stage + 1 >= stage.iterations:
        return "max_iterations"
    return None


def _header(config: TuneConfig, problem: TuningProblem, stages: Sequence[Stage],
            advisor: Advisor) -> dict[str, Any]:
    return {
        "config": config.model_dump(mode="json"),
        "space": problem.space.model_dump(mode="json"),
        "preferences": problem.preferences.model_dump(mode="json"),
        "stages": [{"name": s.name, "ideal": s.ideal, "kinds": list(s.kinds),
                    "iterations": s.iterations} for s in stages],
        "advisor": advisor.name,
        "is_llm": advisor.is_llm,
    }


def _check_folder(out: Path, header: dict[str, Any], resume: bool) -> None:
    run = out / "run.json"
    has_records = bool(read_jsonl(out / "iterations.jsonl"))
    if has_records and not resume:
        raise RunFolderError(str(out), "holds iterations of an earlier run; resume it "
                             "(--resume) or choose a new folder")
    if run.exists() and resume:
        old = json.loads(run.read_text())
        for key in ("space", "advisor", "stages"):
            if old.get(key) != header[key]:
                raise RunFolderError(str(run), f"{key} differs from the run being resumed")
    atomic_write(run, json.dumps(header, indent=2, ensure_ascii=False) + "\n")


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and an atomic rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _finite(m: Mapping[str, Any]) -> dict[str, float]:
    return {k: float(v) for k, v in m.items() if v is not None}


def _json_numbers(m: Mapping[str, float]) -> dict[str, float | None]:
    return {k: (float(v) if math.isfinite(v) else None) for k, v in m.items()}


def _rel(p: Path | None, root: Path) -> str | None:
    if p is None:
        return None
    try:
        return str(Path(p).resolve().relative_to(root.resolve()))
    except ValueError:
        return str(p)


def _decimate(xy: list[list[float]]) -> list[list[float]]:
    n = len(xy[0]) if xy else 0
    step = max(1, math.ceil(n / MAX_TRAJ_POINTS))
    return [[float(v) for v in axis[::step]] for axis in xy]
