"""The paper's Figs. 3-6 as PNGs, from the run folders that ``auvlab reproduce`` writes.

- :func:`fig3`: controller gains ζ and reward weights λ per iteration of a tuning run
  (``auvlab tune --advisor heuristic``), and each iteration's 2-D trajectories drawn over the
  wave field (horizontal water speed of the run's sea state at 10 m depth, t = 0);
- :func:`fig4`: the tracking the tuning loop ran during optimisation: each controlled
  iteration's tracking plot per channel, and its numeric features per iteration;
- :func:`fig5`: three controllers tracking the same references under ES and VES
  (:func:`auvlab.experiments.tracking.run_tracking`'s plots and ``tracking.json``);
- :func:`fig6`: two AUVs in data collection and in target tracking over the seabed
  (:func:`auvlab.viz.static.save_png` on recorded evaluation episodes).

Every figure is drawn with matplotlib's Agg canvas (no display, no pyplot state) and saved with
fixed PNG metadata (no version or date), so the same inputs give the same bytes with the same
library versions.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from auvlab.errors import DataFileError

__all__ = ["PNG_METADATA", "fig3", "fig4", "fig5", "fig6", "read_iterations", "wave_speed_grid"]

#: PNG text chunks: none (matplotlib would otherwise write its version).
PNG_METADATA: dict[str, Any] = {"Software": None}
_DPI = 110


def _save(fig: Figure, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, format="png", dpi=fig.dpi, metadata=PNG_METADATA)
    return p


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def read_iterations(run_dir: str | Path) -> list[dict[str, Any]]:
    """The records of ``run_dir/iterations.jsonl`` (a tuning run folder).

    Raises:
        DataFileError: the file is missing, empty or not JSON lines.
    """
    p = Path(run_dir) / "iterations.jsonl"
    if not p.is_file():
        raise DataFileError(str(p), "not a tuning run folder (no iterations.jsonl)")
    try:
        recs = [json.loads(line) for line in p.read_text().splitlines() if line.strip()]
    except json.JSONDecodeError as exc:
        raise DataFileError(str(p), f"not JSON lines ({exc})") from None
    if not recs:
        raise DataFileError(str(p), "no iteration records")
    return recs


def wave_speed_grid(sea: str = "es", seed: int = 0, extent: tuple[float, float] = (0.0, 200.0),
                    n: int = 60, depth: float = 10.0, water_depth: float = 45.0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horizontal water speed of one realised sea at ``depth`` and t = 0 on an n x n grid.

    Args:
        sea: sea preset.
        seed: seed of the realisation (phases, jitter).
        extent: (lo, hi) of both horizontal axes [m].
        n: grid points per axis.
        depth: depth of the evaluation plane [m].
        water_depth: reference water depth for the dispersion relation [m].

    Returns:
        (x (n,) north [m], y (n,) east [m], speed (n, n) [m/s] indexed [i_x, i_y]).
    """
    from auvlab.sim.sea.states import build_sea, sea_preset

    s = build_sea(sea_preset(sea), depth=water_depth, rng=np.random.default_rng(seed))
    x = np.linspace(extent[0], extent[1], n)
    y = np.linspace(extent[0], extent[1], n)
    X, Y = np.meshgrid(x, y, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, depth)])
    v = s.water_velocity(pos, 0.0)
    return x, y, np.hypot(v[:, 0], v[:, 1]).reshape(n, n)


def _short(name: str) -> str:
    return name.split(".", 1)[-1] if "." in name else name


