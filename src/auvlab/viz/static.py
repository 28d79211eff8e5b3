"""Deterministic static views of episode records (matplotlib, Agg canvas; no pyplot state).

The 3D view reproduces the layout of the paper's Fig. 6: the seabed as a shaded surface, each
AUV's trajectory, the sensor nodes (served ones highlighted) in data collection, and the target,
the USV and the cylindrical obstacles in target tracking. Two records give two panels, (a) and
(b). :func:`rgb_array` returns the same drawing as an (H, W, 3) uint8 image, the form a
Gymnasium ``render_mode="rgb_array"`` needs.

Display frame: NED positions are drawn right-handed as (east, north, up), i.e. the plot's x axis
is ``y`` (east), its y axis is ``x`` (north) and its z axis is ``-z`` (so depth points down).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.axes3d import Axes3D
from numpy.typing import NDArray

from auvlab.errors import ConfigError
from auvlab.viz.record import EpisodeRecord

__all__ = [
    "AUV_COLOURS",
    "FIG6_TITLES",
    "View",
    "draw_3d",
    "draw_top",
    "draw_depth_profile",
    "figure_3d",
    "figure_overview",
    "figure6",
    "save_png",
    "rgb_array",
    "draw_view",
    "frame_figure",
    "figure_rgb",
    "auv_colour",
]

View = Literal["3d", "top"]
AUV_COLOURS = ("#d62728", "#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2")
"""Trajectory colour of AUV i is ``AUV_COLOURS[i % len(AUV_COLOURS)]`` in every view."""
FIG6_TITLES = ("(a) 3D data collection task", "(b) 3D target tracking task")
"""Panel titles of the paper's Fig. 6."""
SERVED_COLOUR = "#2ca02c"
UNSERVED_COLOUR = "#7f7f7f"
TARGET_COLOUR = "#000000"
USV_COLOUR = "#e6ab02"
OBSTACLE_COLOUR = "#555555"
_PNG_METADATA: dict[str, Any] = {"Software": None}  # no version string: byte-identical PNGs


def auv_colour(i: int) -> str:
    """Colour of AUV ``i`` (shared by the static, animated and HTML views)."""
    return AUV_COLOURS[i % len(AUV_COLOURS)]


def _upto(record: EpisodeRecord, upto: int | None) -> int:
    """Samples to draw (1..T) for a time index ``upto`` (None: all; negative: from the end)."""
    T = record.n_steps
    if upto is None:
        return T
    k = upto + T if upto < 0 else upto
    if not 0 <= k < T:
        raise ConfigError("upto", f"time index {upto} outside a record of {T} samples")
    return k + 1


def _stride(n: int, max_points: int) -> int:
    return max(1, int(np.ceil(n / max_points)))


def _cylinder(
    ox: float, oy: float, r: float, depth: float, n: int = 24
) -> tuple[NDArray[Any], ...]:
    """(east, north, up) mesh (2, n) of a vertical cylinder from the seabed to the surface."""
    a = np.linspace(0.0, 2 * np.pi, n)
    east = np.tile(oy + r * np.sin(a), (2, 1))
    north = np.tile(ox + r * np.cos(a), (2, 1))
    up = np.array([[-depth] * n, [0.0] * n])
    return east, north, up


