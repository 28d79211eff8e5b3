"""Animations: GIF always (pillow); MP4 with ffmpeg, and a clear error without it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from viz_helpers import assert_not_blank, dc_record, tt_record

from auvlab.errors import AuvlabError
from auvlab.viz import animate


def test_gif_opens_with_all_frames(tmp_path: Path) -> None:
    p = animate.save_gif(tt_record(), tmp_path / "a.gif", n_frames=4, width=240, height=180)
    with Image.open(p) as im:
        assert im.format == "GIF" and im.n_frames == 4 and im.size == (240, 180)
        frames = []
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB")))
    for f in frames:
        assert_not_blank(f)
    assert not np.array_equal(frames[0], frames[-1])  # the vehicles moved


def test_top_view_gif(tmp_path: Path) -> None:
    p = animate.save_gif(
        dc_record(), tmp_path / "top.gif", n_frames=3, view="top", width=200, height=160
    )
    with Image.open(p) as im:
        assert im.n_frames == 3


def test_frame_indices_cover_the_episode() -> None:
    idx = animate.frame_indices(dc_record(), 7)
    assert idx[0] == 0 and idx[-1] == dc_record().n_steps - 1 and len(idx) == 7


def test_mp4_without_ffmpeg_says_so(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(animate.shutil, "which", lambda name: None)
    with pytest.raises(AuvlabError, match="ffmpeg") as info:
        animate.save_mp4(dc_record(), tmp_path / "a.mp4")
    assert "gif" in str(info.value).lower()
    assert not (tmp_path / "a.mp4").exists()


@pytest.mark.skipif(
    not animate.ffmpeg_available(),
    reason="no ffmpeg executable on PATH (MP4 needs it; GIF does not)",
)
def test_mp4_is_h264(tmp_path: Path) -> None:
    import subprocess

    p = animate.save_mp4(tt_record(), tmp_path / "a.mp4", n_frames=4, width=241, height=180)
    probe = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-count_frames",
            "-show_entries",
            "stream=codec_name,width,height,nb_read_frames",
            "-of",
            "default=nw=1",
            str(p),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if probe.returncode != 0:  # ffmpeg without ffprobe: check the container signature only
        assert p.read_bytes()[4:8] == b"ftyp"
        return
    info = dict(line.split("=", 1) for line in probe.stdout.split())
    assert info == {"codec_name": "h264", "width": "240", "height": "180", "nb_read_frames": "4"}
