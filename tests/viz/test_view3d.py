"""The interactive HTML view: traces present, plotly.js inline, and it renders in Chromium."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from viz_helpers import assert_not_blank, dc_record, tt_record

from auvlab.viz import view3d

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_SKIP = "Debian chromium not installed (.ci/run installs it with apt-get)"

# Injected before plotly: console.error, uncaught errors and rejected promises are re-logged
# with a marker, because Chromium's stderr log does not say a console message's level.
_HOOK = """<script>(function(){var tag='AUVLAB_CONSOLE_ERROR: ';
var orig=console.error.bind(console);
console.error=function(){orig(tag+Array.prototype.map.call(arguments,String).join(' '));};
window.addEventListener('error',function(e){orig(tag+'Uncaught '+e.message);});
window.addEventListener('unhandledrejection',function(e){orig(tag+'Unhandled '+e.reason);});
})();</script>"""
# Appended after plotly's newPlot call: how many traces the page holds, and whether WebGL worked.
_PROBE = """<script>(function(){var gd=document.querySelector('.plotly-graph-div');
console.log('AUVLAB_READY traces='+(gd&&gd.data?gd.data.length:-1)+' nowebgl='
+(document.body.innerText.indexOf('WebGL is not supported')>=0));})();</script>"""


def test_html_contains_every_trace_name(tmp_path: Path) -> None:
    p = view3d.write_html(tt_record(), tmp_path / "tt.html")
    text = p.read_text()
    for name in (
        "seabed",
        "AUV 1",
        "AUV 2",
        "target",
        "USV",
        "obstacle 1",
        "obstacle 3",
        "wave surface",
        "AUV 1 now",
    ):
        assert f'"name":"{name}"' in text, name
    p = view3d.write_html(dc_record(), tmp_path / "dc.html")
    text = p.read_text()
    for name in ("sensor nodes (served)", "sensor nodes (unserved)", "AUV 1", "AUV 2"):
        assert f'"name":"{name}"' in text, name
    assert '"name":"target"' not in text


def test_html_is_self_contained(tmp_path: Path) -> None:
    text = view3d.write_html(dc_record(), tmp_path / "dc.html").read_text()
    assert not re.search(r"<script[^>]+src=", text), "plotly.js must be inline (offline)"
    assert "Plotly.newPlot" in text and len(text) > 1_000_000


def test_figure_frames_move_the_markers() -> None:
    fig = view3d.figure(tt_record(), n_frames=5)
    assert len(fig.frames) == 5
    first, last = fig.frames[0].data[0], fig.frames[-1].data[0]
    assert first.name == last.name == "AUV 1 now" and first.x != last.x
    names = [t.name for t in fig.data]
    assert len(names) == len(set(names)), "trace names are unique"


def _chromium_console(html: Path, shot: Path, profile: Path) -> tuple[list[str], str]:
    cmd = [
        str(CHROMIUM),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-unsafe-swiftshader",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        f"--screenshot={shot}",
        "--window-size=1000,800",
        html.as_uri(),
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=180, check=False)
    lines = res.stderr.splitlines()
    errors = [
        ln for ln in lines if ("CONSOLE" in ln and "AUVLAB_CONSOLE_ERROR" in ln) or "Uncaught" in ln
    ]
    ready = next((ln for ln in lines if "AUVLAB_READY" in ln), "")
    assert res.returncode == 0, res.stderr[-2000:]
    return errors, ready


@pytest.mark.skipif(not CHROMIUM.exists(), reason=CHROMIUM_SKIP)
def test_html_renders_in_headless_chromium(tmp_path: Path) -> None:
    fig_traces = len(view3d.figure(tt_record()).data)
    page = view3d.write_html(tt_record(), tmp_path / "tt.html").read_text()
    head = page.index("<head>") + len("<head>")
    page = page[:head] + _HOOK + page[head:]
    tail = page.rindex("</body>")
    probed = tmp_path / "probed.html"
    probed.write_text(page[:tail] + _PROBE + page[tail:])
    shot = tmp_path / "shot.png"
    errors, ready = _chromium_console(probed, shot, tmp_path / "profile")
    assert errors == [], "console errors:\n" + "\n".join(errors)
    assert f"traces={fig_traces} " in ready, f"plot did not load: {ready!r}"
    assert "nowebgl=false" in ready, "WebGL unavailable: the 3D scene was not drawn"
    with Image.open(shot) as im:
        assert im.size == (1000, 800)
        rgb = np.asarray(im.convert("RGB"))
    assert_not_blank(rgb)
    # The 3D scene itself (centre of the page), not just the legend and slider, has content.
    centre = rgb[200:550, 250:700]
    assert float(centre.std()) > 15.0
