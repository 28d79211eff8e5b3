"""The reproduction report: ``report.md`` and ``report.html`` in a reproduce folder.

:func:`write_report` reads what the stages of :func:`auvlab.experiments.reproduce.reproduce`
left in the folder (``reproduce.json``, the stage markers, ``table2/``, ``tracking/``,
``tune/``, ``figures/``, ``views/``) and writes one Markdown document: what was run (command,
versions, seeds, budget, policies, configs), Table II beside the paper's with the orderings the
paper claims checked, the tracking experiment, the tuning run, the figures, the 3D views, the
wall time per stage, and a discussion of where auvlab's numbers differ from the paper's, with the
measured reasons the folder holds. ``report.html`` is the same text through the ``markdown``
package (tables extension) in a plain page whose links and images are relative to the folder.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["write_report", "report_markdown", "markdown_to_html"]

_CTRL = {"ideal": "Ideal", "s-surface": "S-Surface", "pid": "PID", "pvs": "PVS"}


def _read(p: Path) -> Any:
    return json.loads(p.read_text()) if p.is_file() else None


def _marker(out: Path, stage: str) -> dict[str, Any] | None:
    doc = _read(out / stage / ".done.json")
    return doc if isinstance(doc, dict) else None


def _f(v: Any, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}g}"
    return str(v)


def write_report(out: str | Path, *, command: str = "", stages: Sequence[str] = ()
                 ) -> tuple[Path, Path]:
    """Write ``out/report.md`` and ``out/report.html``.

    Args:
        out: the reproduce folder.
        command: the command that produced it (recorded verbatim).
        stages: the stage names, in order (for the wall-time table).

    Returns:
        (report.md path, report.html path).
    """
    from auvlab.rl.evaluate import atomic_write_text

    o = Path(out)
    md = report_markdown(o, command=command, stages=stages)
    p_md = atomic_write_text(o / "report.md", md)
    p_html = atomic_write_text(o / "report.html", markdown_to_html(md, "auvlab reproduction"))
    return p_md, p_html


def markdown_to_html(md: str, title: str) -> str:
    """A self-contained HTML page of ``md`` (Python-Markdown with tables and fenced code)."""
    import markdown

    body = markdown.markdown(md, extensions=["tables", "fenced_code"], output_format="html")
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{html.escape(title)}</title>\n<style>\n"
        "body{font-family:system-ui,sans-serif;max-width:72rem;margin:2rem auto;padding:0 1rem;"
        "line-height:1.45;color:#222}\n"
        "table{border-collapse:collapse;margin:1rem 0;font-size:0.85rem}\n"
        "th,td{border:1px solid #bbb;padding:0.25rem 0.5rem;text-align:left;vertical-align:top}\n"
        "th{background:#f0f0f0}\nimg{max-width:100%;border:1px solid #ddd}\n"
        "code,pre{background:#f6f6f6}\npre{padding:0.5rem;overflow-x:auto}\n"
        "</style>\n</head>\n<body>\n" + body + "\n</body>\n</html>\n"
    )


def report_markdown(out: Path, *, command: str = "", stages: Sequence[str] = ()) -> str:
    """The report's Markdown text (see the module docstring)."""
    settings = _read(out / "reproduce.json") or {}
    sources = _read(out / "policies" / "sources.json") or {}
    rows = _read(out / "table2" / "table2.json") or []
    checks = _read(out / "table2" / "orderings.json") or {}
    tracking = _read(out / "tracking" / "tracking.json")
    tune_dir = _tune_dir(out)
    parts = [
        "# auvlab: reproduction of “Never too Prim to Swim” (IROS 2025)\n",
        _what_was_run(out, command, settings, sources, tune_dir),
        _wall_times(out, stages),
        _table2(rows, checks),
        _tracking(tracking),
        _tuning(tune_dir, out),
        _figures(out),
        _views(out),
        _discussion(settings, sources, rows, checks, tracking, tune_dir, out),
    ]
    return "\n".join(p for p in parts if p) + "\n"


def _tune_dir(out: Path) -> Path | None:
    run = (_marker(out, "tune") or {}).get("run")
    if run is None:
        p = out / "tune" / "run"
        return p if (p / "iterations.jsonl").is_file() else None
    p = Path(run)
    return p if p.is_absolute() else out / p


