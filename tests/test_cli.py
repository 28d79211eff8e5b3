"""The ``auvlab`` command as a user runs it: subprocesses, exit codes, one-line errors."""

from __future__ import annotations

import subprocess
import sys


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "auvlab", *args], capture_output=True, text=True, timeout=600
    )


def test_help_lists_commands() -> None:
    res = run("--help")
    assert res.returncode == 0
    assert "bench" in res.stdout


def test_unknown_option_exits_2() -> None:
    res = run("bench", "sim", "--no-such-option")
    assert res.returncode == 2