def draw_3d(
    ax: Axes3D,
    record: EpisodeRecord,
    upto: int | None = None,
    *,
    title: str | None = None,
    show_waves: bool = False,
    max_grid: int = 45,
    legend: bool = True,
) -> None:
    """Draw a record on a 3D axes (created with ``projection="3d"``).

    Args:
        ax: a 3D axes (``fig.add_subplot(projection="3d")``).
        record: the episode.
        upto: draw samples ``0..upto`` (a time index; None: the whole episode). Nodes count as
            served from their first service at or before that time.
        title: panel title; default: the task name (with "synthetic" when it is).
        show_waves: also draw the wave surface sample nearest that time (when recorded).
        max_grid: at most this many seabed grid points per axis are drawn (speed).
        legend: add a legend.
    """
    k = _upto(record, upto)
    t_now = float(record.t[k - 1])
    ax.computed_zorder = False  # draw in call order, not by depth
    sx, sy, depth = record.seabed_x, record.seabed_y, record.seabed_depth
    s = _stride(max(sx.size, sy.size), max_grid)
    E, N = np.meshgrid(sy[::s], sx[::s], indexing="ij")  # (ny', nx') east, north
    ax.plot_surface(
        E,
        N,
        -depth[::s, ::s],
        cmap="terrain",
        vmin=-1.6 * depth.max(),
        vmax=-0.6 * depth.min(),
        linewidth=0,
        antialiased=False,
        alpha=0.85,
        zorder=0,
    )
    if record.obstacles is not None:
        for i, (ox, oy, r) in enumerate(record.obstacles):
            d = float(record.seabed_at(ox, oy))
            ax.plot_surface(
                *_cylinder(ox, oy, r, d),
                color=OBSTACLE_COLOUR,
                alpha=0.55,
                linewidth=0,
                zorder=1,
                label="obstacles" if i == 0 else None,
            )
    if record.nodes is not None:
        served = record.served_by(t_now)
        for mask, colour, name in (
            (~served, UNSERVED_COLOUR, "sensor nodes (unserved)"),
            (served, SERVED_COLOUR, "sensor nodes (served)"),
        ):
            if mask.any():
                n = record.nodes[mask]
                ax.scatter(
                    n[:, 1],
                    n[:, 0],
                    -n[:, 2],
                    c=colour,
                    s=14,
                    depthshade=False,
                    label=name,
                    zorder=2,
                    edgecolors="k",
                    linewidths=0.3,
                )
    if show_waves and record.wave_eta is not None:
        assert record.wave_t is not None and record.wave_x is not None and record.wave_y is not None
        w = int(np.argmin(np.abs(record.wave_t - t_now)))
        WE, WN = np.meshgrid(record.wave_y, record.wave_x, indexing="ij")
        ax.plot_wireframe(
            WE, WN, record.wave_eta[w], color="#4a90d9", alpha=0.35, linewidth=0.5, zorder=3
        )
    if record.usv is not None:
        u = record.usv[:k]
        ax.plot(u[:, 1], u[:, 0], np.zeros(k), color=USV_COLOUR, lw=1.2, zorder=4)
        ax.scatter(
            [u[-1, 1]],
            [u[-1, 0]],
            [0.0],
            color=USV_COLOUR,
            marker="s",
            s=30,
            edgecolors="k",
            linewidths=0.4,
            depthshade=False,
            label="USV",
            zorder=6,
        )
    if record.target is not None:
        g = record.target[:k]
        ax.plot(
            g[:, 1],
            g[:, 0],
            -g[:, 2],
            color=TARGET_COLOUR,
            lw=1.2,
            ls="--",
            zorder=4,
            label="target",
        )
        ax.scatter(
            [g[-1, 1]],
            [g[-1, 0]],
            [-g[-1, 2]],
            color=TARGET_COLOUR,
            marker="*",
            s=60,
            depthshade=False,
            zorder=6,
        )
    for a in range(record.n_auv):
        p = record.pos[:k, a]
        c = auv_colour(a)
        ax.plot(p[:, 1], p[:, 0], -p[:, 2], color=c, lw=1.6, zorder=5, label=f"AUV {a + 1}")
        ax.scatter(
            [p[0, 1]], [p[0, 0]], [-p[0, 2]], color=c, marker="o", s=14, depthshade=False, zorder=6
        )
        ax.scatter(
            [p[-1, 1]],
            [p[-1, 0]],
            [-p[-1, 2]],
            color=c,
            marker="^",
            s=40,
            edgecolors="k",
            linewidths=0.4,
            depthshade=False,
            zorder=6,
        )
    span_e, span_n = float(sy[-1] - sy[0]), float(sx[-1] - sx[0])
    ax.set_xlim(float(sy[0]), float(sy[-1]))
    ax.set_ylim(float(sx[0]), float(sx[-1]))
    top = 5.0 if (show_waves and record.wave_eta is not None) else 0.0
    ax.set_zlim(-float(np.ceil(depth.max() / 10.0) * 10.0), top)
    ax.set_box_aspect((span_e, span_n, 0.35 * max(span_e, span_n)))
    ax.set_xlabel("East y (m)", fontsize=8)
    ax.set_ylabel("North x (m)", fontsize=8)
    ax.set_zlabel("Up -z (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.view_init(elev=28, azim=-60)
    ax.set_title(title if title is not None else _default_title(record, t_now), fontsize=10)
    if legend:
        ax.legend(loc="upper left", fontsize=7, framealpha=0.8)


def _default_title(record: EpisodeRecord, t_now: float) -> str:
    name = record.task.replace("_", " ")
    tag = " (synthetic)" if record.synthetic else ""
    return f"{name}{tag}, t = {t_now:.0f} s"


def draw_top(
    ax: Axes, record: EpisodeRecord, upto: int | None = None, *, legend: bool = True
) -> None:
    """Top view: seabed depth as filled contours with every path over it (east right, north up).

    Args:
        ax: a 2D matplotlib axes.
        record: the episode.
        upto: draw samples ``0..upto`` (None: all).
        legend: add a legend.
    """
    k = _upto(record, upto)
    t_now = float(record.t[k - 1])
    cs = ax.contourf(
        record.seabed_y, record.seabed_x, record.seabed_depth.T, levels=12, cmap="terrain_r"
    )
    ax.figure.colorbar(cs, ax=ax, label="seabed depth (m)", shrink=0.85)
    if record.obstacles is not None:
        from matplotlib.patches import Circle

        for i, (ox, oy, r) in enumerate(record.obstacles):
            ax.add_patch(
                Circle(
                    (oy, ox),
                    r,
                    color=OBSTACLE_COLOUR,
                    alpha=0.7,
                    label="obstacles" if i == 0 else None,
                )
            )
    if record.nodes is not None:
        served = record.served_by(t_now)
        n = record.nodes
        ax.scatter(
            n[~served, 1],
            n[~served, 0],
            c=UNSERVED_COLOUR,
            s=12,
            edgecolors="k",
            linewidths=0.3,
            label="sensor nodes (unserved)",
        )
        ax.scatter(
            n[served, 1],
            n[served, 0],
            c=SERVED_COLOUR,
            s=12,
            edgecolors="k",
            linewidths=0.3,
            label="sensor nodes (served)",
        )
    if record.usv is not None:
        ax.plot(record.usv[:k, 1], record.usv[:k, 0], color=USV_COLOUR, lw=1.2, label="USV")
    if record.target is not None:
        ax.plot(
            record.target[:k, 1],
            record.target[:k, 0],
            color=TARGET_COLOUR,
            ls="--",
            lw=1.2,
            label="target",
        )
    for a in range(record.n_auv):
        p = record.pos[:k, a]
        ax.plot(p[:, 1], p[:, 0], color=auv_colour(a), lw=1.5, label=f"AUV {a + 1}")
        ax.plot(p[-1, 1], p[-1, 0], marker="^", color=auv_colour(a), mec="k", mew=0.4)
    ax.set_aspect("equal")
    ax.set_xlim(float(record.seabed_y[0]), float(record.seabed_y[-1]))
    ax.set_ylim(float(record.seabed_x[0]), float(record.seabed_x[-1]))
    ax.set_xlabel("East y (m)")
    ax.set_ylabel("North x (m)")
    ax.set_title(f"top view, t = {t_now:.0f} s", fontsize=10)
    if legend:
        ax.legend(loc="upper left", fontsize=7, framealpha=0.8)


def draw_depth_profile(
    ax: Axes, record: EpisodeRecord, upto: int | None = None, *, legend: bool = True
) -> None:
    """Depth over time of each AUV with the seabed beneath it (and the target's depth).

    Args:
        ax: a 2D matplotlib axes; its y axis is depth [m], increasing downwards.
        record: the episode.
        upto: draw samples ``0..upto`` (None: all).
        legend: add a legend.
    """
    k = _upto(record, upto)
    t = record.t[:k]
    for a in range(record.n_auv):
        p = record.pos[:k, a]
        c = auv_colour(a)
        ax.plot(t, p[:, 2], color=c, lw=1.4, label=f"AUV {a + 1} depth")
        ax.plot(
            t,
            record.seabed_at(p[:, 0], p[:, 1]),
            color=c,
            lw=0.9,
            ls=":",
            label=f"seabed under AUV {a + 1}",
        )
    if record.target is not None:
        ax.plot(t, record.target[:k, 2], color=TARGET_COLOUR, ls="--", lw=1.0, label="target")
    ax.set_xlim(float(record.t[0]), float(record.t[-1]) if record.n_steps > 1 else 1.0)
    ax.set_ylim(float(np.ceil(record.seabed_depth.max() / 10.0) * 10.0), 0.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("depth (m)")
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(loc="upper right", fontsize=7, ncol=2, framealpha=0.8)


def _as_list(records: EpisodeRecord | Sequence[EpisodeRecord]) -> list[EpisodeRecord]:
    out = [records] if isinstance(records, EpisodeRecord) else list(records)
    if not out:
        raise ConfigError("records", "need at least one EpisodeRecord")
    return out


def figure_3d(
    records: EpisodeRecord | Sequence[EpisodeRecord],
    titles: Sequence[str] | None = None,
    *,
    panel_size: tuple[float, float] = (6.4, 5.4),
    dpi: int = 110,
    show_waves: bool = False,
) -> Figure:
    """One 3D panel per record, side by side (Fig. 6 layout for two records).

    Args:
        records: one record or a sequence of them.
        titles: one title per panel; default: the task names.
        panel_size: (width, height) of each panel [in].
        dpi: resolution [dots per inch].
        show_waves: draw the final wave-surface sample where recorded.

    Returns:
        A matplotlib Figure on an Agg canvas.
    """
    recs = _as_list(records)
    if titles is not None and len(titles) != len(recs):
        raise ConfigError("titles", f"need {len(recs)} titles, got {len(titles)}")
    fig = Figure(figsize=(panel_size[0] * len(recs), panel_size[1]), dpi=dpi)
    FigureCanvasAgg(fig)
    for i, rec in enumerate(recs):
        ax = fig.add_subplot(1, len(recs), i + 1, projection="3d")
        assert isinstance(ax, Axes3D)
        draw_3d(ax, rec, title=None if titles is None else titles[i], show_waves=show_waves)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.03, top=0.95, wspace=0.0)
    return fig


def figure_overview(record: EpisodeRecord, *, dpi: int = 110) -> Figure:
    """3D view, top view and depth profile of one record in one figure."""
    fig = Figure(figsize=(15.0, 5.0), dpi=dpi)
    FigureCanvasAgg(fig)
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    assert isinstance(ax3, Axes3D)
    draw_3d(ax3, record)
    draw_top(fig.add_subplot(1, 3, 2), record, legend=False)
    draw_depth_profile(fig.add_subplot(1, 3, 3), record)
    fig.tight_layout()
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, format="png", metadata=_PNG_METADATA)
    return p


