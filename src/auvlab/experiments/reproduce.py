"""Reproduce the paper with one call: Table II, Figs. 3-6, 3D views and a report.

:func:`reproduce` runs these stages in order, each in its own folder ``OUT/<stage>/``:

1. ``policies``: where every policy comes from (``policies/sources.json``). ``quick`` uses the
   shipped policies (:mod:`auvlab.rl.zoo`) and fails at once, naming the missing ones and the
   command that trains them, if any is absent; ``full`` retrains every shipped name with the
   paper's TD3 profile and budget into ``policies/<name>/``; the test budget ``tiny`` trains two
   throwaway policies whose rows the report labels "untrained (test budget)";
2. ``table2``: :func:`auvlab.experiments.table2.run_table2` (and one recorded target-tracking
   episode for Fig. 6);
3. ``tracking``: :func:`auvlab.experiments.tracking.run_tracking` (S-surface, PID, PVS under
   calm, ES and VES);
4. ``tune``: a heuristic-advisor tuning run (``auvlab tune --advisor heuristic``);
5. ``figures``: ``fig3.png`` ... ``fig6.png`` (:mod:`auvlab.experiments.figures`);
6. ``views``: interactive HTML, GIF (and MP4 when ffmpeg is on PATH) of both recorded episodes;
7. ``report``: ``OUT/report.md`` and ``OUT/report.html`` (:mod:`auvlab.experiments.report`).

A stage is finished when its ``OUT/<stage>/.done.json`` exists (written atomically after the
stage's last file, with its wall time); a rerun skips finished stages and redoes an unfinished
one from scratch (``full``'s training resumes from its checkpoints instead). ``OUT/reproduce.json``
records the mode, budget and seed; a rerun with other settings is refused. Progress goes to the
``progress`` callback (the library never prints).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from auvlab.errors import AuvlabError, ConfigError

__all__ = [
    "STAGES",
    "Budget",
    "BUDGETS",
    "ProgressEvent",
    "Tuner",
    "ReproduceResult",
    "reproduce",
    "default_tuner",
    "stage_done",
    "UNTRAINED_LABEL",
]

STAGES: tuple[str, ...] = ("policies", "table2", "tracking", "tune", "figures", "views",
                           "report")
UNTRAINED_LABEL = "untrained (test budget)"
MARKER = ".done.json"
FORMAT = "auvlab.Reproduce/1"

Mode = Literal["quick", "full"]


@dataclass(frozen=True, slots=True)
class Budget:
    """How much of everything a reproduction runs.

    Attributes:
        name: ``"quick"``, ``"full"`` or ``"tiny"`` (tests only).
        policies: ``"shipped"`` (the zoo), ``"paper"`` (retrain with the paper's TD3 profile)
            or ``"throwaway"`` (train a few steps; results labelled untrained).
        train_steps: environment steps per retrained policy (``paper``/``throwaway``).
        episodes: Table II episodes per row (seeds ``seed`` ... ``seed + episodes - 1``).
        episode_s: episode length [s] (None: the task's 1000 s).
        tracking_s: seconds of the reference tracked in the tracking experiment (<= 400).
        tune_iterations: controller-constrained iterations of the tuning run.
        tune_ideal_iterations: preliminary reward-only iterations (Ideal setting).
        tune_train_steps: training steps per tuning iteration.
        tune_episode_s: episode length in the tuning run [s] (None: the tuner's default).
        html_frames: time-slider positions of the HTML views.
        gif_frames: frames of each GIF/MP4.
        frame_px: (width, height) of the animation frames [px].
    """

    name: str
    policies: Literal["shipped", "paper", "throwaway"]
    train_steps: int | None
    episodes: int
    episode_s: float | None
    tracking_s: float
    tune_iterations: int
    tune_ideal_iterations: int
    tune_train_steps: int
    tune_episode_s: float | None
    html_frames: int
    gif_frames: int
    frame_px: tuple[int, int]


#: Paper budget: ~1 M environment steps per policy (the demo's 1002 episodes of 1000 steps).
PAPER_TRAIN_STEPS = 1_000_000

BUDGETS: dict[str, Budget] = {
    "quick": Budget("quick", "shipped", None, episodes=5, episode_s=None, tracking_s=400.0,
                    tune_iterations=4, tune_ideal_iterations=1, tune_train_steps=5_000,
                    tune_episode_s=None, html_frames=40, gif_frames=40, frame_px=(640, 480)),
    "full": Budget("full", "paper", PAPER_TRAIN_STEPS, episodes=20, episode_s=None,
                   tracking_s=400.0, tune_iterations=5, tune_ideal_iterations=1,
                   tune_train_steps=200_000, tune_episode_s=None, html_frames=60,
                   gif_frames=80, frame_px=(800, 600)),
    "tiny": Budget("tiny", "throwaway", 30, episodes=1, episode_s=30.0, tracking_s=20.0,
                   tune_iterations=1, tune_ideal_iterations=0, tune_train_steps=300,
                   tune_episode_s=30.0, html_frames=5, gif_frames=4, frame_px=(320, 240)),
}


@dataclass(frozen=True, slots=True)
class ProgressEvent:
    """One progress report.

    Attributes:
        stage: the stage's name.
        index: 1-based position of the stage.
        total: number of stages.
        status: ``"start"``, ``"skip"`` (already done), ``"done"`` or ``"info"`` (inside a stage).
        detail: what is happening (``"pid-ves"``), or the empty string.
        wall_s: the stage's wall time (``done``, ``skip``), else None.
    """

    stage: str
    index: int
    total: int
    status: Literal["start", "skip", "done", "info"]
    detail: str = ""
    wall_s: float | None = None


Progress = Callable[[ProgressEvent], None]
#: ``tuner(run_dir, budget, seed) -> run folder`` holding ``iterations.jsonl``.
Tuner = Callable[[Path, Budget, int], Path]


@dataclass(frozen=True, slots=True)
class ReproduceResult:
    """What :func:`reproduce` did.

    Attributes:
        out: the output folder.
        ran: stages run by this call.
        skipped: stages already finished before it.
        wall_s: wall time of each stage (from its marker) [s].
    """

    out: Path
    ran: tuple[str, ...]
    skipped: tuple[str, ...]
    wall_s: Mapping[str, float]


def _budget(mode: str, budget: str | Budget | None) -> Budget:
    if mode not in ("quick", "full"):
        raise ConfigError("mode", f"must be 'quick' or 'full', got {mode!r}")
    if budget is None:
        return BUDGETS[mode]
    if isinstance(budget, Budget):
        return budget
    if budget not in BUDGETS:
        raise ConfigError("budget", f"unknown budget {budget!r}; known: {', '.join(BUDGETS)}")
    return BUDGETS[budget]


def stage_done(out: str | Path, stage: str) -> dict[str, Any] | None:
    """The stage's marker (``{"stage", "wall_s", ...}``), or None when it has not finished."""
    p = Path(out) / stage / MARKER
    if not p.is_file():
        return None
    try:
        doc: dict[str, Any] = json.loads(p.read_text())
    except json.JSONDecodeError:
        return None
    return doc


def _settings(mode: str, b: Budget, seed: int) -> dict[str, Any]:
    return {"format": FORMAT, "mode": mode, "budget": dataclasses.asdict(b), "seed": seed}


def _check_out(out: Path, settings: Mapping[str, Any]) -> None:
    from auvlab.rl.evaluate import atomic_write_text

    p = out / "reproduce.json"
    if p.is_file():
        old = json.loads(p.read_text())
        if {k: old.get(k) for k in settings} != json.loads(json.dumps(settings)):
            raise ConfigError(
                "out", f"{out} holds a reproduction with other settings (mode "
                f"{old.get('mode')!r}, budget {old.get('budget', {}).get('name')!r}, seed "
                f"{old.get('seed')!r}); choose another folder or delete it")
        return
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(p, json.dumps(settings, indent=2) + "\n")


def reproduce(
    out: str | Path,
    mode: Mode = "quick",
    budget: str | Budget | None = None,
    progress: Progress | None = None,
    *,
    seed: int = 1000,
    tuner: Tuner | None = None,
    manifest: str | Path | None = None,
    command: str | None = None,
) -> ReproduceResult:
    """Run (or resume) the reproduction into ``out``.

    Args:
        out: output folder (created); rerunning on it skips finished stages.
        mode: ``"quick"`` (shipped policies, small episode counts, a short heuristic tuning
            run; ≤ 15 min on 2 cores) or ``"full"`` (retrain everything with the paper's
            budget, then the same stages with larger counts).
        budget: override the mode's budget: a :data:`BUDGETS` key (``"tiny"`` is the
            test-only budget: 30 s episodes, throwaway policies) or a :class:`Budget`.
        progress: called with a :class:`ProgressEvent` at each stage's start and end.
        seed: evaluation seed (Table II episode i uses ``seed + i``), also the tracking, the
            tuning run and the Fig. 3 wave-field seed.
        tuner: the tuning-run callable (default :func:`default_tuner`).
        manifest: manifest of the shipped policies (default: the packaged one).
        command: the command line to record in the report (default: reconstructed).

    Returns:
        What ran and what was skipped, with every stage's wall time.

    Raises:
        AuvlabError: a shipped policy is missing in ``quick`` (the message names it and the
            command that trains it), a rerun with other settings, or any stage's error.
    """
    b = _budget(mode, budget)
    outp = Path(out)
    settings = _settings(mode, b, seed)
    if b.policies == "shipped" and stage_done(outp, "policies") is None:
        from auvlab.experiments.table2 import require_shipped

        require_shipped(_shipped_names(), manifest)  # fail before anything is written
    _check_out(outp, settings)
    ctx = _Ctx(outp, mode, b, seed, tuner or default_tuner, manifest,
               command or _command(mode, b, outp), progress)
    ran: list[str] = []
    skipped: list[str] = []
    for i, stage in enumerate(STAGES, start=1):
        ctx.index = i
        done = stage_done(outp, stage)
        if done is not None:
            skipped.append(stage)
            ctx.emit(stage, "skip", wall_s=float(done.get("wall_s", 0.0)))
            continue
        ctx.emit(stage, "start")
        folder = outp / stage
        if folder.exists() and not (stage == "policies" and b.policies == "paper"):
            shutil.rmtree(folder)  # an unfinished stage is redone from scratch
        folder.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        info = _RUNNERS[stage](ctx) or {}
        wall = time.perf_counter() - t0
        _mark(outp, stage, wall, info)
        ran.append(stage)
        ctx.emit(stage, "done", wall_s=wall)
    walls = {s: float((stage_done(outp, s) or {}).get("wall_s", 0.0)) for s in STAGES}
    return ReproduceResult(outp, tuple(ran), tuple(skipped), walls)


def _mark(out: Path, stage: str, wall: float, info: Mapping[str, Any]) -> None:
    from auvlab.rl.evaluate import atomic_write_text

    doc = {"stage": stage, "wall_s": round(wall, 3), "finished_unix": round(time.time(), 3),
           **info}
    atomic_write_text(out / stage / MARKER, json.dumps(doc, indent=2) + "\n")


def _command(mode: str, b: Budget, out: Path) -> str:
    if b.name in ("quick", "full") and b == BUDGETS[b.name] and b.name == mode:
        return f"auvlab reproduce --{mode} --out {out}"
    return f"auvlab.experiments.reproduce.reproduce({str(out)!r}, mode={mode!r}, " \
           f"budget={b.name!r})"


@dataclass(slots=True)
class _Ctx:
    out: Path
    mode: str
    budget: Budget
    seed: int
    tuner: Tuner
    manifest: str | Path | None
    command: str
    progress: Progress | None
    index: int = 0

    def emit(self, stage: str, status: Any, detail: str = "", wall_s: float | None = None
             ) -> None:
        if self.progress is not None:
            self.progress(ProgressEvent(stage, self.index, len(STAGES), status, detail, wall_s))

    def info(self, stage: str) -> Callable[[str], None]:
        return lambda detail: self.emit(stage, "info", detail)


# --------------------------------------------------------------------------------------------
# Stages
# --------------------------------------------------------------------------------------------
TT_POLICY = "target-tracking-s-surface-es"


def _shipped_names() -> list[str]:
    from auvlab.experiments.table2 import ROWS, TASK

    return [f"{TASK}-{c}-{s}" for c, s in ROWS] + [TT_POLICY]


def _stage_policies(ctx: _Ctx) -> dict[str, Any]:
    from auvlab.experiments.table2 import ROWS, TASK, row_key
    from auvlab.rl.evaluate import atomic_write_text

    b, folder = ctx.budget, ctx.out / "policies"
    sources: dict[str, dict[str, Any]] = {}
    if b.policies == "shipped":
        from auvlab.experiments.table2 import require_shipped

        require_shipped(_shipped_names(), ctx.manifest)
        for c, s in ROWS:
            sources[row_key(c, s)] = {"policy": f"{TASK}-{c}-{s}", "label": "shipped",
                                      "manifest": None if ctx.manifest is None
                                      else str(ctx.manifest)}
        sources["target-tracking"] = {"policy": TT_POLICY, "label": "shipped",
                                      "manifest": None if ctx.manifest is None
                                      else str(ctx.manifest)}
    elif b.policies == "throwaway":
        dc = _train_one(ctx, f"{TASK}-s-surface-es", folder, throwaway=True)
        tt = _train_one(ctx, TT_POLICY, folder, throwaway=True)
        for c, s in ROWS:
            sources[row_key(c, s)] = {"policy": str(dc), "label": UNTRAINED_LABEL}
        sources["target-tracking"] = {"policy": str(tt), "label": UNTRAINED_LABEL}
    else:
        label = f"retrained (paper profile: plain TD3, {b.train_steps} steps)"
        for c, s in ROWS:
            run = _train_one(ctx, f"{TASK}-{c}-{s}", folder, throwaway=False)
            sources[row_key(c, s)] = {"policy": str(run), "label": label}
        sources["target-tracking"] = {"policy": str(_train_one(ctx, TT_POLICY, folder,
                                                               throwaway=False)),
                                      "label": label}
    atomic_write_text(folder / "sources.json", json.dumps(sources, indent=2) + "\n")
    return {"policies": b.policies}


def _train_one(ctx: _Ctx, name: str, folder: Path, throwaway: bool) -> Path:
    """Train ``name`` into ``folder/name`` (resuming a killed run); return the run folder."""
    from auvlab.rl.config import with_overrides
    from auvlab.rl.train import latest_checkpoint, resume, train
    from auvlab.rl.zoo import paper_config, shipped_config

    b = ctx.budget
    run = folder / name
    if (run / "final_model.zip").is_file():
        return run
    ctx.emit("policies", "info", f"training {name}")
    if (run / "config.toml").is_file() and latest_checkpoint(run) is not None:
        resume(run)
        return run
    if run.exists():
        shutil.rmtree(run)
    cfg = shipped_config(name, steps=b.train_steps, seed=0)
    if throwaway:
        # A few steps of uniform-random warm-up, no gradient update: a real, untrained policy.
        steps = int(b.train_steps or 30)
        cfg = with_overrides(cfg, steps=steps, n_envs=1, episode_s=b.episode_s, eval_every=0,
                             checkpoint_every=0,
                             hyperparams={**cfg.hyperparams, "learning_starts": steps + 1})
    else:
        cfg = paper_config(name, steps=b.train_steps, seed=0)
    train(cfg, run)
    return run


def _sources(ctx: _Ctx) -> dict[str, Any]:
    from auvlab.experiments.table2 import PolicySource

    doc = json.loads((ctx.out / "policies" / "sources.json").read_text())
    return {k: PolicySource(v["policy"], v["label"], v.get("manifest")) for k, v in doc.items()}


def _stage_table2(ctx: _Ctx) -> dict[str, Any]:
    from auvlab.experiments.table2 import ROWS, row_key, run_table2
    from auvlab.rl.evaluate import evaluate

    b, folder = ctx.budget, ctx.out / "table2"
    src = _sources(ctx)
    rows = run_table2(folder, {(c, s): src[row_key(c, s)] for c, s in ROWS},
                      episodes=b.episodes, seed=ctx.seed, episode_s=b.episode_s,
                      on_row=ctx.info("table2"))
    tt = src["target-tracking"]
    ctx.emit("table2", "info", "target-tracking episode (Fig. 6)")
    evaluate(tt.policy, episodes=1, seed=ctx.seed, out_dir=folder / "eval" / "target-tracking",
             env_overrides={"episode_s": b.episode_s} if b.episode_s is not None else None,
             manifest=tt.manifest)
    return {"rows": len(rows)}


def _stage_tracking(ctx: _Ctx) -> dict[str, Any]:
    from auvlab.experiments.tracking import run_tracking

    doc = run_tracking(("s-surface", "pid", "pvs"), ("calm", "es", "ves"),
                       ctx.out / "tracking", duration=ctx.budget.tracking_s, seed=ctx.seed)
    return {"ranking": {s: r["ranking"] for s, r in doc["ranking"].items()}}


def default_tuner(run_dir: Path, budget: Budget, seed: int) -> Path:
    """A heuristic-advisor tuning run of data collection under ES (``auvlab tune``).

    Runs :func:`auvlab.experiments.tune.run_tune` from Fig. 3's under-regulated yaw start
    (``UNDER_REGULATED``, ζ = (0.1, 1)) with the budget's iteration counts, training steps per
    iteration, episode length, evaluation episodes and tracking length; training follows the
    shipped policies' recipe scaled to the budget (:func:`~auvlab.experiments.tune.
    demonstrated_train_config`), so that SSN means something at a tuning budget.
    """
    from auvlab.experiments.tune import UNDER_REGULATED, demonstrated_train_config, run_tune
    from auvlab.tuning.config import TuneConfig

    train_kw: dict[str, Any] = {}
    if budget.tune_episode_s is not None:
        train_kw["episode_s"] = budget.tune_episode_s
    result = run_tune(
        "data-collection", "es", "heuristic", run_dir,
        config=TuneConfig(advisor="heuristic", iterations=budget.tune_iterations,
                          ideal_iterations=budget.tune_ideal_iterations,
                          train_steps=budget.tune_train_steps, seed=seed),
        train_config=demonstrated_train_config(budget.tune_train_steps, **train_kw),
        initial=UNDER_REGULATED,
        eval_episodes=max(1, min(2, budget.episodes)),
        track_duration_s=min(budget.tracking_s, 200.0),
    )
    return Path(result.out_dir)


def _stage_tune(ctx: _Ctx) -> dict[str, Any]:
    run = ctx.tuner(ctx.out / "tune" / "run", ctx.budget, ctx.seed)
    if not (Path(run) / "iterations.jsonl").is_file():
        raise AuvlabError(f"the tuning run in {run} wrote no iterations.jsonl")
    return {"run": str(Path(run).resolve().relative_to(ctx.out.resolve()))
            if Path(run).resolve().is_relative_to(ctx.out.resolve()) else str(run)}


def _tune_run(ctx: _Ctx) -> Path:
    run = (stage_done(ctx.out, "tune") or {}).get("run", "tune/run")
    p = Path(run)
    return p if p.is_absolute() else ctx.out / p


def _records(ctx: _Ctx) -> tuple[Any, Any]:
    from auvlab.viz.record import RECORD_FILENAME, load_record

    ev = ctx.out / "table2" / "eval"
    return (load_record(ev / "s-surface-es" / RECORD_FILENAME),
            load_record(ev / "target-tracking" / RECORD_FILENAME))


def _label(ctx: _Ctx) -> str | None:
    return UNTRAINED_LABEL if ctx.budget.policies == "throwaway" else None


def _stage_figures(ctx: _Ctx) -> dict[str, Any]:
    from auvlab.experiments import figures

    folder = ctx.out / "figures"
    run = _tune_run(ctx)
    ctx.emit("figures", "info", "fig3")
    figures.fig3(run, folder / "fig3.png", sea="es", seed=ctx.seed)
    ctx.emit("figures", "info", "fig4")
    figures.fig4(run, folder / "fig4.png")
    ctx.emit("figures", "info", "fig5")
    figures.fig5(ctx.out / "tracking", folder / "fig5.png")
    ctx.emit("figures", "info", "fig6")
    dc, tt = _records(ctx)
    figures.fig6(dc, tt, folder / "fig6.png", note=_label(ctx))
    return {"figures": sorted(p.name for p in folder.glob("*.png"))}


def _stage_views(ctx: _Ctx) -> dict[str, Any]:
    from auvlab.viz.animate import ffmpeg_available, save_gif, save_mp4
    from auvlab.viz.view3d import write_html

    b, folder = ctx.budget, ctx.out / "views"
    w, h = b.frame_px
    made: list[str] = []
    for name, rec in zip(("data-collection", "target-tracking"), _records(ctx), strict=True):
        ctx.emit("views", "info", f"{name}.html")
        write_html(rec, folder / f"{name}.html", n_frames=b.html_frames)
        ctx.emit("views", "info", f"{name}.gif")
        save_gif(rec, folder / f"{name}.gif", n_frames=b.gif_frames, width=w, height=h)
        made += [f"{name}.html", f"{name}.gif"]
        if ffmpeg_available():
            ctx.emit("views", "info", f"{name}.mp4")
            save_mp4(rec, folder / f"{name}.mp4", n_frames=b.gif_frames, width=w, height=h)
            made.append(f"{name}.mp4")
    return {"files": made, "mp4": ffmpeg_available()}


def _stage_report(ctx: _Ctx) -> dict[str, Any]:
    from auvlab.experiments.report import write_report

    md, html = write_report(ctx.out, command=ctx.command, stages=STAGES)
    return {"files": [md.name, html.name]}


_RUNNERS: dict[str, Callable[[_Ctx], dict[str, Any] | None]] = {
    "policies": _stage_policies,
    "table2": _stage_table2,
    "tracking": _stage_tracking,
    "tune": _stage_tune,
    "figures": _stage_figures,
    "views": _stage_views,
    "report": _stage_report,
}
