"""``reproduce`` on the test-only tiny budget: every artifact exists and parses; reruns skip."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image

from auvlab.errors import AuvlabError, ConfigError
from auvlab.experiments.reproduce import (
    STAGES,
    UNTRAINED_LABEL,
    ProgressEvent,
    reproduce,
)
from auvlab.experiments.table2 import COLUMNS, ROWS


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[ProgressEvent]]:
    out = tmp_path_factory.mktemp("reproduce")
    events: list[ProgressEvent] = []
    reproduce(out, budget="tiny", progress=events.append)
    return out, events


def test_every_artifact_parses(tiny: tuple[Path, list[ProgressEvent]]) -> None:
    out, events = tiny
    for s in STAGES:
        assert json.loads((out / s / ".done.json").read_text())["stage"] == s
    assert [e.stage for e in events if e.status == "done"] == list(STAGES)
    rows = json.loads((out / "table2" / "table2.json").read_text())
    assert [(r["controller"], r["sea"]) for r in rows] == list(ROWS)
    for r in rows:
        assert set(COLUMNS) <= set(r)
        assert all(isinstance(r[c], float) for c in COLUMNS[2:])
        assert r["label"] == UNTRAINED_LABEL
    assert "Δ SSN" in (out / "table2" / "table2.md").read_text()
    tracking = json.loads((out / "tracking" / "tracking.json").read_text())
    assert set(tracking["metrics"]) == {"s-surface", "pid", "pvs"}
    for name in ("fig3", "fig4", "fig5", "fig6"):
        with Image.open(out / "figures" / f"{name}.png") as im:
            im.verify()
        with Image.open(out / "figures" / f"{name}.png") as im:
            assert im.size[0] > 300 and im.size[1] > 150
    dc = (out / "views" / "data-collection.html").read_text()
    tt = (out / "views" / "target-tracking.html").read_text()
    for trace in ("seabed", "AUV 1", "sensor nodes"):
        assert f'"name":"{trace}' in dc
    for trace in ("seabed", "target", "USV", "obstacle 1"):
        assert f'"name":"{trace}' in tt
    for name in ("data-collection", "target-tracking"):
        with Image.open(out / "views" / f"{name}.gif") as im:
            assert im.format == "GIF" and im.n_frames >= 2


def test_report_mentions_every_stage_and_the_orderings(
        tiny: tuple[Path, list[ProgressEvent]]) -> None:
    out, _ = tiny
    md = (out / "report.md").read_text()
    for s in STAGES:
        assert f"| {s} |" in md
    for heading in ("## What was run", "## Table II", "Orderings the paper claims",
                    "## Tracking experiment", "## Tuning run", "## Figures", "## 3D views",
                    "## Discussion"):
        assert heading in md
    assert UNTRAINED_LABEL in md
    checks = json.loads((out / "table2" / "orderings.json").read_text())
    assert all(c["holds"] in (True, False, None) for c in checks["auvlab"])
    assert all(c["holds"] is True for c in checks["paper"])
    # every claim's verdict on auvlab's numbers is in the report
    verdicts = md.split("### Orderings the paper claims")[1].split("\n\n")[1]
    lines = [x for x in verdicts.splitlines() if x.startswith("| ")]
    assert len(lines) == len(checks["auvlab"]) + 1  # the header, then one row per claim
    html = (out / "report.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and "<table>" in html
    assert 'src="figures/fig6.png"' in html


def test_rerun_skips_done_stages(tiny: tuple[Path, list[ProgressEvent]]) -> None:
    out, _ = tiny
    before = (out / "figures" / "fig5.png").read_bytes()
    events: list[ProgressEvent] = []
    res = reproduce(out, budget="tiny", progress=events.append)
    assert res.ran == () and res.skipped == STAGES
    assert {e.status for e in events} == {"skip"}
    assert (out / "figures" / "fig5.png").read_bytes() == before


def test_unfinished_stage_is_redone_and_figures_are_deterministic(
        tiny: tuple[Path, list[ProgressEvent]]) -> None:
    out, _ = tiny
    before = {p.name: p.read_bytes() for p in (out / "figures").glob("*.png")}
    (out / "figures" / ".done.json").unlink()
    (out / "report" / ".done.json").unlink()
    res = reproduce(out, budget="tiny")
    assert res.ran == ("figures", "report")
    after = {p.name: p.read_bytes() for p in (out / "figures").glob("*.png")}
    assert after == before


def test_other_settings_are_refused(tiny: tuple[Path, list[ProgressEvent]]) -> None:
    out, _ = tiny
    with pytest.raises(ConfigError, match="other settings"):
        reproduce(out, budget="tiny", seed=7)


def test_quick_without_shipped_policies_names_them(tmp_path: Path) -> None:
    manifest = tmp_path / "manifest.json"
    manifest.write_text('{"format": "auvlab.PolicyManifest/1", "policies": []}')
    with pytest.raises(AuvlabError, match=r"data-collection-s-surface-es.*auvlab train-shipped"):
        reproduce(tmp_path / "out", manifest=manifest)
    assert not (tmp_path / "out").exists()  # failed before writing anything