def _rel(p: Path, out: Path) -> str:
    try:
        return str(p.resolve().relative_to(out.resolve()))
    except ValueError:
        return str(p)


def _what_was_run(out: Path, command: str, settings: Mapping[str, Any],
                  sources: Mapping[str, Any], tune_dir: Path | None) -> str:
    from auvlab.rl.train import versions

    b = settings.get("budget", {})
    lines = ["## What was run", "", "```", command or "(command not recorded)", "```", "",
             f"Mode **{settings.get('mode', '?')}**, budget **{b.get('name', '?')}**, seed "
             f"**{settings.get('seed', '?')}** (Table II episode i uses seed + i in every row; "
             "the tracking experiment, the tuning run and the Fig. 3 wave field use the seed "
             "itself).", "", "### Versions", "", "| package | version |", "|---|---|"]
    try:
        import matplotlib
        import plotly

        vers = {**versions(), "matplotlib": matplotlib.__version__, "plotly": plotly.__version__}
    except ImportError:  # pragma: no cover - declared dependencies
        vers = versions()
    lines += [f"| {k} | {v} |" for k, v in vers.items()]
    lines += ["", "### Budget", "", "| setting | value |", "|---|---|"]
    lines += [f"| {k} | {_f(v)} |" for k, v in b.items() if k != "name"]
    lines += ["", "### Policies", "", "| row | policy | label | trained with |",
              "|---|---|---|---|"]
    for key, s in sources.items():
        p = Path(s["policy"])
        shown = _rel(p, out) if p.exists() else s["policy"]
        lines.append(f"| {key} | `{shown}` | {s['label']} | {_trained_with(s)} |")
    if tune_dir is not None:
        run = _read(tune_dir / "run.json") or {}
        cfg = run.get("config", {})
        keep = ("advisor", "iterations", "ideal_iterations", "train_steps", "patience", "seed")
        if cfg:
            lines += ["", "### Tuning run config", "", "| setting | value |", "|---|---|"]
            lines += [f"| {k} | {_f(cfg.get(k))} |" for k in keep if k in cfg]
    return "\n".join(lines) + "\n"


def _trained_with(source: Mapping[str, Any]) -> str:
    """Profile and steps of a policy: from its run folder's config.toml or the manifest."""
    p = Path(source["policy"])
    if p.is_dir() and (p / "config.toml").is_file():
        import tomllib

        cfg = tomllib.loads((p / "config.toml").read_text())
        return f"profile {cfg.get('profile')}, {cfg.get('steps')} steps, seed {cfg.get('seed')}"
    try:
        from auvlab.rl.zoo import read_manifest

        for e in read_manifest(source.get("manifest")).policies:
            if e.name == str(source["policy"]):
                warm = " + scripted-guidance warm-up" if e.config.get("warmup") == "scripted" \
                    else ""
                return f"profile {e.config.get('profile')}{warm}, {e.steps} steps, seed {e.seed}"
    except Exception:  # noqa: BLE001 - the report must not fail on a bad manifest
        return "unknown"
    return "unknown"


def _wall_times(out: Path, stages: Sequence[str]) -> str:
    lines = ["## Wall time per stage", "", "| stage | wall time (s) |", "|---|---|"]
    total = 0.0
    for s in stages:
        m = _marker(out, s)
        if s == "report":
            lines.append("| report | (this document) |")
            continue
        w = None if m is None else float(m.get("wall_s", 0.0))
        total += w or 0.0
        lines.append(f"| {s} | {'not run' if w is None else f'{w:.1f}'} |")
    lines.append(f"| **total** | **{total:.1f}** |")
    lines += ["", "Wall times are those of the run that finished each stage (a rerun that "
              "skips a finished stage keeps its time)."]
    return "\n".join(lines) + "\n"


def _table2(rows: Sequence[Mapping[str, Any]], checks: Mapping[str, Any]) -> str:
    from auvlab.experiments.table2 import paper_table2, table2_markdown

    if not rows:
        return "## Table II\n\nThe table2 stage has not run.\n"
    return table2_markdown(rows, paper_table2(), checks)


