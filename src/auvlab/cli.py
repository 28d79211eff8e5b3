"""The ``auvlab`` command (typer). The only place that prints, shows progress or exits.

Every :class:`~auvlab.errors.AuvlabError` raised below becomes one line on stderr and exit
status 2. Subcommands import their modules lazily so that ``auvlab --help`` stays fast.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import Annotated, Any

import typer

from auvlab.errors import AuvlabError

__all__ = ["app", "main"]

app = typer.Typer(
    name="auvlab",
    help="REMUS 100 AUV in extreme seas: simulate, control, train, tune and reproduce the paper.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
bench_app = typer.Typer(
    help="Benchmarks (JSON with --json; ratios against baselines run alongside)."
)
app.add_typer(bench_app, name="bench")


def _fail(message: str) -> None:
    typer.echo(f"auvlab: error: {message}", err=True)
    raise typer.Exit(code=2)


def cli_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Map auvlab's errors to a one-line message and exit status 2."""

    @wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except AuvlabError as exc:
            _fail(str(exc))

    return wrapper


def _emit(records: list[dict[str, Any]], as_json: bool, title: str) -> None:
    if as_json:
        typer.echo(json.dumps(records, indent=2))
        return
    typer.echo(title)
    if not records:
        return
    keys = list(records[0])
    widths = {k: max(len(k), *(len(_fmt(r.get(k))) for r in records)) for k in keys}
    typer.echo("  ".join(k.ljust(widths[k]) for k in keys))
    for r in records:
        typer.echo("  ".join(_fmt(r.get(k)).ljust(widths[k]) for k in keys))


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:,.4g}" if abs(v) < 1e4 else f"{v:,.0f}"
    return str(v)


# --------------------------------------------------------------------------------------------
# auvlab bench sim
# --------------------------------------------------------------------------------------------
@bench_app.command("sim")
@cli_errors
def bench_sim(
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list of records.")] = False,
    quick: Annotated[bool, typer.Option(help="Shorter timing windows (noisier numbers).")] = False,
) -> None:
    """Vehicle sub-steps per second (numba and numpy; batch 1 and 1024; waves off and on)."""
    from auvlab.bench import bench_sim as run

    records = run(quick=quick)
    _emit(records, as_json, "auvlab bench sim")


@bench_app.command("env")
@cli_errors
def bench_env(
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list of records.")] = False,
    quick: Annotated[bool, typer.Option(help="Shorter timing windows (noisier numbers).")] = False,
) -> None:
    """RL steps per second: data collection, 2 AUVs, ES; single env and the batched VectorEnv."""
    from auvlab.envs.bench import bench_env as run

    _emit(run(quick=quick), as_json, "auvlab bench env")


@bench_app.command("ab")
@cli_errors
def bench_ab(
    baseline: Annotated[Path, typer.Option(help="The baseline checkout's src folder")],
    workload: Annotated[
        str, typer.Option(help="single-env, vector-env, env-kernel, closed-loop, in-sea or sonar")
    ] = "single-env",
    rounds: Annotated[int, typer.Option(help="Alternations (each times both sides)")] = 20,
    seconds: Annotated[float, typer.Option(help="Length of one side's turn [s]")] = 0.5,
    n_envs: Annotated[int, typer.Option(
        help="Environments of vector-env, env-kernel and sonar")] = 256,
    threads: Annotated[int, typer.Option(help="NUMBA_NUM_THREADS of both sides")] = 1,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list of records.")] = False,
) -> None:
    """This checkout against a baseline checkout, timed in strict alternation (median ratio)."""
    from tqdm import tqdm

    from auvlab.bench_ab import compare

    with tqdm(total=rounds, desc=f"bench ab {workload}", unit="round", file=sys.stderr,
              disable=None) as bar:
        rec = compare(baseline, workload, rounds=rounds, seconds=seconds, n_envs=n_envs,
                      threads=threads, on_round=lambda i, n: bar.update(1))
    _emit([rec], as_json, "auvlab bench ab")


# --------------------------------------------------------------------------------------------
# auvlab track
# --------------------------------------------------------------------------------------------
def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


