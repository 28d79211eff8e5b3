"""Table II of the paper: SSN, EC and DT of every controller under ES and VES (data collection).

:func:`run_table2` evaluates one policy per row (Ideal; S-surface, PID and PVS under ES and
VES) with :func:`auvlab.rl.evaluate.evaluate` over ``episodes`` episodes, episode i from seed
``seed + i`` (the same seeds for every row), and writes

- ``table2.json``: a list of rows, each with ``controller``, ``sea``, ``ssn_mean``, ``ssn_std``,
  ``ec_mean``, ``ec_std``, ``dt_mean``, ``dt_std`` (population std over the episodes), plus
  ``episodes``, ``seed``, ``policy`` and ``label`` (where the policy came from);
- ``orderings.json``: the claims the paper's text makes about Table II, each checked on these
  numbers and on the paper's own (:func:`check_orderings`); a claim is *reported* as holding or
  failing, never assumed;
- ``table2.md``: both tables side by side with the differences, and the orderings;
- ``eval/<controller>-<sea>/``: each row's ``metrics.json`` and its first episode's record.

The paper's numbers are ``auvlab/data/paper/table2.json`` (:func:`paper_table2`), transcribed
from the paper's LaTeX source.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from auvlab.errors import AuvlabError

__all__ = [
    "TASK",
    "ROWS",
    "COLUMNS",
    "METRICS",
    "PolicySource",
    "paper_table2",
    "row_key",
    "shipped_sources",
    "missing_shipped",
    "require_shipped",
    "run_table2",
    "check_orderings",
    "table2_markdown",
]

TASK = "data-collection"

#: (controller, sea) of every row, in the paper's order. The paper's Ideal row has no sea
#: state; auvlab's Ideal policy is the one trained and evaluated under ES.
ROWS: tuple[tuple[str, str], ...] = (
    ("ideal", "es"),
    ("s-surface", "es"), ("s-surface", "ves"),
    ("pid", "es"), ("pid", "ves"),
    ("pvs", "es"), ("pvs", "ves"),
)
#: Metrics of the table: name -> (paper heading, unit, higher is better).
METRICS: dict[str, tuple[str, str, bool]] = {
    "ssn": ("SSN", "", True),
    "ec": ("EC", "W", False),
    "dt": ("DT", "s", False),
}
COLUMNS: tuple[str, ...] = ("controller", "sea", *(f"{m}_{s}" for m in METRICS
                                                   for s in ("mean", "std")))
_NAMES = {"ideal": "Ideal", "s-surface": "S-Surface", "pid": "PID", "pvs": "PVS"}


@dataclass(frozen=True, slots=True)
class PolicySource:
    """Where one row's policy comes from.

    Attributes:
        policy: what :func:`~auvlab.rl.evaluate.evaluate` loads: a shipped name or a run folder.
        label: how the report names it (``"shipped"``, ``"retrained (paper profile)"``,
            ``"untrained (test budget)"``).
        manifest: manifest file for a shipped name (None: the packaged one).
    """

    policy: str | Path
    label: str = "shipped"
    manifest: str | Path | None = None


def paper_table2() -> list[dict[str, Any]]:
    """The paper's Table II rows (same keys as ``table2.json``)."""
    text = resources.files("auvlab").joinpath("data/paper/table2.json").read_text()
    return list(json.loads(text)["rows"])


def row_key(controller: str, sea: str) -> str:
    """``<controller>-<sea>`` (the row's folder name)."""
    return f"{controller}-{sea}"


def shipped_sources(manifest: str | Path | None = None) -> dict[tuple[str, str], PolicySource]:
    """Every row's shipped policy, ``data-collection-<controller>-<sea>``."""
    return {(c, s): PolicySource(f"{TASK}-{c}-{s}", "shipped", manifest) for c, s in ROWS}


def missing_shipped(names: Sequence[str], manifest: str | Path | None = None) -> list[str]:
    """The names among ``names`` that the manifest lacks or whose policy file is absent."""
    from auvlab.rl.zoo import default_manifest_path, read_manifest

    mpath = Path(manifest) if manifest is not None else default_manifest_path()
    entries = {e.name: e for e in read_manifest(manifest).policies}
    return [n for n in names if n not in entries or not (mpath.parent / entries[n].file).is_file()]


