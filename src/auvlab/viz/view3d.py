"""Interactive 3D view of an episode record as one self-contained HTML file (plotly).

The page shows the seabed surface, each AUV's trajectory, the sensor nodes coloured by whether
they were served, the cylindrical obstacles, the target's path, the USV's track and, when the
record has samples of it, the wave surface. A time slider moves the vehicles' markers (and the
wave surface) through the episode. plotly.js is written inline so the page opens offline.

Display frame as in :mod:`auvlab.viz.static`: the plot's x axis is east (``y``), its y axis is
north (``x``) and its z axis is up (``-z``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import plotly.graph_objects as go
from numpy.typing import NDArray

from auvlab.viz.record import EpisodeRecord
from auvlab.viz.static import (
    OBSTACLE_COLOUR,
    SERVED_COLOUR,
    TARGET_COLOUR,
    UNSERVED_COLOUR,
    USV_COLOUR,
    auv_colour,
)

__all__ = ["figure", "write_html", "TRACE_NAMES"]

TRACE_NAMES = {
    "seabed": "seabed",
    "nodes_served": "sensor nodes (served)",
    "nodes_unserved": "sensor nodes (unserved)",
    "obstacle": "obstacle {k}",
    "target": "target",
    "usv": "USV",
    "waves": "wave surface",
    "auv": "AUV {i}",
    "auv_now": "AUV {i} now",
}
"""Names of the traces the page contains (``{i}``/``{k}`` count from 1)."""


def _stride(n: int, max_points: int) -> int:
    return max(1, int(np.ceil(n / max_points)))


def _seabed(record: EpisodeRecord, max_grid: int) -> go.Surface:
    s = _stride(max(record.seabed_x.size, record.seabed_y.size), max_grid)
    depth = record.seabed_depth[::s, ::s]  # (ny', nx'), rows east
    return go.Surface(
        x=record.seabed_y[::s],
        y=record.seabed_x[::s],
        z=-depth.T,
        name=TRACE_NAMES["seabed"],
        colorscale="deep_r",
        showscale=True,
        opacity=0.95,
        showlegend=True,
        colorbar={"title": {"text": "up -z (m)"}, "len": 0.6, "x": 1.0},
        hovertemplate="east %{x:.0f} m<br>north %{y:.0f} m<br>depth %{customdata:.1f} m"
        "<extra>seabed</extra>",
        customdata=depth.T,
    )


def _obstacles(record: EpisodeRecord) -> list[go.Surface]:
    out = []
    if record.obstacles is None:
        return out
    a = np.linspace(0.0, 2 * np.pi, 32)
    for k, (ox, oy, r) in enumerate(record.obstacles):
        d = float(record.seabed_at(ox, oy))
        out.append(
            go.Surface(
                x=np.tile(oy + r * np.sin(a), (2, 1)),
                y=np.tile(ox + r * np.cos(a), (2, 1)),
                z=np.array([[-d] * a.size, [0.0] * a.size]),
                colorscale=[[0, OBSTACLE_COLOUR], [1, OBSTACLE_COLOUR]],
                showscale=False,
                opacity=0.6,
                name=TRACE_NAMES["obstacle"].format(k=k + 1),
                showlegend=True,
                legendgroup="obstacles",
                hoverinfo="name",
            )
        )
    return out


def _nodes(record: EpisodeRecord) -> list[go.Scatter3d]:
    if record.nodes is None:
        return []
    assert record.service_t is not None and record.service_node is not None
    assert record.service_auv is not None
    n = record.nodes
    first_t = np.full(n.shape[0], np.nan)
    first_auv = np.zeros(n.shape[0], dtype=np.int64)
    count = np.bincount(record.service_node, minlength=n.shape[0])
    for t, m, a in sorted(
        zip(record.service_t, record.service_node, record.service_auv, strict=True), reverse=True
    ):
        first_t[m], first_auv[m] = t, a
    served = count > 0
    out = []
    for mask, colour, key in (
        (served, SERVED_COLOUR, "nodes_served"),
        (~served, UNSERVED_COLOUR, "nodes_unserved"),
    ):
        idx = np.flatnonzero(mask)
        text = [
            f"node {m}: served {count[m]}x, first at {first_t[m]:.0f} s by AUV {first_auv[m] + 1}"
            if served[m]
            else f"node {m}: never served"
            for m in idx
        ]
        out.append(
            go.Scatter3d(
                x=n[idx, 1],
                y=n[idx, 0],
                z=-n[idx, 2],
                mode="markers",
                name=TRACE_NAMES[key],
                marker={"size": 4, "color": colour, "line": {"width": 1, "color": "black"}},
                text=text,
                hoverinfo="text",
            )
        )
    return out


def _path(
    xyz: NDArray[np.float64],
    t: NDArray[np.float64],
    name: str,
    colour: str,
    dash: str = "solid",
    width: int = 5,
) -> go.Scatter3d:
    """A line trace through (T, 3) NED points."""
    return go.Scatter3d(
        x=xyz[:, 1],
        y=xyz[:, 0],
        z=-xyz[:, 2],
        mode="lines",
        name=name,
        line={"color": colour, "width": width, "dash": dash},
        customdata=t,
        hovertemplate="t %{customdata:.1f} s<br>east %{x:.1f} m<br>north %{y:.1f} m"
        "<br>up %{z:.1f} m<extra>" + name + "</extra>",
    )


def _marker(
    p: NDArray[np.float64], name: str, colour: str, symbol: str, legendgroup: str
) -> go.Scatter3d:
    """One marker at NED point ``p`` (3,), hidden from the legend (its line carries the name)."""
    return go.Scatter3d(
        x=[p[1]],
        y=[p[0]],
        z=[-p[2]],
        mode="markers",
        name=name,
        showlegend=False,
        legendgroup=legendgroup,
        hoverinfo="name",
        marker={
            "size": 6,
            "color": colour,
            "symbol": symbol,
            "line": {"width": 1, "color": "black"},
        },
    )


def _movers(record: EpisodeRecord, k: int) -> list[go.Scatter3d]:
    """Traces that the time slider moves, at time index ``k`` (same order in every frame)."""
    out = [
        _marker(
            record.pos[k, a],
            TRACE_NAMES["auv_now"].format(i=a + 1),
            auv_colour(a),
            "diamond",
            f"auv{a}",
        )
        for a in range(record.n_auv)
    ]
    if record.target is not None:
        out.append(_marker(record.target[k], "target now", TARGET_COLOUR, "cross", "target"))
    if record.usv is not None:
        p = np.array([record.usv[k, 0], record.usv[k, 1], 0.0])
        out.append(_marker(p, "USV now", USV_COLOUR, "square", "usv"))
    return out


def _waves(record: EpisodeRecord, w: int) -> go.Surface:
    assert record.wave_x is not None and record.wave_y is not None and record.wave_eta is not None
    return go.Surface(
        x=record.wave_y,
        y=record.wave_x,
        z=record.wave_eta[w].T,  # z: (len(y), len(x))
        name=TRACE_NAMES["waves"],
        colorscale="Blues",
        showscale=False,
        opacity=0.35,
        showlegend=True,
        hoverinfo="name",
        cmin=-4.0,
        cmax=4.0,
    )


def figure(
    record: EpisodeRecord, *, max_grid: int = 80, n_frames: int = 40, show_waves: bool = True
) -> go.Figure:
    """The interactive figure of a record.

    Args:
        record: the episode.
        max_grid: at most this many seabed grid points per axis.
        n_frames: number of time-slider positions (evenly spaced over the episode).
        show_waves: include the wave surface when the record has wave samples.

    Returns:
        A plotly Figure whose traces are named as in :data:`TRACE_NAMES`.
    """
    waves = show_waves and record.wave_eta is not None
    static: list[Any] = [_seabed(record, max_grid), *_obstacles(record), *_nodes(record)]
    if record.target is not None:
        static.append(
            _path(
                record.target, record.t, TRACE_NAMES["target"], TARGET_COLOUR, dash="dash", width=4
            )
        )
    if record.usv is not None:
        usv = np.column_stack([record.usv, np.zeros(record.n_steps)])
        static.append(_path(usv, record.t, TRACE_NAMES["usv"], USV_COLOUR, width=4))
    for a in range(record.n_auv):
        line = _path(record.pos[:, a], record.t, TRACE_NAMES["auv"].format(i=a + 1), auv_colour(a))
        line.legendgroup = f"auv{a}"
        static.append(line)
    T = record.n_steps
    ks = np.unique(np.linspace(0, T - 1, max(1, min(n_frames, T))).round().astype(int))

    def wave_index(k: int) -> int:
        assert record.wave_t is not None
        return int(np.argmin(np.abs(record.wave_t - record.t[k])))

    moving = _movers(record, T - 1) + ([_waves(record, wave_index(T - 1))] if waves else [])
    first_moving = len(static)
    fig = go.Figure(data=static + moving)
    frames = []
    for k in ks:
        data = _movers(record, int(k)) + ([_waves(record, wave_index(int(k)))] if waves else [])
        frames.append(
            go.Frame(
                data=data,
                name=f"{record.t[k]:.0f}",
                traces=list(range(first_moving, first_moving + len(data))),
            )
        )
    fig.frames = frames
    fig.update_layout(**_layout(record, [f.name for f in frames]))
    return fig


def _layout(record: EpisodeRecord, frame_names: list[str]) -> dict[str, Any]:
    span_e = float(record.seabed_y[-1] - record.seabed_y[0])
    span_n = float(record.seabed_x[-1] - record.seabed_x[0])
    big = max(span_e, span_n)
    bottom = -float(np.ceil(record.seabed_depth.max() / 10.0) * 10.0)
    top = 0.0 if record.wave_eta is None else float(np.ceil(max(record.wave_eta.max(), 0.0)))
    meta = record.metadata
    sub = ", ".join(f"{k}: {meta[k]}" for k in ("controller", "sea", "seed") if k in meta)
    title = record.task.replace("_", " ") + (" [synthetic]" if record.synthetic else "")
    steps = [
        {
            "method": "animate",
            "label": name,
            "args": [
                [name],
                {
                    "mode": "immediate",
                    "frame": {"duration": 0, "redraw": True},
                    "transition": {"duration": 0},
                },
            ],
        }
        for name in frame_names
    ]
    return {
        "title": {"text": f"{title}<br><sup>{sub}</sup>" if sub else title},
        "scene": {
            "xaxis": {"title": {"text": "east y (m)"}},
            "yaxis": {"title": {"text": "north x (m)"}},
            "zaxis": {"title": {"text": "up -z (m)"}, "range": [bottom, top]},
            "aspectmode": "manual",
            "aspectratio": {"x": span_e / big, "y": span_n / big, "z": 0.35},
            "camera": {"eye": {"x": -1.2, "y": -1.5, "z": 0.9}},
        },
        "legend": {"x": 0.0, "y": 1.0, "bgcolor": "rgba(255,255,255,0.7)"},
        "margin": {"l": 0, "r": 0, "t": 60, "b": 0},
        "sliders": [
            {
                "active": len(steps) - 1,
                "steps": steps,
                "currentvalue": {"prefix": "t = ", "suffix": " s"},
                "pad": {"t": 10},
            }
        ],
    }


def write_html(record: EpisodeRecord, path: str | Path, **kwargs: Any) -> Path:
    """Write :func:`figure` as a self-contained HTML page (plotly.js inline, opens offline).

    Args:
        record: the episode.
        path: destination ``.html``.
        **kwargs: passed to :func:`figure`.

    Returns:
        The path written.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig = figure(record, **kwargs)
    fig.write_html(
        p,
        include_plotlyjs=True,
        full_html=True,
        auto_play=False,
        config={"displaylogo": False, "responsive": True},
    )
    return p
