"""``auvlab bench ab``: two checkouts timed in strict alternation."""

from __future__ import annotations

from pathlib import Path

import pytest

import auvlab
from auvlab.bench_ab import compare
from auvlab.errors import AuvlabError, ConfigError

SRC = Path(auvlab.__file__).resolve().parents[1]


def test_self_comparison_runs_both_sides_and_reports_ratios() -> None:
    """This checkout against itself: every round timed on both sides; ratios near 1 (loose:
    the machine is shared) and ordered quartiles."""
    rec = compare(SRC, "closed-loop", rounds=3, seconds=0.05)
    assert rec["unit"] == "vehicle_substeps_per_s" and rec["rounds"] == 3
    assert rec["baseline_median"] > 1e3 and rec["current_median"] > 1e3
    assert rec["ratio_q1"] <= rec["ratio_median"] <= rec["ratio_q3"]
    assert 0.2 < rec["ratio_median"] < 5.0


def test_a_failing_baseline_is_reported_with_its_error(tmp_path: Path) -> None:
    pkg = tmp_path / "auvlab"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("raise ImportError('baseline is broken')\n")
    with pytest.raises(AuvlabError, match="baseline: ImportError: baseline is broken"):
        compare(tmp_path, "single-env", rounds=2, seconds=0.05)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"workload": "warp-drive"}, "workload"),
    ({"rounds": 1}, "rounds"),
])
def test_bad_arguments_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError) as exc:
        compare(SRC, **kwargs)
    assert exc.value.field == field