def require_shipped(names: Sequence[str], manifest: str | Path | None = None) -> None:
    """Raise unless every named shipped policy is present.

    Raises:
        AuvlabError: names the missing policies and the command that trains them.
    """
    missing = missing_shipped(names, manifest)
    if missing:
        raise AuvlabError(
            f"shipped policies missing: {', '.join(missing)}; train them with "
            f"`auvlab train-shipped {' '.join(missing)}` (writes src/auvlab/data/policies), "
            "or run `auvlab reproduce --full`, which retrains everything"
        )


def run_table2(
    out_dir: str | Path,
    sources: Mapping[tuple[str, str], PolicySource] | None = None,
    *,
    episodes: int = 10,
    seed: int = 1000,
    episode_s: float | None = None,
    on_row: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate every row and write ``table2.json``, ``orderings.json`` and ``table2.md``.

    Args:
        out_dir: output folder (created).
        sources: (controller, sea) -> policy (default: the shipped ones, which must exist).
        episodes: episodes per row; episode i from seed ``seed + i`` in every row.
        seed: evaluation seed.
        episode_s: episode length [s] (None: the task's 1000 s).
        on_row: called with each row's key before it is evaluated (progress).

    Returns:
        The rows (as written to ``table2.json``).

    Raises:
        AuvlabError: a shipped policy is missing (the message gives the training command).
    """
    from auvlab.rl.evaluate import atomic_write_text, evaluate

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if sources is None:
        sources = shipped_sources()
    shipped = [str(s.policy) for s in sources.values() if s.label == "shipped"]
    if shipped:
        require_shipped(shipped, next(iter(sources.values())).manifest)
    rows: list[dict[str, Any]] = []
    for c, s in ROWS:
        src = sources[(c, s)]
        if on_row is not None:
            on_row(row_key(c, s))
        over = {"episode_s": episode_s} if episode_s is not None else {}
        doc = evaluate(src.policy, controller=c, sea=s, episodes=episodes, seed=seed,
                       out_dir=out / "eval" / row_key(c, s), env_overrides=over,
                       manifest=src.manifest)
        row: dict[str, Any] = {"controller": c, "sea": s}
        for m in METRICS:
            row[f"{m}_mean"] = float(doc["mean"][m])
            row[f"{m}_std"] = float(doc["std"][m])
        row.update(episodes=episodes, seed=seed, policy=str(src.policy), label=src.label,
                   episode_s=episode_s)
        rows.append(row)
    checks = {"auvlab": check_orderings(rows), "paper": check_orderings(paper_table2())}
    atomic_write_text(out / "table2.json", json.dumps(rows, indent=2) + "\n")
    atomic_write_text(out / "orderings.json", json.dumps(checks, indent=2) + "\n")
    atomic_write_text(out / "table2.md", table2_markdown(rows, paper_table2(), checks))
    return rows


# --------------------------------------------------------------------------------------------
# The paper's claims about Table II (Sec. IV-B, the paragraph before the table)
# --------------------------------------------------------------------------------------------
#: How "close", "much larger" and "degrades more" are read (stated, so a reader can disagree).
CLOSE_TO_IDEAL = 0.85  # S-surface SSN >= 85 % of Ideal's (paper: 14.0 / 15.7 = 89 %)
MUCH_LARGER = 2.0      # DT at least 2x the others' largest, and at least DT_MARGIN more
DT_MARGIN = 10.0       # [s]


def _get(rows: Sequence[Mapping[str, Any]], c: str, s: str, k: str) -> float | None:
    for r in rows:
        if r["controller"] == c and r["sea"] == s:
            v = r.get(k)
            return float(v) if v is not None and math.isfinite(float(v)) else None
    return None


def _claim(cid: str, text: str, test: str, values: dict[str, float | None],
           fn: Callable[..., bool]) -> dict[str, Any]:
    ok = None if any(v is None for v in values.values()) else bool(fn(**values))
    return {"id": cid, "claim": text, "test": test, "values": values, "holds": ok}


def check_orderings(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Check the paper's claims about Table II on ``rows``.

    Each claim is ``{"id", "claim" (the paper's words), "test" (how auvlab reads it),
    "values", "holds"}``; ``holds`` is True, False, or None where a value is missing or the
    test is undefined (e.g. a ratio over an Ideal SSN of 0).
    """
    def g(c: str, s: str, k: str) -> float | None:
        return _get(rows, c, s, k)

    def drop(c: str) -> float | None:
        es, ves = g(c, "es", "ssn_mean"), g(c, "ves", "ssn_mean")
        if es is None or ves is None or es <= 0:
            return None
        return (es - ves) / es

    ideal = g("ideal", "es", "ssn_mean")
    ratio = None if ideal is None or ideal <= 0 or g("s-surface", "es", "ssn_mean") is None \
        else g("s-surface", "es", "ssn_mean") / ideal  # type: ignore[operator]
    out = [
        _claim("es_s_surface_close_to_ideal",
               "ES: the S-Surface controller achieves performance close to the ideal setting",
               f"SSN(S-Surface, ES) >= {CLOSE_TO_IDEAL:.0%} of SSN(Ideal), and "
               "DT(S-Surface, ES) <= DT(Ideal) + 10 s",
               {"ssn_ratio": ratio, "dt_s_surface": g("s-surface", "es", "dt_mean"),
                "dt_ideal": g("ideal", "es", "dt_mean")},
               lambda ssn_ratio, dt_s_surface, dt_ideal:
               ssn_ratio >= CLOSE_TO_IDEAL and dt_s_surface <= dt_ideal + DT_MARGIN),
        _claim("es_pvs_longer_danger_time",
               "ES: the PVS exhibits significantly longer danger time due to poor depth control",
               f"DT(PVS, ES) >= {MUCH_LARGER:g} x max(DT(S-Surface), DT(PID)) + "
               f"{DT_MARGIN:g} s",
               {"dt_pvs": g("pvs", "es", "dt_mean"), "dt_s_surface": g("s-surface", "es",
                                                                       "dt_mean"),
                "dt_pid": g("pid", "es", "dt_mean")},
               lambda dt_pvs, dt_s_surface, dt_pid:
               dt_pvs >= MUCH_LARGER * max(dt_s_surface, dt_pid) + DT_MARGIN),
        _claim("ves_pid_degrades_more",
               "VES: the PID controller exhibits significantly greater performance degradation "
               "compared to the S-Surface controller",
               "relative SSN drop ES -> VES of PID > that of S-Surface, and "
               "DT(PID, VES) > DT(S-Surface, VES)",
               {"ssn_drop_pid": drop("pid"), "ssn_drop_s_surface": drop("s-surface"),
                "dt_pid": g("pid", "ves", "dt_mean"),
                "dt_s_surface": g("s-surface", "ves", "dt_mean")},
               lambda ssn_drop_pid, ssn_drop_s_surface, dt_pid, dt_s_surface:
               ssn_drop_pid > ssn_drop_s_surface and dt_pid > dt_s_surface),
        _claim("ves_pvs_fails",
               "VES: the PVS experiences serious control failure",
               f"under VES, PVS has the lowest SSN and DT >= {MUCH_LARGER:g} x "
               f"max(DT(S-Surface), DT(PID)) + {DT_MARGIN:g} s",
               {"ssn_pvs": g("pvs", "ves", "ssn_mean"),
                "ssn_best_other": _max(g("s-surface", "ves", "ssn_mean"),
                                       g("pid", "ves", "ssn_mean")),
                "dt_pvs": g("pvs", "ves", "dt_mean"),
                "dt_worst_other": _max(g("s-surface", "ves", "dt_mean"),
                                       g("pid", "ves", "dt_mean"))},
               lambda ssn_pvs, ssn_best_other, dt_pvs, dt_worst_other:
               ssn_pvs < ssn_best_other and dt_pvs >= MUCH_LARGER * dt_worst_other + DT_MARGIN),
    ]
    for sea in ("es", "ves"):
        order = ([("ideal", "es")] if sea == "es" else []) + [(c, sea) for c in
                                                              ("s-surface", "pid", "pvs")]
        vals = {row_key(c, s): g(c, s, "ssn_mean") for c, s in order}
        out.append(_claim(
            f"{sea}_ssn_order", f"{sea.upper()}: Table II's SSN order "
            + " >= ".join(_NAMES[c] for c, _ in order),
            "SSN means non-increasing in that order", vals,
            lambda **v: all(a >= b for a, b in zip(list(v.values()), list(v.values())[1:],
                                                   strict=False))))
    vals = {f"{c}-{s}": g(c, s, "ssn_mean") for c in ("s-surface", "pid", "pvs")
            for s in ("es", "ves")}
    out.append(_claim(
        "ssn_drops_es_to_ves", "Every controller serves fewer nodes under VES than under ES",
        "SSN(c, VES) < SSN(c, ES) for S-Surface, PID and PVS", vals,
        lambda **v: all(v[f"{c}-ves"] < v[f"{c}-es"] for c in ("s-surface", "pid", "pvs"))))
    return out


def _max(*xs: float | None) -> float | None:
    return None if any(x is None for x in xs) else max(xs)  # type: ignore[type-var]


# --------------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------------
def _pm(row: Mapping[str, Any] | None, m: str) -> str:
    if row is None:
        return "–"
    return f"{row[f'{m}_mean']:.1f} ± {row[f'{m}_std']:.1f}"


def _find(rows: Sequence[Mapping[str, Any]], c: str, s: str) -> Mapping[str, Any] | None:
    return next((r for r in rows if r["controller"] == c and r["sea"] == s), None)


def _verdict(holds: bool | None) -> str:
    return {True: "holds", False: "**fails**", None: "undetermined"}[holds]


def table2_markdown(rows: Sequence[Mapping[str, Any]], paper: Sequence[Mapping[str, Any]],
                    checks: Mapping[str, Sequence[Mapping[str, Any]]] | None = None) -> str:
    """Table II, auvlab beside the paper, with differences (auvlab − paper) and the orderings."""
    heads = " | ".join(f"{h}{f' ({u})' if u else ''} {'↑' if up else '↓'}"
                       for h, u, up in METRICS.values())
    lines = ["## Table II: data collection, auvlab beside the paper", "",
             "Each cell: mean ± std over the episodes (auvlab: population std). "
             "Δ = auvlab mean − paper mean.", "",
             f"| controller | sea | policy | {heads} | paper: {heads} | Δ SSN | Δ EC | Δ DT |",
             "|---|---|---|" + "---|" * (2 * len(METRICS) + 3)]
    for c, s in ROWS:
        r, p = _find(rows, c, s), _find(paper, c, s)
        ours = " | ".join(_pm(r, m) for m in METRICS)
        theirs = " | ".join(_pm(p, m) for m in METRICS)
        diff = " | ".join(
            f"{r[f'{m}_mean'] - p[f'{m}_mean']:+.1f}" if r is not None and p is not None else "–"
            for m in METRICS)
        sea = "–" if c == "ideal" else s.upper()
        label = r.get("label", "–") if r is not None else "missing"
        lines.append(f"| {_NAMES[c]} | {sea} | {label} | {ours} | {theirs} | {diff} |")
    if rows and "episodes" in rows[0]:
        r0 = rows[0]
        lines += ["", f"auvlab: {r0['episodes']} episodes per row, seeds {r0['seed']}…"
                  f"{r0['seed'] + r0['episodes'] - 1} (the same in every row), episode length "
                  f"{r0.get('episode_s') or 1000:g} s. The paper's Ideal row has no sea state; "
                  "auvlab's Ideal row is the Ideal policy under ES."]
    if checks:
        lines += ["", orderings_markdown(checks)]
    return "\n".join(lines) + "\n"


def orderings_markdown(checks: Mapping[str, Sequence[Mapping[str, Any]]]) -> str:
    """The claims, how each is read, and whether it holds on auvlab's and the paper's numbers."""
    ours = {c["id"]: c for c in checks.get("auvlab", [])}
    theirs = {c["id"]: c for c in checks.get("paper", [])}
    lines = ["### Orderings the paper claims", "",
             "| claim (paper) | test (auvlab's reading) | auvlab | paper's numbers | "
             "auvlab values |", "|---|---|---|---|---|"]
    for cid, c in ours.items():
        vals = ", ".join(f"{k} = {'–' if v is None else f'{v:.3g}'}"
                         for k, v in c["values"].items())
        p = theirs.get(cid)
        lines.append(f"| {c['claim']} | {c['test']} | {_verdict(c['holds'])} | "
                     f"{_verdict(p['holds']) if p else '–'} | {vals} |")
    n_fail = sum(1 for c in ours.values() if c["holds"] is False)
    n_none = sum(1 for c in ours.values() if c["holds"] is None)
    lines += ["", f"{sum(1 for c in ours.values() if c['holds'])} of {len(ours)} claims hold on "
              f"auvlab's numbers, {n_fail} fail, {n_none} undetermined. Each claim is also "
              "tested on the paper's own Table II, where auvlab's reading must hold."]
    return "\n".join(lines)