def save_png(
    records: EpisodeRecord | Sequence[EpisodeRecord],
    path: str | Path,
    titles: Sequence[str] | None = None,
    *,
    dpi: int = 110,
    show_waves: bool = False,
) -> Path:
    """Write :func:`figure_3d` as a PNG (byte-identical for identical inputs and versions).

    Returns:
        The path written.
    """
    return _save(figure_3d(records, titles, dpi=dpi, show_waves=show_waves), path)


def figure6(
    data_collection: EpisodeRecord,
    target_tracking: EpisodeRecord,
    path: str | Path,
    *,
    dpi: int = 150,
) -> Path:
    """The paper's Fig. 6: (a) data collection and (b) target tracking, as one PNG.

    Args:
        data_collection: a data-collection episode (two AUVs in the paper).
        target_tracking: a target-tracking episode.
        path: destination PNG.
        dpi: resolution [dots per inch].

    Returns:
        The path written.
    """
    titles = list(FIG6_TITLES)
    for i, rec in enumerate((data_collection, target_tracking)):
        if rec.synthetic:
            titles[i] += " [synthetic]"
    return save_png([data_collection, target_tracking], path, titles, dpi=dpi)


def rgb_array(
    record: EpisodeRecord,
    upto: int | None = None,
    *,
    view: View = "3d",
    width: int = 640,
    height: int = 480,
) -> NDArray[np.uint8]:
    """Render one view to an image array (Gymnasium ``render_mode="rgb_array"``).

    Args:
        record: the episode so far.
        upto: last time index drawn (None: the last sample).
        view: ``"3d"`` (Fig. 6 style) or ``"top"``.
        width: image width [px].
        height: image height [px].

    Returns:
        (height, width, 3) uint8 RGB image.
    """
    fig = frame_figure(width, height)
    draw_view(fig, record, upto, view)
    return figure_rgb(fig)


