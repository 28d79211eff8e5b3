"""examples/: every config validates and every script starts (README commands use them)."""

from __future__ import annotations

from pathlib import Path

import pytest

from auvlab.config import load_toml
from auvlab.rl.config import TrainConfig, resolve

EXAMPLES = sorted((Path(__file__).parents[1] / "examples").glob("*.toml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_config_validates(path: Path) -> None:
    cfg = resolve(load_toml(TrainConfig, path))
    assert cfg.steps > 0


def test_there_are_examples() -> None:
    assert EXAMPLES


def test_compare_advisors_script_parses_its_arguments() -> None:
    import subprocess
    import sys

    script = Path(__file__).parents[1] / "examples" / "compare_advisors.py"
    res = subprocess.run([sys.executable, str(script), "--help"], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0 and "--out" in res.stdout
