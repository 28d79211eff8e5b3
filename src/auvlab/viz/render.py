"""``auvlab render``: turn a recorded episode into an HTML page, a PNG, a GIF or an MP4.

The CLI calls :func:`render`; the format is looked up in :data:`RENDERERS`, so adding a format
is adding one entry. Renderers import their plotting libraries lazily, so asking for a GIF never
imports plotly.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from auvlab.errors import ConfigError, DataFileError
from auvlab.viz.record import RECORD_FILENAME, EpisodeRecord

__all__ = ["RENDERERS", "FORMATS", "find_record", "render"]


def _html(record: EpisodeRecord, out: Path) -> Path:
    from auvlab.viz.view3d import write_html

    return write_html(record, out)


def _png(record: EpisodeRecord, out: Path) -> Path:
    from auvlab.viz.static import save_png

    return save_png(record, out)


def _gif(record: EpisodeRecord, out: Path) -> Path:
    from auvlab.viz.animate import save_gif

    return save_gif(record, out)


def _mp4(record: EpisodeRecord, out: Path) -> Path:
    from auvlab.viz.animate import save_mp4

    return save_mp4(record, out)


RENDERERS: dict[str, Callable[[EpisodeRecord, Path], Path]] = {
    "html": _html,
    "png": _png,
    "gif": _gif,
    "mp4": _mp4,
}
"""Output writers by format name: ``writer(record, out_path) -> path written``."""
FORMATS = tuple(RENDERERS)
"""Format names ``auvlab render --format`` accepts."""


def find_record(run: str | Path) -> Path:
    """The episode file of a run: ``run`` itself if it is a file, else ``run/episode.npz``.

    A folder without ``episode.npz`` but with exactly one ``.npz`` file uses that file.

    Raises:
        DataFileError: nothing to render at ``run`` (the message lists what was looked for).
    """
    p = Path(run)
    if p.is_file():
        return p
    if not p.is_dir():
        raise DataFileError(str(p), "no such episode record or run folder")
    if (p / RECORD_FILENAME).is_file():
        return p / RECORD_FILENAME
    candidates = sorted(p.glob("*.npz"))
    if len(candidates) == 1:
        return candidates[0]
    found = ", ".join(c.name for c in candidates) or "none"
    raise DataFileError(
        str(p),
        f"no {RECORD_FILENAME} in this run folder (other .npz files: {found}); pass the "
        "episode file itself",
    )


def render(record_path: str | Path, fmt: str = "html", out_path: str | Path | None = None) -> Path:
    """Render a recorded episode to a file.

    Args:
        record_path: an episode ``.npz`` or a run folder holding ``episode.npz``.
        fmt: one of :data:`FORMATS` (``"html"``, ``"png"``, ``"gif"``, ``"mp4"``).
        out_path: destination; default: the record's path with the format's suffix.

    Returns:
        The path written.

    Raises:
        ConfigError: unknown format (the message lists the formats).
        DataFileError: the record is missing or invalid.
        AuvlabError: MP4 without ``ffmpeg`` on PATH.
    """
    writer = RENDERERS.get(fmt)
    if writer is None:
        raise ConfigError("format", f"unknown format {fmt!r}; choose from {list(FORMATS)}")
    src = find_record(record_path)
    record = EpisodeRecord.load(src)
    out = Path(out_path) if out_path is not None else src.with_suffix(f".{fmt}")
    return writer(record, out)
