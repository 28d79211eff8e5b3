"""Task requirements, human preferences and tracking specs (a user-editable TOML), and Υ.

The default file is ``tuning/prompts/preferences.toml`` (data-collection task). The utility Υ of
paper Eq. (9) is declared here: the weighted mean over requirements of ``min(value/target, 1)``
(goal ``"higher"``) or ``min(target/value, 1)`` (goal ``"lower"``), so Υ = 1 exactly when every
requirement is met and a missing or non-finite metric scores 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Literal

from pydantic import Field

from auvlab.config import StrictModel, load_toml, validate

__all__ = [
    "Requirement",
    "ChannelSpec",
    "Preferences",
    "RequirementStatus",
    "load_preferences",
    "requirement_status",
    "utility",
]


class Requirement(StrictModel):
    """One task requirement on a metric.

    Args:
        metric: metric name (evaluation metric or ``"<channel>.<feature>"``).
        goal: ``"higher"`` or ``"lower"`` is better.
        target: the value to reach (> 0).
        weight: weight in Υ.
        term: the reward weight (parameter name) that mainly drives this metric, if any.
        description: meaning and unit.
    """

    metric: str
    goal: Literal["higher", "lower"]
    target: float = Field(gt=0.0)
    weight: float = Field(default=1.0, gt=0.0)
    term: str | None = None
    description: str = ""


class ChannelSpec(StrictModel):
    """Tracking specification (maxima) of one controller channel; None = no limit.

    Field names and units are those of :func:`auvlab.control.metrics.channel_features` (see
    :data:`~auvlab.control.metrics.METRIC_DOC`), so a spec reads against the features directly.
    """

    rise_time: float | None = Field(default=None, gt=0.0, description="[s]")
    overshoot: float | None = Field(default=None, ge=0.0, description="[% of the change]")
    settling_time: float | None = Field(default=None, gt=0.0, description="[s]")
    oscillation_index: float | None = Field(
        default=None, ge=0.0, description="error zero crossings [1/min]")
    nrmse: float | None = Field(default=None, gt=0.0, description="rmse / std(reference) [-]")
    lag: float | None = Field(
        default=None, gt=0.0, description="[s]; judged only for references without holds")
    description: str = ""


class Preferences(StrictModel):
    """What the user wants (paper Fig. 2: task requirements, human preferences)."""

    task: str
    description: str = ""
    preferences: list[str] = Field(default_factory=list)
    requirements: list[Requirement] = Field(default_factory=list)
    tracking: dict[str, ChannelSpec] = Field(default_factory=dict)
    terms: dict[str, str] = Field(default_factory=dict)


def load_preferences(path: str | Path | None = None) -> Preferences:
    """Load a preferences TOML; None loads the shipped default (data-collection task).

    Raises:
        ConfigError: missing file, bad TOML or an invalid field (named).
    """
    if path is not None:
        return load_toml(Preferences, path)
    import tomllib

    text = resources.files("auvlab.tuning").joinpath("prompts/preferences.toml").read_text()
    return validate(Preferences, tomllib.loads(text), prefix="preferences")


@dataclass(frozen=True, slots=True)
class RequirementStatus:
    """How one requirement stands: its value, score in [0, 1] and whether it is met."""

    requirement: Requirement
    value: float | None
    score: float

    @property
    def met(self) -> bool:
        """True when the target is reached."""
        return self.score >= 1.0


def requirement_status(prefs: Preferences, metrics: Mapping[str, float]) -> list[RequirementStatus]:
    """Score every requirement against ``metrics`` (missing or non-finite values score 0)."""
    out = []
    for r in prefs.requirements:
        v = metrics.get(r.metric)
        if v is None or not math.isfinite(v):
            out.append(RequirementStatus(r, None, 0.0))
            continue
        if r.goal == "higher":
            s = max(v, 0.0) / r.target
        else:
            s = r.target / v if v > 0 else 1.0
        out.append(RequirementStatus(r, float(v), min(s, 1.0)))
    return out


def utility(prefs: Preferences, metrics: Mapping[str, float]) -> float:
    """Υ: the weighted mean requirement score in [0, 1] (1.0 if there are no requirements)."""
    st = requirement_status(prefs, metrics)
    if not st:
        return 1.0
    w = sum(s.requirement.weight for s in st)
    return sum(s.requirement.weight * s.score for s in st) / w
