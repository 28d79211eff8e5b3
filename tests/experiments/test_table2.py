"""Table II: the paper's numbers, the orderings check (reported, never assumed), the Markdown."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from auvlab.errors import AuvlabError
from auvlab.experiments.table2 import (
    COLUMNS,
    ROWS,
    check_orderings,
    paper_table2,
    require_shipped,
    table2_markdown,
)


def test_paper_table_transcribed() -> None:
    rows = paper_table2()
    assert [(r["controller"], r["sea"]) for r in rows] == list(ROWS)
    for r in rows:
        assert set(COLUMNS) <= set(r)
    pvs_ves = rows[-1]
    assert (pvs_ves["ssn_mean"], pvs_ves["ec_mean"], pvs_ves["dt_mean"]) == (6.5, 247.1, 517.8)
    assert rows[0]["ssn_mean"] == 15.7 and rows[0]["ssn_std"] == 6.4


def test_every_claim_holds_on_the_papers_numbers() -> None:
    # auvlab's reading of each claim must at least agree with the paper's own table.
    checks = check_orderings(paper_table2())
    assert len(checks) >= 6
    assert all(c["holds"] is True for c in checks), [c["id"] for c in checks if not c["holds"]]


def test_a_failing_ordering_is_reported_as_failing() -> None:
    rows = copy.deepcopy(paper_table2())
    for r in rows:
        if r["controller"] == "pid" and r["sea"] == "ves":
            r["dt_mean"] = 0.0  # PID better than S-surface under VES: contradicts the paper
        if r["controller"] == "pvs" and r["sea"] == "es":
            r["dt_mean"] = 1.0
    by_id = {c["id"]: c for c in check_orderings(rows)}
    assert by_id["ves_pid_degrades_more"]["holds"] is False
    assert by_id["es_pvs_longer_danger_time"]["holds"] is False
    assert by_id["es_s_surface_close_to_ideal"]["holds"] is True
    md = table2_markdown(rows, paper_table2(), {"auvlab": list(by_id.values()),
                                               "paper": check_orderings(paper_table2())})
    assert "**fails**" in md and "holds" in md
    assert "2 fail" in md


def test_undefined_claims_are_undetermined() -> None:
    rows = copy.deepcopy(paper_table2())
    rows[0]["ssn_mean"] = 0.0  # Ideal SSN 0: the ratio is undefined
    rows = [r for r in rows if not (r["controller"] == "pvs" and r["sea"] == "ves")]
    by_id = {c["id"]: c for c in check_orderings(rows)}
    assert by_id["es_s_surface_close_to_ideal"]["holds"] is None
    assert by_id["ves_pvs_fails"]["holds"] is None


def test_missing_shipped_policy_names_the_command(tmp_path: Path) -> None:
    manifest = tmp_path / "manifest.json"
    manifest.write_text('{"format": "auvlab.PolicyManifest/1", "policies": []}')
    with pytest.raises(AuvlabError, match=r"data-collection-pid-ves.*auvlab train-shipped"):
        require_shipped(["data-collection-pid-ves"], manifest)
