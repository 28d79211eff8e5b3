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


def test_sonar_workload_counts_the_batch_of_vehicles() -> None:
    rec = compare(SRC, "sonar", rounds=2, seconds=0.05, n_envs=16)
    assert rec["unit"] == "vehicles_per_s" and rec["n_envs"] == 16
    assert rec["baseline_median"] > 100 and rec["current_median"] > 100


def test_env_kernel_workload_counts_vehicle_substeps() -> None:
    """The VectorEnv's compiled sub-steps alone: 2 AUVs x n_envs x 20 sub-steps per call."""
    rec = compare(SRC, "env-kernel", rounds=2, seconds=0.05, n_envs=4)
    assert rec["unit"] == "vehicle_substeps_per_s" and rec["n_envs"] == 4
    assert rec["baseline_median"] > 1e3 and rec["current_median"] > 1e3


def test_in_sea_workload_counts_1024_vehicles_20_sub_steps() -> None:
    """The full sub-step with waves (issue 3's goal): 20 sub-steps of 1024 vehicles per call."""
    rec = compare(SRC, "in-sea", rounds=2, seconds=0.05, threads=2)
    assert rec["unit"] == "vehicle_substeps_per_s" and rec["threads"] == 2
    assert rec["baseline_median"] > 1e4 and rec["current_median"] > 1e4


def _baseline(tmp_path: Path, init: str) -> Path:
    """A fake baseline checkout whose ``auvlab/__init__.py`` is ``init``."""
    pkg = tmp_path / "auvlab"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(init)
    return tmp_path


@pytest.mark.parametrize("safe_path", [False, True])
def test_a_failing_baseline_is_reported_with_its_error(tmp_path: Path, safe_path: bool,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """Also under PYTHONSAFEPATH (no script folder on sys.path): the worker must import the
    baseline's package, never fall back to this checkout's."""
    if safe_path:
        monkeypatch.setenv("PYTHONSAFEPATH", "1")
    base = _baseline(tmp_path, "raise ImportError('baseline is broken')\n")
    with pytest.raises(AuvlabError, match="baseline: ImportError: baseline is broken"):
        compare(base, "single-env", rounds=2, seconds=0.05)


def test_a_chatty_baseline_does_not_hang(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """200 kB on stderr (more than a pipe holds) before failing: reported, not a deadlock (a
    worker blocked on a full pipe would end as 'no answer' after the timeout)."""
    import auvlab.bench_ab as ab

    monkeypatch.setattr(ab, "_READY_TIMEOUT_S", 60.0)
    base = _baseline(tmp_path, "import sys\nsys.stderr.write('w' * 200_000 + '\\n')\n"
                               "raise ImportError('after the noise')\n")
    with pytest.raises(AuvlabError, match="after the noise"):
        compare(base, "single-env", rounds=2, seconds=0.05)


def test_a_silent_baseline_times_out(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import auvlab.bench_ab as ab

    monkeypatch.setattr(ab, "_READY_TIMEOUT_S", 3.0)
    base = _baseline(tmp_path, "import time\ntime.sleep(600)\n")
    with pytest.raises(AuvlabError, match="baseline: no answer within 3 s"):
        compare(base, "single-env", rounds=2, seconds=0.05)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"workload": "warp-drive"}, "workload"),
    ({"rounds": 1}, "rounds"),
    ({"seconds": 0.0}, "seconds"),
    ({"threads": 0}, "threads"),
])
def test_bad_arguments_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError) as exc:
        compare(SRC, **kwargs)
    assert exc.value.field == field
