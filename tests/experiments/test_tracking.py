"""The tracking experiment writes valid JSON and PNGs (short duration)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from auvlab.control.reference import fig4_reference, load_reference
from auvlab.experiments.tracking import run_tracking


def test_shipped_reference_reproduces() -> None:
    shipped = load_reference()
    fresh = fig4_reference()
    for k, v in shipped.items():
        np.testing.assert_allclose(v, fresh[k], atol=1e-12)


def test_run_tracking_writes_json_and_png(tmp_path: Path) -> None:
    doc = run_tracking(("s-surface", "pid", "pvs"), ("calm", "es"), tmp_path, duration=30.0)
    data = json.loads((tmp_path / "tracking.json").read_text())
    assert data == json.loads(json.dumps(doc))
    for c in ("s-surface", "pid", "pvs"):
        for s in ("calm", "es"):
            for ch in ("depth", "yaw"):
                m = data["metrics"][c][s][ch]
                assert {"rmse", "iae", "overshoot", "settling_time", "oscillation_index",
                        "saturation"} <= set(m)
    assert isinstance(data["ranking"]["es"]["matches_paper"], bool)
    for s in ("calm", "es"):
        png = tmp_path / f"tracking_{s}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