def fig3(run_dir: str | Path, out_png: str | Path, *, sea: str = "es", seed: int = 0,
         max_panels: int = 6) -> Path:
    """Fig. 3: ζ and λ per iteration, and 2-D trajectories over the wave field.

    Args:
        run_dir: a tuning run folder (``iterations.jsonl``).
        out_png: destination PNG.
        sea: sea preset of the background wave field (the run's).
        seed: seed of the background realisation.
        max_panels: trajectory panels (the latest iterations that recorded trajectories).

    Returns:
        The PNG path.

    Raises:
        DataFileError: no iteration records.
    """
    recs = read_iterations(run_dir)
    with_traj = [r for r in recs if r.get("trajectories")][-max_panels:]
    ncols = max(2, len(with_traj))
    rows = 2 if with_traj else 1
    fig = _figure(3.0 * ncols, 3.2 * rows)
    grid = fig.add_gridspec(rows, ncols)
    half = ncols // 2
    its = [int(r["iteration"]) for r in recs]
    advisor = recs[-1].get("advisor", "?")
    llm = "an LLM" if recs[-1].get("is_llm") else "not an LLM"
    for ax, group, title in ((fig.add_subplot(grid[0, :half]), "zeta", "controller gains ζ"),
                             (fig.add_subplot(grid[0, half:]), "lambda", "reward weights λ")):
        names = sorted({k for r in recs for k in r.get("params", {}).get(group, {})})
        for name in names:
            ys = [r["params"].get(group, {}).get(name, math.nan) for r in recs]
            ax.plot(its, ys, marker="o", lw=1.2, label=_short(name) if group == "lambda"
                    else name)
        if group == "zeta":
            for r in recs:
                text = r.get("decision", {}).get("text", "") + (" → stop" if r.get("stop")
                                                                  else "")
                ax.annotate(text, (r["iteration"], 0.02), xycoords=("data", "axes fraction"),
                            rotation=90, fontsize=6, va="bottom", alpha=0.75)
        ax.set_title(title, fontsize=9)
        ax.set_yscale("log")
        ax.set_xlabel("iteration")
        ax.set_xticks(its)
        ax.grid(alpha=0.3)
        if names:
            ax.legend(fontsize=6, loc="upper left")
    if with_traj:
        paths = [xy for r in with_traj for xy in r["trajectories"].values() if xy and xy[0]]
        lo = min([0.0, *(min(min(xy[0]), min(xy[1])) for xy in paths)])
        hi = max([200.0, *(max(max(xy[0]), max(xy[1])) for xy in paths)])
        gx, gy, speed = wave_speed_grid(sea, seed, (lo, hi))
        vmax = float(np.max(speed)) or 1.0
        im = None
        for j, r in enumerate(with_traj):
            ax = fig.add_subplot(grid[1, j])
            im = ax.pcolormesh(gy, gx, speed, cmap="Blues", vmin=0.0, vmax=vmax,
                               shading="auto", rasterized=True)
            for name, xy in sorted(r["trajectories"].items()):
                x, y = np.asarray(xy[0], float), np.asarray(xy[1], float)
                ax.plot(y, x, lw=0.9, label=name)
                if len(x):
                    ax.plot(y[0], x[0], "o", ms=3, color="k")
            zs = [f"{k}={v:.3g}" for k, v in sorted(r["params"].get("zeta", {}).items())]
            z = "\n".join(", ".join(zs[i:i + 2]) for i in range(0, len(zs), 2))
            ax.set_title(f"iter {r['iteration']} ({r.get('stage', '')})\n{z}", fontsize=6)
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlim(lo, hi)
            ax.set_ylim(lo, hi)
            ax.tick_params(labelsize=6)
            ax.set_xlabel("east y (m)", fontsize=6)
            if j == 0:
                ax.set_ylabel("north x (m)", fontsize=6)
                ax.legend(fontsize=5, loc="upper right")
        if im is not None:
            cb = fig.colorbar(im, ax=fig.axes[-len(with_traj):], shrink=0.8)
            cb.set_label(f"water speed at 10 m, {sea.upper()} (m/s)", fontsize=7)
            cb.ax.tick_params(labelsize=6)
    fig.suptitle("Fig. 3: parameters and 2-D trajectories during the joint optimisation\n"
                 f"(advisor: {advisor}, {llm})", fontsize=10)
    return _save(fig, out_png)


_FEATURES = ("nrmse", "rmse", "rise_time_s", "overshoot", "settling_time_s", "oscillation")


def _pick_features(feats: Mapping[str, Any]) -> list[str]:
    return [k for k in _FEATURES if k in feats][:3] or sorted(feats)[:3]


