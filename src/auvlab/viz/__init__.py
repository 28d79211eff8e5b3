"""Plots, 3D views and animations of recorded episodes.

:class:`EpisodeRecord` is the one format environments write and ``auvlab render`` reads;
:func:`render` turns a record into HTML (plotly), PNG (matplotlib), GIF (pillow) or MP4 (ffmpeg).
The plotting modules (:mod:`~auvlab.viz.static`, :mod:`~auvlab.viz.view3d`,
:mod:`~auvlab.viz.animate`) are imported on use, so importing this package stays cheap.
"""

from auvlab.viz.record import RECORD_FILENAME, EpisodeRecord, RecordError, load_record
from auvlab.viz.render import FORMATS, render
from auvlab.viz.synthetic import synthetic_record

__all__ = [
    "EpisodeRecord",
    "RecordError",
    "RECORD_FILENAME",
    "load_record",
    "render",
    "FORMATS",
    "synthetic_record",
]