@app.command("track")
@cli_errors
def track(
    controllers: Annotated[
        str, typer.Option(help="Comma-separated: s-surface,pid,pvs,pvs-paper")
    ] = "s-surface,pid,pvs",
    sea: Annotated[str, typer.Option(help="Comma-separated presets: calm,es,ves")] = "calm,es,ves",
    out: Annotated[Path, typer.Option(help="Output folder")] = Path("tracking"),
    duration: Annotated[float, typer.Option(help="Seconds of reference (<= 400)")] = 400.0,
    seed: Annotated[int, typer.Option(help="Seed of the sea and the sensor noise")] = 0,
) -> None:
    """Reference tracking (paper Figs. 4-5): writes OUT/tracking.json and OUT/tracking_<sea>.png."""
    from auvlab.experiments.tracking import run_tracking

    doc = run_tracking(_csv(controllers), _csv(sea), out, duration=duration, seed=seed)
    typer.echo(json.dumps(doc["ranking"], indent=2))


# --------------------------------------------------------------------------------------------
# auvlab train / evaluate / train-shipped / bench train
# --------------------------------------------------------------------------------------------
@app.command("train")
@cli_errors
def train_cmd(
    out: Annotated[Path, typer.Option("--out", help="Run folder")] = Path("runs/train"),
    task: Annotated[str | None, typer.Option(help="data-collection | target-tracking")] = None,
    controller: Annotated[str | None, typer.Option(help="s-surface | pid | pvs | ideal")] = None,
    sea: Annotated[str | None, typer.Option(help="calm | es | ves")] = None,
    n_auvs: Annotated[int | None, typer.Option("--n-auvs", help="Number of AUVs")] = None,
    steps: Annotated[int | None, typer.Option(help="Environment steps (summed over envs)")] = None,
    seed: Annotated[int | None, typer.Option(help="Run seed")] = None,
    learner: Annotated[str | None, typer.Option(help="independent | shared")] = None,
    n_envs: Annotated[int | None, typer.Option("--n-envs", help="Batched environments")] = None,
    profile: Annotated[str | None, typer.Option(help="hyperparams/td3.yml profile")] = None,
    config: Annotated[Path | None, typer.Option("--config", help="Run config TOML")] = None,
    resume: Annotated[
        Path | None, typer.Option("--resume", help="Continue this run folder")
    ] = None,
) -> None:
    """Train TD3 (one per AUV by default): CSV + TensorBoard logs, checkpoints, final policy."""
    from tqdm import tqdm

    from auvlab.rl.config import TrainConfig, load_train_config, with_overrides
    from auvlab.rl.train import Progress, train
    from auvlab.rl.train import resume as resume_run

    def hook(p: Progress) -> None:
        bar.total = p.total
        bar.update(p.step - bar.n)
        post = {"upd/s": f"{p.updates_per_s:.0f}"}
        if p.last_return is not None:
            post["R"] = f"{p.last_return:.1f}"
        if p.last_ssn is not None:
            post["SSN"] = f"{p.last_ssn:.0f}"
        if p.eval_mean and "ssn" in p.eval_mean:
            post["eval SSN"] = f"{p.eval_mean['ssn']:.1f}"
        bar.set_postfix(post, refresh=False)

    cfg = None
    if resume is None:  # validate before anything is drawn or written
        over = {"task": task, "controller": controller, "sea": sea, "n_auvs": n_auvs,
                "steps": steps, "seed": seed, "learner": learner, "n_envs": n_envs,
                "profile": profile}
        cfg = (load_train_config(config, **over) if config is not None
               else with_overrides(TrainConfig(), **over))
    bar = tqdm(total=0, unit="step", dynamic_ncols=True)
    try:
        r = (resume_run(resume, steps=steps, on_progress=hook) if cfg is None
             else train(cfg, out, on_progress=hook))
    finally:
        bar.close()
    typer.echo(json.dumps({"run": str(r.run_dir), "final_model": str(r.final_model),
                           **r.summary}, indent=2))


@app.command("evaluate")
@cli_errors
def evaluate_cmd(
    policy: Annotated[str, typer.Option("--policy", help="Run folder or shipped name")],
    out: Annotated[Path, typer.Option("--out", help="Output folder")] = Path("runs/eval"),
    controller: Annotated[str | None, typer.Option(help="Override the controller")] = None,
    sea: Annotated[str | None, typer.Option(help="Override the sea preset")] = None,
    episodes: Annotated[int, typer.Option(help="Episodes")] = 10,
    seed: Annotated[int, typer.Option(help="Evaluation seed")] = 0,
) -> None:
    """Deterministic evaluation: OUT/metrics.json, OUT/metrics.md (mean ± std), episode.npz."""
    from auvlab.rl.evaluate import evaluate

    doc = evaluate(policy, controller, sea, episodes, seed, out)
    typer.echo((out / "metrics.md").read_text())
    typer.echo(json.dumps({"mean": doc["mean"], "std": doc["std"]}, indent=2))