def frame_figure(width: int, height: int, dpi: int = 100) -> Figure:
    """An empty Figure of exactly ``width`` x ``height`` pixels on an Agg canvas."""
    if width < 16 or height < 16:
        raise ConfigError("width/height", "images need at least 16 x 16 pixels")
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def draw_view(
    fig: Figure, record: EpisodeRecord, upto: int | None, view: View, max_grid: int = 45
) -> None:
    """Clear ``fig`` and draw one view (``"3d"`` or ``"top"``) of ``record`` up to ``upto``."""
    fig.clear()
    if view == "3d":
        ax = fig.add_subplot(1, 1, 1, projection="3d")
        assert isinstance(ax, Axes3D)
        draw_3d(ax, record, upto, max_grid=max_grid)
        fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.94)
    elif view == "top":
        draw_top(fig.add_subplot(1, 1, 1), record, upto)
        fig.tight_layout()
    else:
        raise ConfigError("view", f"unknown view {view!r}; choose from ['3d', 'top']")


def figure_rgb(fig: Figure) -> NDArray[np.uint8]:
    """(H, W, 3) uint8 RGB pixels of a figure drawn on an Agg canvas."""
    canvas = fig.canvas
    assert isinstance(canvas, FigureCanvasAgg)
    canvas.draw()
    return np.array(canvas.buffer_rgba(), dtype=np.uint8)[..., :3]
