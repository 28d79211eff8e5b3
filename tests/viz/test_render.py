"""render(): dispatch by format, run-folder lookup, and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from PIL import Image
from viz_helpers import dc_record

from auvlab.errors import AuvlabError, ConfigError, DataFileError
from auvlab.viz import FORMATS, render
from auvlab.viz.render import RENDERERS, find_record


def _run(tmp_path: Path) -> Path:
    dc_record().save(tmp_path / "run" / "episode.npz")
    return tmp_path / "run"


def test_formats_are_the_dict_keys() -> None:
    assert FORMATS == ("html", "png", "gif", "mp4") == tuple(RENDERERS)


def test_render_run_folder_to_html_and_png(tmp_path: Path) -> None:
    run = _run(tmp_path)
    html = render(run, "html")
    assert html == run / "episode.html" and '"name":"AUV 1"' in html.read_text()
    png = render(run / "episode.npz", "png", tmp_path / "out" / "view.png")
    with Image.open(png) as im:
        assert im.format == "PNG"


def test_render_gif(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from auvlab.viz import animate

    real = animate.save_gif
    monkeypatch.setattr(
        animate, "save_gif", lambda rec, out: real(rec, out, n_frames=2, width=160, height=120)
    )
    gif = render(_run(tmp_path), "gif")
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 2


def test_render_mp4_without_ffmpeg(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from auvlab.viz import animate

    monkeypatch.setattr(animate.shutil, "which", lambda name: None)
    with pytest.raises(AuvlabError, match="ffmpeg"):
        render(_run(tmp_path), "mp4")


def test_unknown_format_lists_the_formats(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"format: unknown format 'avi'; choose from \['html'"):
        render(_run(tmp_path), "avi")


def test_missing_and_ambiguous_records(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="no such episode record"):
        render(tmp_path / "nothing", "html")
    (tmp_path / "a.npz").write_bytes(b"")
    (tmp_path / "b.npz").write_bytes(b"")
    with pytest.raises(DataFileError, match="other .npz files: a.npz, b.npz"):
        find_record(tmp_path)
    (tmp_path / "b.npz").unlink()
    assert find_record(tmp_path) == tmp_path / "a.npz"
    with pytest.raises(DataFileError, match="not a readable .npz"):
        render(tmp_path, "png")