def _tracking(doc: Mapping[str, Any] | None) -> str:
    if not doc:
        return "## Tracking experiment (Figs. 4-5)\n\nThe tracking stage has not run.\n"
    m = doc["metrics"]
    seas = [s for s in ("calm", "es", "ves") if any(s in m[c] for c in m)]
    lines = ["## Tracking experiment (Fig. 5)", "",
             f"Every controller tracks the same depth and heading references "
             f"({doc['settings']['duration']:g} s, seed {doc['settings']['seed']}); one sea "
             "realisation per sea state, the same for every controller. RMSE of depth (m) and "
             "yaw (deg):", "",
             "| controller | gains | " + " | ".join(f"{s.upper()} depth | {s.upper()} yaw"
                                                   for s in seas) + " |",
             "|---|---|" + "---|---|" * len(seas)]
    for c in m:
        cells = " | ".join(f"{_f((m[c].get(s) or {}).get('depth', {}).get('rmse'))} | "
                           f"{_f((m[c].get(s) or {}).get('yaw', {}).get('rmse'))}" for s in seas)
        lines.append(f"| {_CTRL.get(c, c)} | {doc['labels'].get(c, '')} | {cells} |")
    ws = doc["settings"].get("water_speed_max", {})
    lines += ["", "Largest horizontal water speed met: " + ", ".join(
        f"{s.upper()} {v:.2f} m/s" for s, v in ws.items()) + " (paper Fig. 5: 2.1 and 4.2 m/s).",
        "", f"Paper's claim: {doc.get('paper_claim', '')}."]
    for s, r in doc.get("ranking", {}).items():
        verdict = {True: "matches", False: "**does not match**", None: "undetermined"}[
            r.get("matches_paper")]
        lines.append(f"- {s.upper()}: depth-RMSE ranking {' < '.join(r['ranking'])}: "
                     f"{verdict} the paper.")
    return "\n".join(lines) + "\n"


def _tuning(tune_dir: Path | None, out: Path) -> str:
    if tune_dir is None:
        return "## Tuning run (Figs. 3-4)\n\nThe tune stage has not run.\n"
    recs = [json.loads(x) for x in (tune_dir / "iterations.jsonl").read_text().splitlines()
            if x.strip()]
    summary = _read(tune_dir / "summary.json") or {}
    is_llm = any(r.get("is_llm") for r in recs)
    advisor = recs[-1].get("advisor", "?") if recs else "?"
    stop = summary.get("stop_reason") or (recs[-1].get("stop") if recs else None) or "–"
    lines = ["## Tuning run (Figs. 3-4)", "",
             f"Run folder `{_rel(tune_dir, out)}`, advisor **{advisor}** "
             f"({'an LLM' if is_llm else 'a deterministic rule-based expert, not an LLM'}). "
             f"{len(recs)} iteration(s); stop reason: {stop}.",
             "", "| iteration | stage | ζ | λ | utility | decision |", "|---|---|---|---|---|---|"]
    for r in recs:
        z = ", ".join(f"{k}={_f(v)}" for k, v in r["params"].get("zeta", {}).items())
        lam = ", ".join(f"{k}={_f(v)}" for k, v in r["params"].get("lambda", {}).items())
        lines.append(f"| {r['iteration']} | {r.get('stage', '')} | {z} | {lam} | "
                     f"{_f(r.get('utility'))} | {r.get('decision', {}).get('text', '')} |")
    return "\n".join(lines) + "\n"


_FIGS = (
    ("fig3.png", "Fig. 3: ζ and λ per tuning iteration, 2-D trajectories over the wave field"),
    ("fig4.png", "Fig. 4: S-surface tracking during the optimisation"),
    ("fig5.png", "Fig. 5: three controllers under ES and VES"),
    ("fig6.png", "Fig. 6: two AUVs in data collection and target tracking (3D)"),
)


def _figures(out: Path) -> str:
    lines = ["## Figures", ""]
    for name, cap in _FIGS:
        p = out / "figures" / name
        lines += [f"### {cap}", "", f"![{cap}](figures/{name})" if p.is_file()
                  else "(not produced)", ""]
    return "\n".join(lines)


