"""Fig. 3-style summary of a tuning run: ζ and λ per iteration, trajectories per iteration."""

from __future__ import annotations

from pathlib import Path

from auvlab.tuning.transcript import read_jsonl

__all__ = ["summary_figure"]


def summary_figure(run_dir: str | Path, out_png: str | Path | None = None) -> Path:
    """Draw the summary of ``run_dir/iterations.jsonl`` (matplotlib Agg, no display).

    Top row: controller gains ζ and reward weights λ (log scale) per iteration, each point
    annotated with the decision taken after it. Bottom row (if the records hold
    ``trajectories``): the 2-D trajectories of the latest six iterations.

    Args:
        run_dir: the run folder.
        out_png: where to write (default ``run_dir/summary.png``).

    Returns:
        The PNG path.

    Raises:
        RunFolderError: the folder has no iteration records.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from auvlab.tuning.errors import RunFolderError

    run = Path(run_dir)
    recs = read_jsonl(run / "iterations.jsonl")
    if not recs:
        raise RunFolderError(str(run), "no iterations.jsonl records to plot")
    out = Path(out_png) if out_png is not None else run / "summary.png"
    with_traj = [r for r in recs if r.get("trajectories")][-6:]  # the latest six
    rows = 2 if with_traj else 1
    ncols = max(2, len(with_traj))
    fig = plt.figure(figsize=(3.2 * ncols, 3.4 * rows), layout="constrained")
    grid = fig.add_gridspec(rows, ncols)
    half = ncols // 2
    its = [r["iteration"] for r in recs]
    for ax, group, title in ((fig.add_subplot(grid[0, :half]), "zeta", "controller gains ζ"),
                             (fig.add_subplot(grid[0, half:]), "lambda", "reward weights λ")):
        names = list(recs[-1]["params"].get(group, {}))
        for n in names:
            ax.plot(its, [r["params"][group].get(n) for r in recs], marker="o", label=n)
        if group == "zeta":
            for r in recs:
                text = r["decision"]["text"] + (" → stop" if r.get("stop") else "")
                ax.annotate(text, (r["iteration"], 0), xycoords=("data", "axes fraction"),
                            rotation=90, fontsize=6, va="bottom", alpha=0.7)
        ax.set_yscale("log")
        ax.set_xlabel("iteration")
        ax.set_title(title, fontsize=9)
        if names:
            ax.legend(fontsize=6)
    for j, r in enumerate(with_traj):
        ax = fig.add_subplot(grid[1, j])
        for name, (x, y) in r["trajectories"].items():
            ax.plot(x, y, lw=0.8, label=name)
        z = ", ".join(f"{k.split('.')[-1] if '.' in k else k}={v:.3g}"
                      for k, v in r["params"].get("zeta", {}).items())
        ax.set_title(f"iter {r['iteration']} ({r['stage']})\n{z}", fontsize=7)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=6)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
