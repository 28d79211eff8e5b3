"""Shared test setup: one torch thread (2 shared cores), repository paths."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"


def pytest_configure(config: pytest.Config) -> None:
    try:
        import torch
    except ImportError:  # torch is a declared dependency; tolerate its absence in pure-sim runs
        return
    torch.set_num_threads(1)