def _views(out: Path) -> str:
    d = out / "views"
    files = sorted(p.name for p in d.glob("*") if p.suffix in (".html", ".gif", ".mp4"))
    if not files:
        return "## 3D views\n\nThe views stage has not run.\n"
    lines = ["## 3D views", "", "Interactive plotly pages (seabed, trajectories, sensor nodes, "
             "obstacles, target, USV, wave surface; time slider) and animations of the recorded "
             "evaluation episodes (data collection: S-Surface under ES; target tracking: "
             "S-Surface under ES):", ""]
    lines += [f"- [{f}](views/{f})" for f in files]
    if not any(f.endswith(".mp4") for f in files):
        lines.append("- no MP4: ffmpeg was not on PATH (GIFs need only pillow)")
    gifs = [f for f in files if f.endswith(".gif")]
    lines += ["", *(f"![{g}](views/{g})" for g in gifs)]
    return "\n".join(lines) + "\n"


def _row(rows: Sequence[Mapping[str, Any]], c: str, s: str) -> Mapping[str, Any] | None:
    return next((r for r in rows if r["controller"] == c and r["sea"] == s), None)


def _shipped_notes(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Discussion bullets on how the shipped policies were trained and what that does to DT."""
    lines = ["- **How the shipped policies were trained.** Not with the paper's plain TD3, which "
             "served no nodes at the affordable budget: the replay buffer is seeded with "
             "demonstrations from a scripted guidance policy (`auvlab.rl.scripted`), the actor "
             "is behaviour-cloned on them, then trained with TD3+BC; the best periodic "
             "evaluation is shipped (README, \"Shipped policies\"). Every row is trained the "
             "same way."]
    ss = _row(rows, "s-surface", "es")
    if ss is not None and float(ss.get("dt_mean", 0.0)) > 100.0:
        lines.append("- **Danger time far above the paper's.** The learned policies descend "
                     "below 10 m altitude toward the seabed nodes (the waypoint term rewards "
                     "closing the 3-D distance to a node on the seabed, and the depth-band weight "
                     "does not outweigh it), where the scripted guidance they were seeded with "
                     "stays above; the reward weights were not tuned for the shipped policies.")
    return lines


def _discussion(settings: Mapping[str, Any], sources: Mapping[str, Any],
                rows: Sequence[Mapping[str, Any]], checks: Mapping[str, Any],
                tracking: Mapping[str, Any] | None, tune_dir: Path | None, out: Path) -> str:
    from auvlab.experiments.table2 import METRICS, ROWS, paper_table2

    lines = ["## Discussion: where auvlab differs from the paper, and why", ""]
    labels = {s.get("label") for s in sources.values()}
    if any(str(lb).startswith("untrained") for lb in labels):
        lines += ["- **The policies are untrained (test budget).** Every Table II row comes from "
                  "a policy that took a few uniform-random steps and no gradient update, with "
                  f"{settings.get('budget', {}).get('episode_s')} s episodes: these numbers "
                  "check that the pipeline runs end to end and say nothing about the "
                  "controllers. Run `auvlab reproduce --quick` (shipped policies) or `--full`."]
    paper = paper_table2()
    outside: list[str] = []
    for c, s in ROWS:
        r, p = _row(rows, c, s), _row(paper, c, s)
        if r is None or p is None:
            continue
        for m in METRICS:
            d = r[f"{m}_mean"] - p[f"{m}_mean"]
            band = max(p[f"{m}_std"], 1e-9)
            if abs(d) > band:
                outside.append(f"{_CTRL[c]} {s.upper()} {m.upper()} "
                               f"({r[f'{m}_mean']:.1f} vs {p[f'{m}_mean']:.1f})")
    if rows:
        n = int(rows[0].get("episodes", 0))
        lines.append(f"- **Table II means outside the paper's ±1 std band:** "
                     f"{len(outside)} of {len(ROWS) * len(METRICS)} cells"
                     + (": " + "; ".join(outside) if outside else "") + ".")
        ss = _row(rows, "s-surface", "es")
        if ss is not None and n > 0:
            lines.append(f"- **Sampling error.** {n} episode(s) per row: the standard error of "
                         f"a row's mean SSN is std/√n, e.g. S-Surface ES "
                         f"{ss['ssn_std'] / math.sqrt(n):.1f} nodes; the paper does not state "
                         "its episode count, and auvlab's std is the population std over its "
                         "episodes.")
    failing = [c for c in checks.get("auvlab", []) if c.get("holds") is False]
    undetermined = [c for c in checks.get("auvlab", []) if c.get("holds") is None]
    if failing:
        lines.append("- **Claims that fail on auvlab's numbers:** " + "; ".join(
            f"{c['claim']} ({', '.join(f'{k} = {_f(v)}' for k, v in c['values'].items())})"
            for c in failing) + ".")
    if undetermined:
        lines.append("- **Claims that cannot be decided** (a value is missing or a ratio is "
                     "undefined, e.g. an Ideal SSN of 0): " + "; ".join(c["id"] for c in
                                                                    undetermined) + ".")
    paper_fail = [c["id"] for c in checks.get("paper", []) if c.get("holds") is False]
    if paper_fail:
        lines.append("- auvlab's reading of these claims fails even on the paper's own numbers: "
                     + ", ".join(paper_fail) + " (the test is then too strict).")
    if tracking:
        lines += _tracking_reasons(tracking)
    if tune_dir is not None:
        recs = [json.loads(x) for x in (tune_dir / "iterations.jsonl").read_text().splitlines()
                if x.strip()]
        if not any(r.get("is_llm") for r in recs):
            lines.append("- **The tuning run used the heuristic advisor, not an LLM** (the paper "
                         "used GPT-4o and DeepSeek-V3, whose prompts were never published). "
                         f"It ran {len(recs)} iteration(s) on this budget; Fig. 3 shows its "
                         "decisions, not the paper's.")
    if "shipped" in labels:
        lines += _shipped_notes(rows)
    lines += ["- **Ideal row.** The paper's Ideal has no sea state; auvlab's is the Ideal policy "
              "(kinematic, within the speed and turn limits) evaluated under ES.",
              "- **What is the same.** The metrics follow the paper's definitions (SSN: "
              "services per episode; EC: the speed-based power model "
              "P(V) = ½·0.7·60·V³/η(V) + 15 W, in W; DT: time closer than 10 m to the seabed, "
              "in s), and every row "
              "uses the same seeds, so rows differ only by controller and sea state."]
    return "\n".join(lines) + "\n"


def _tracking_reasons(doc: Mapping[str, Any]) -> list[str]:
    m = doc["metrics"]
    out: list[str] = []

    def rmse(c: str, s: str, ch: str) -> float | None:
        v = ((m.get(c) or {}).get(s) or {}).get(ch, {}).get("rmse")
        return None if v is None else float(v)

    for s in ("es", "ves"):
        ss, pid, pvs = (rmse(c, s, "depth") for c in ("s-surface", "pid", "pvs"))
        if ss is None or pid is None:
            continue
        if pid < ss:
            out.append(
                f"- **Measured reason ({s.upper()}): PID tracks depth better than S-Surface in "
                f"auvlab** (depth RMSE {pid:.3f} m vs {ss:.3f} m in the tracking experiment, "
                f"gains {doc['labels'].get('pid', '')} vs {doc['labels'].get('s-surface', '')}). "
                "The paper ranks S-Surface first. This is a known current result of auvlab "
                "(the gains are the registered defaults, not LLM-tuned per controller as in "
                "the paper), and since DT measures depth control it predicts PID's DT at or "
                "below S-Surface's in Table II, against the paper's VES claim.")
        else:
            out.append(f"- {s.upper()}: S-Surface tracks depth at least as well as PID "
                       f"({ss:.3f} m vs {pid:.3f} m), as the paper reports.")
        if pvs is not None and pvs > 2 * max(ss, pid):
            out.append(f"- {s.upper()}: PVS's depth RMSE ({pvs:.2f} m) is far above the others', "
                       "consistent with the paper's PVS depth failure (its PI depth loop).")
        elif pvs is not None:
            out.append(f"- **{s.upper()}: PVS does not fail in the tracking experiment** (depth "
                       f"RMSE {pvs:.3f} m vs S-Surface {ss:.3f} m and PID {pid:.3f} m), unlike "
                       "the paper's PVS (Sec. IV-B).")
    ws = doc.get("settings", {}).get("water_speed_max", {})
    for s, paper in (("es", 2.1), ("ves", 4.2)):
        v = ws.get(s)
        if v is not None and abs(v - paper) > 0.25 * paper:
            out.append(f"- **{s.upper()} water speed.** The tracking run met at most {v:.2f} m/s "
                       f"against the paper's {paper} m/s peak (Fig. 5), over "
                       f"{doc['settings']['duration']:g} s of one realisation: the disturbances "
                       f"in this run are {'weaker' if v < paper else 'stronger'} than the "
                       "paper's.")
    return out