@app.command("train-shipped")
@cli_errors
def train_shipped_cmd(
    names: Annotated[list[str] | None, typer.Argument(help="Policy names (default: all)")] = None,
    out: Annotated[Path | None, typer.Option(
        help="Manifest folder (default: the package's data/policies)")] = None,
    steps: Annotated[int | None, typer.Option(help="Override each budget")] = None,
    seed: Annotated[int, typer.Option(help="Training seed")] = 0,
) -> None:
    """Retrain the shipped policies and rewrite their manifest with the measured scores."""
    from auvlab.rl.zoo import SHIPPED, default_manifest_path, train_shipped

    folder = out if out is not None else default_manifest_path().parent
    m = train_shipped(names or list(SHIPPED), folder, steps=steps, seed=seed)
    typer.echo(json.dumps([{"name": e.name, **e.mean} for e in m.policies], indent=2))


@app.command("rescore-policies")
@cli_errors
def rescore_policies_cmd(
    names: Annotated[list[str] | None, typer.Argument(help="Policy names (default: all)")] = None,
    manifest: Annotated[Path | None, typer.Option(
        help="Manifest file (default: the package's data/policies/manifest.json)")] = None,
) -> None:
    """Re-evaluate the shipped policies on this code; rewrite their scores, not their files."""
    from auvlab.rl.zoo import rescore_shipped

    m = rescore_shipped(names or None, manifest)
    typer.echo(json.dumps([{"name": e.name, **e.mean} for e in m.policies], indent=2))


@app.command("policies")
@cli_errors
def policies_cmd(
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list of records.")] = False,
) -> None:
    """The shipped policies: how each was trained and what it scores (its manifest entry)."""
    from auvlab.rl.zoo import default_manifest_path, read_manifest

    rows = []
    for e in read_manifest().policies:
        row: dict[str, Any] = {"name": e.name, "steps": e.steps, "seed": e.seed,
                               "train_min": None if e.wall_s is None else e.wall_s / 60.0,
                               "episodes": e.eval_episodes}
        for k in ("ssn", "ec", "dt", "return"):  # every row has every column ("-": not scored)
            row[k] = f"{e.mean[k]:.1f} ± {e.std.get(k, 0.0):.1f}" if k in e.mean else "-"
        rows.append(row)
    _emit(rows, as_json, f"auvlab policies ({default_manifest_path()})")


@bench_app.command("train")
@cli_errors
def bench_train_cmd(
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list of records.")] = False,
    quick: Annotated[bool, typer.Option(help="Short windows, no time-to-SSN run.")] = False,
    time_to_ssn: Annotated[bool | None, typer.Option(
        "--time-to-ssn/--no-time-to-ssn",
        help="Run the time-to-SSN records (default: unless --quick).")] = None,
) -> None:
    """TD3 updates/s (stacked engine against SB3's update and SB3's Adam) and samples/s (one
    thread), the paper budget's projected wall time (against SB3's update and one
    environment), and wall time to reach SSN 10 (ES) for the shipped recipe and for plain TD3
    (up to 30 min each)."""
    from auvlab.rl.bench import bench_train

    _emit(bench_train(quick=quick, time_to_ssn=time_to_ssn), as_json, "auvlab bench train")


