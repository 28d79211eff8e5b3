"""Bounded memory of (parameters → metrics → summary) records for Parameter Tracking.

The paper keeps the vision model's context short with a memory module (Sec. III-C); ControlAgent
keeps only parameters and metrics per attempt. Here the memory holds the latest ``size`` records
plus the best one by utility Υ, so old history cannot overload the prompt.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["MemoryRecord", "Memory"]


@dataclass(frozen=True, slots=True)
class MemoryRecord:
    """One past iteration as the advisor remembers it.

    Attributes:
        iteration: iteration number.
        params: parameter values by name.
        metrics: metrics (task metrics and ``"<channel>.<feature>"`` tracking features).
        utility: Υ of the iteration.
        summary: the Parameter Tracking summary written then (or the decision's reason).
    """

    iteration: int
    params: Mapping[str, float]
    metrics: Mapping[str, float]
    utility: float
    summary: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"iteration": self.iteration, "params": dict(self.params),
                "metrics": dict(self.metrics), "utility": self.utility, "summary": self.summary}


@dataclass(slots=True)
class Memory:
    """The latest ``size`` records plus the best by utility.

    Args:
        size: how many latest records to keep (>= 1).
    """

    size: int = 3
    _records: list[MemoryRecord] = field(default_factory=list)

    def add(self, record: MemoryRecord) -> None:
        """Remember ``record``; older records beyond the bound are forgotten (the best is kept)."""
        self._records.append(record)
        best = self.best()
        latest = self._records[-self.size:]
        self._records = ([best] if best is not None and best not in latest else []) + latest

    def extend(self, records: Iterable[MemoryRecord]) -> None:
        """Add several records in order."""
        for r in records:
            self.add(r)

    def best(self) -> MemoryRecord | None:
        """The record with the highest utility (earliest on ties), or None."""
        if not self._records:
            return None
        return max(reversed(self._records), key=lambda r: r.utility)

    def records(self) -> list[MemoryRecord]:
        """The kept records, oldest first."""
        return sorted(self._records, key=lambda r: r.iteration)
