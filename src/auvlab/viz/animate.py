"""Animations of an episode record: GIF (pillow) always, MP4 when ``ffmpeg`` is on PATH.

Each frame is the :mod:`auvlab.viz.static` drawing of the record up to one time index, rendered
on an Agg canvas, so frames are deterministic. GIF frames are quantised and written by pillow;
MP4 frames go through matplotlib's ``FFMpegWriter`` (H.264, yuv420p, so browsers play it).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from matplotlib.animation import FFMpegWriter
from matplotlib.figure import Figure
from numpy.typing import NDArray
from PIL import Image

from auvlab.errors import AuvlabError, ConfigError
from auvlab.viz.record import EpisodeRecord
from auvlab.viz.static import View, draw_view, figure_rgb, frame_figure

__all__ = [
    "FFMPEG",
    "ffmpeg_available",
    "frame_indices",
    "iter_frames",
    "save_gif",
    "save_mp4",
    "ANIMATION_FORMATS",
]

FFMPEG = "ffmpeg"
"""Name of the executable :func:`save_mp4` looks for on PATH."""


def ffmpeg_available() -> bool:
    """True when an ``ffmpeg`` executable is on PATH (needed for MP4 only)."""
    return shutil.which(FFMPEG) is not None


def frame_indices(record: EpisodeRecord, n_frames: int) -> NDArray[np.int64]:
    """(F,) time indices of the frames, evenly spaced over the episode, last sample included.

    Args:
        record: the episode.
        n_frames: frames wanted (fewer when the record has fewer samples).
    """
    if n_frames < 1:
        raise ConfigError("n_frames", "must be at least 1")
    T = record.n_steps
    return np.unique(np.linspace(0, T - 1, min(n_frames, T)).round().astype(np.int64))


def _frames(
    record: EpisodeRecord, fig: Figure, view: View, n_frames: int, max_grid: int
) -> Iterator[int]:
    """Draw each frame on ``fig`` and yield its time index."""
    for k in frame_indices(record, n_frames):
        draw_view(fig, record, int(k), view, max_grid=max_grid)
        yield int(k)


def iter_frames(
    record: EpisodeRecord,
    n_frames: int = 40,
    *,
    view: View = "3d",
    width: int = 640,
    height: int = 480,
    max_grid: int = 30,
) -> Iterator[NDArray[np.uint8]]:
    """Yield the animation's frames as (height, width, 3) uint8 RGB arrays.

    Args:
        record: the episode.
        n_frames: number of frames (evenly spaced over the episode).
        view: ``"3d"`` or ``"top"``.
        width: frame width [px].
        height: frame height [px].
        max_grid: seabed grid points per axis drawn in 3D (fewer is faster).
    """
    fig = frame_figure(width, height)
    for _ in _frames(record, fig, view, n_frames, max_grid):
        yield figure_rgb(fig)


def save_gif(
    record: EpisodeRecord,
    path: str | Path,
    n_frames: int = 40,
    fps: float = 8.0,
    *,
    view: View = "3d",
    width: int = 640,
    height: int = 480,
) -> Path:
    """Write an animated GIF (loops forever; the last frame is held twice as long).

    Args:
        record: the episode.
        path: destination ``.gif``.
        n_frames: number of frames.
        fps: frames per second.
        view: ``"3d"`` or ``"top"``.
        width: frame width [px].
        height: frame height [px].

    Returns:
        The path written.
    """
    if not fps > 0:
        raise ConfigError("fps", "must be positive")
    frames = [
        Image.fromarray(a).quantize(colors=128, method=Image.Quantize.MEDIANCUT, dither=0)
        for a in iter_frames(record, n_frames, view=view, width=width, height=height)
    ]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    ms = int(round(1000.0 / fps))
    durations = [ms] * (len(frames) - 1) + [2 * ms]
    frames[0].save(
        p,
        format="GIF",
        save_all=True,
        append_images=frames[1:],
        duration=durations,
        loop=0,
        optimize=False,
    )
    return p


def save_mp4(
    record: EpisodeRecord,
    path: str | Path,
    n_frames: int = 40,
    fps: float = 8.0,
    *,
    view: View = "3d",
    width: int = 640,
    height: int = 480,
) -> Path:
    """Write an H.264 MP4 through matplotlib's ``FFMpegWriter``.

    Args: as :func:`save_gif` (``width`` and ``height`` are rounded down to even numbers, which
        yuv420p requires).

    Returns:
        The path written.

    Raises:
        AuvlabError: no ``ffmpeg`` on PATH (GIF needs none: use ``--format gif``).
    """
    if not ffmpeg_available():
        raise AuvlabError(
            f"MP4 needs an {FFMPEG!r} executable on PATH and none was found; install ffmpeg "
            "(e.g. apt-get install ffmpeg) or render a GIF instead (--format gif), which needs "
            "only pillow"
        )
    if not fps > 0:
        raise ConfigError("fps", "must be positive")
    fig = frame_figure(width - width % 2, height - height % 2)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    writer = FFMpegWriter(
        fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p", "-preset", "veryfast"]
    )
    with writer.saving(fig, str(p), dpi=fig.dpi):
        for _ in _frames(record, fig, view, n_frames, max_grid=30):
            writer.grab_frame()
    return p


ANIMATION_FORMATS: dict[str, Callable[..., Path]] = {"gif": save_gif, "mp4": save_mp4}
"""Animation writers by file format."""