def fig4(run_dir: str | Path, out_png: str | Path, *, max_rows: int = 6) -> Path:
    """Fig. 4: the tracking experiment run at each controlled iteration of a tuning run.

    One row per iteration (the latest ``max_rows`` that tracked), one column per channel: the
    iteration's tracking plot, titled with its ζ and features (numbers are drawn as text when
    a plot is missing); the last row draws the features over the iterations.

    Returns:
        The PNG path.

    Raises:
        DataFileError: no iteration records.
    """
    from PIL import Image

    run = Path(run_dir)
    recs = [r for r in read_iterations(run) if r.get("tracking")][-max_rows:]
    channels = sorted({ch for r in recs for ch in r["tracking"]})
    if not recs or not channels:
        fig = _figure(6.0, 2.0)
        ax = fig.add_subplot()
        ax.axis("off")
        ax.text(0.5, 0.5, "no controlled iteration ran the tracking experiment",
                ha="center", va="center", fontsize=9)
        return _save(fig, out_png)
    ncols = len(channels)
    fig = _figure(4.2 * ncols, 2.4 * (len(recs) + 1))
    grid = fig.add_gridspec(len(recs) + 1, ncols)
    for i, r in enumerate(recs):
        z = ", ".join(f"{k}={v:.3g}" for k, v in sorted(r["params"].get("zeta", {}).items()))
        for j, ch in enumerate(channels):
            ax = fig.add_subplot(grid[i, j])
            ax.axis("off")
            entry = r["tracking"].get(ch) or {}
            feats = entry.get("features") or {}
            ftxt = ", ".join(f"{k}={feats[k]:.3g}" for k in _pick_features(feats)
                             if feats.get(k) is not None)
            plot = entry.get("plot")
            p = Path(plot) if plot else None
            if p is not None and not p.is_absolute():
                p = run / p
            if p is not None and p.is_file():
                with Image.open(p) as im:
                    ax.imshow(np.asarray(im.convert("RGB")))
            else:
                ax.text(0.5, 0.5, "\n".join(f"{k} = {v:.4g}" for k, v in sorted(feats.items())
                                            if v is not None)[:600] or "no features",
                        ha="center", va="center", fontsize=6, family="monospace")
            ax.set_title(f"iter {r['iteration']} · {ch} · {z}\n{ftxt}", fontsize=6)
    its = [int(r["iteration"]) for r in recs]
    for j, ch in enumerate(channels):
        ax = fig.add_subplot(grid[len(recs), j])
        feats0 = next((r["tracking"][ch]["features"] for r in recs if ch in r["tracking"]), {})
        for k in _pick_features(feats0):
            ys = [(r["tracking"].get(ch) or {}).get("features", {}).get(k) for r in recs]
            ax.plot(its, [math.nan if v is None else v for v in ys], marker="o", label=k)
        ax.set_xlabel("iteration", fontsize=7)
        ax.set_xticks(its)
        ax.set_title(f"{ch}: tracking features per iteration", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    fig.suptitle("Fig. 4: S-surface tracking during the joint optimisation", fontsize=10)
    return _save(fig, out_png)


_CONTROLLER_ORDER = ("s-surface", "pid", "pvs")


def fig5(tracking_dir: str | Path, out_png: str | Path,
         seas: Sequence[str] = ("es", "ves")) -> Path:
    """Fig. 5: controllers tracking the same references, (a) ES and (b) VES.

    Top: the tracking experiment's plots of each sea state; bottom: depth and yaw RMSE per
    controller and sea state from ``tracking.json``.

    Raises:
        DataFileError: ``tracking.json`` or a sea's plot is missing.
    """
    from PIL import Image

    d = Path(tracking_dir)
    jp = d / "tracking.json"
    if not jp.is_file():
        raise DataFileError(str(jp), "run the tracking experiment first (no tracking.json)")
    doc = json.loads(jp.read_text())
    fig = _figure(6.0 * len(seas), 6.8)
    grid = fig.add_gridspec(2, len(seas), height_ratios=(1.6, 1.0))
    for j, sea in enumerate(seas):
        png = d / f"tracking_{sea}.png"
        if not png.is_file():
            raise DataFileError(str(png), "missing tracking plot")
        ax = fig.add_subplot(grid[0, j])
        with Image.open(png) as im:
            ax.imshow(np.asarray(im.convert("RGB")))
        ax.axis("off")
        vmax = doc["settings"]["water_speed_max"].get(sea)
        extra = f", max water speed {vmax:.1f} m/s" if vmax is not None else ""
        ax.set_title(f"({'abcdefgh'[j]}) {sea.upper()} condition{extra}", fontsize=9)
    metrics = doc["metrics"]
    ctrls = [c for c in _CONTROLLER_ORDER if c in metrics] + sorted(
        c for c in metrics if c not in _CONTROLLER_ORDER)
    all_seas = [s for s in ("calm", "es", "ves") if any(s in metrics[c] for c in ctrls)]
    for j, (ch, unit) in enumerate((("depth", "m"), ("yaw", "deg"))):
        ax = fig.add_subplot(grid[1, j % len(seas)] if len(seas) > 1 else grid[1, 0])
        width = 0.8 / max(1, len(ctrls))
        xs = np.arange(len(all_seas))
        for i, c in enumerate(ctrls):
            vals = [((metrics[c].get(s) or {}).get(ch) or {}).get("rmse") for s in all_seas]
            ax.bar(xs + (i - (len(ctrls) - 1) / 2) * width,
                   [math.nan if v is None else v for v in vals], width, label=c)
        ax.set_xticks(xs)
        ax.set_xticklabels([s.upper() for s in all_seas])
        ax.set_ylabel(f"{ch} RMSE ({unit})", fontsize=8)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=7)
        ax.set_title(f"{ch} tracking RMSE by controller and sea state", fontsize=8)
    fig.suptitle("Fig. 5: three controllers tracking references from a target-tracking task",
                 fontsize=10)
    return _save(fig, out_png)


def fig6(data_collection: Any, target_tracking: Any, out_png: str | Path, *,
         note: str | None = None, dpi: int = 150) -> Path:
    """Fig. 6: 3D views of two AUVs, (a) data collection, (b) target tracking, over the seabed.

    Args:
        data_collection: the data-collection :class:`~auvlab.viz.record.EpisodeRecord`.
        target_tracking: the target-tracking record.
        out_png: destination PNG.
        note: appended to both titles in brackets (e.g. ``"untrained (test budget)"``).
        dpi: resolution.

    Returns:
        The PNG path.
    """
    from auvlab.viz.static import FIG6_TITLES, figure6, save_png

    if note is None:
        return figure6(data_collection, target_tracking, out_png, dpi=dpi)
    titles = [f"{t} [{note}]" for t in FIG6_TITLES]
    return save_png([data_collection, target_tracking], out_png, titles, dpi=dpi)