# --------------------------------------------------------------------------------------------
# auvlab tune
# --------------------------------------------------------------------------------------------
@app.command("tune")
@cli_errors
def tune_cmd(
    out: Annotated[Path, typer.Option("--out", help="Run folder")] = Path("runs/tune"),
    task: Annotated[
        str, typer.Option(help="data-collection | target-tracking")
    ] = "data-collection",
    sea: Annotated[str, typer.Option(help="calm | es | ves")] = "es",
    advisor: Annotated[
        str, typer.Option(help="heuristic (not an LLM) | openai | optuna")
    ] = "heuristic",
    controller: Annotated[
        str, typer.Option(help="s-surface | pid | pvs: whose gains are tuned")
    ] = "s-surface",
    model: Annotated[
        str | None, typer.Option(help="Text model (Log Analyzer, Selector, Parser)")
    ] = None,
    vision_model: Annotated[
        str | None, typer.Option("--vision-model", help="Vision model (Parameter Tracking)")
    ] = None,
    base_url: Annotated[
        str | None, typer.Option("--base-url", help="OpenAI-compatible endpoint")
    ] = None,
    api_key_env: Annotated[
        str | None, typer.Option("--api-key-env", help="Variable holding the API key")
    ] = None,
    iterations: Annotated[
        int | None, typer.Option(help="Max controller-constrained iterations")
    ] = None,
    train_steps: Annotated[
        int | None, typer.Option("--train-steps", help="Training steps per iteration")
    ] = None,
    preferences: Annotated[
        Path | None, typer.Option(help="Requirements/preferences TOML")
    ] = None,
    under_regulated: Annotated[
        bool,
        typer.Option("--under-regulated/--defaults", help="Start from Fig. 3's yaw ζ = (0.1, 1)"),
    ] = True,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out")] = False,
) -> None:
    """LLM-enhanced joint tuning of reward weights λ and controller gains ζ (paper Sec. III-C)."""
    from auvlab.config import validate
    from auvlab.experiments.tune import UNDER_REGULATED, run_tune
    from auvlab.tuning.config import TuneConfig

    over = {"advisor": advisor, "model": model, "vision_model": vision_model,
            "base_url": base_url, "api_key_env": api_key_env, "iterations": iterations,
            "train_steps": train_steps}
    cfg = validate(TuneConfig, {k: v for k, v in over.items() if v is not None}, prefix="tune")
    initial = UNDER_REGULATED if under_regulated and controller == "s-surface" else None
    res = run_tune(task, sea, cfg.advisor, out, config=cfg, controller=controller,
                   initial=initial, preferences=preferences, resume=resume)
    typer.echo(json.dumps({"out": str(res.out_dir), "stop_reason": res.stop_reason,
                           "iterations": len(res.records), "best_iteration": res.best_iteration,
                           "params": res.params}, indent=2))


# --------------------------------------------------------------------------------------------
# auvlab reproduce
# --------------------------------------------------------------------------------------------
@app.command("reproduce")
@cli_errors
def reproduce_cmd(
    out: Annotated[
        Path, typer.Option("--out", help="Output folder (rerun to resume)")
    ] = Path("reproduce"),
    quick: Annotated[
        bool,
        typer.Option("--quick/--full", help="--quick: shipped policies, small counts (default); "
                     "--full: retrain everything with the paper's budget"),
    ] = True,
    seed: Annotated[int, typer.Option(help="Evaluation seed (episode i uses seed + i)")] = 1000,
) -> None:
    """Reproduce Table II, Figs. 3-6, the 3D views and a report into OUT (resumable)."""
    from auvlab.experiments.reproduce import ProgressEvent, reproduce

    mode = "quick" if quick else "full"

    def show(e: ProgressEvent) -> None:
        head = f"[{e.index}/{e.total}] {e.stage}"
        if e.status == "start":
            typer.echo(f"{head} ...", err=True)
        elif e.status == "info":
            typer.echo(f"{head}: {e.detail}", err=True)
        elif e.status == "skip":
            typer.echo(f"{head}: done earlier ({e.wall_s:.0f} s), skipped", err=True)
        else:
            typer.echo(f"{head}: done in {e.wall_s:.1f} s", err=True)

    cmd = f"auvlab reproduce --{mode} --out {out}" + (f" --seed {seed}" if seed != 1000 else "")
    res = reproduce(out, mode=mode, progress=show, seed=seed, command=cmd)
    typer.echo(str(res.out / "report.md"))


# --------------------------------------------------------------------------------------------
# auvlab render
# --------------------------------------------------------------------------------------------
@app.command("render")
@cli_errors
def render_cmd(
    run: Annotated[Path, typer.Argument(help="Episode .npz, or a run folder holding episode.npz.")],
    fmt: Annotated[str, typer.Option("--format", "-f", help="html | png | gif | mp4")] = "html",
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Output file (default: beside the record).")
    ] = None,
) -> None:
    """Render a recorded episode: interactive 3D HTML, Fig. 6-style PNG, GIF or MP4 (ffmpeg)."""
    from auvlab.viz.render import render

    typer.echo(str(render(run, fmt, out)))


def main() -> None:
    """Entry point of the ``auvlab`` console script and ``python -m auvlab``."""
    try:
        app()
    except AuvlabError as exc:  # errors raised outside a decorated command
        typer.echo(f"auvlab: error: {exc}", err=True)
        sys.exit(2)
