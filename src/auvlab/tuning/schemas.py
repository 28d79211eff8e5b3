"""Schemas of the tuning loop: the declared parameter space and the advisor's bounded proposal.

The model's output is data, never code: it is parsed into :class:`Proposal`, whose validators
reject unknown or out-of-stage parameter names (the error text goes back to the model as the
re-ask, after instructor's ``reask.py``), and :func:`apply_proposal` clamps every value to its
declared bounds, recording each clamp (paper Sec. III-C, Fig. 2 "Parser").
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

__all__ = [
    "ParamKind",
    "Op",
    "Bottleneck",
    "ParamSpec",
    "ParamSpace",
    "Change",
    "Proposal",
    "Clamp",
    "Applied",
    "apply_proposal",
    "MAX_REASON_CHARS",
]

ParamKind = Literal["reward_weight", "controller_gain"]
Op = Literal["mul", "set"]
Bottleneck = Literal["reward", "controller", "both", "none"]

MAX_REASON_CHARS = 2000
"""Longer free text from a model is cut (and marked) so one reply cannot flood the next prompt."""


class ParamSpec(BaseModel):
    """One tunable parameter: a reward weight λ_i (paper Eq. (7)) or an S-surface gain ζ (Eq. (8)).

    Args:
        name: unique name, e.g. ``"reward.waypoint"`` or ``"yaw.zeta1"``.
        kind: ``"reward_weight"`` (λ) or ``"controller_gain"`` (ζ or a baseline's gain).
        default: starting value.
        lower: smallest allowed value (> 0: multiplicative steps need a positive value).
        upper: largest allowed value.
        ops: the operations the advisor may use on it.
        channel: for controller gains, the tracking channel it acts on (``"yaw"``, ``"depth"``).
        role: for S-surface gains, ``"zeta1"`` (error gain) or ``"zeta2"`` (error-rate gain).
        description: physical meaning, shown to the advisor as domain expertise.
        log: search on a log scale (Optuna); gains and weights span decades.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.\-]+$")
    kind: ParamKind
    default: float
    lower: float = Field(gt=0.0)
    upper: float
    ops: tuple[Op, ...] = ("mul", "set")
    channel: str | None = None
    role: str | None = None
    description: str = ""
    log: bool = True

    @model_validator(mode="after")
    def _bounds(self) -> ParamSpec:
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)) or self.upper < self.lower:
            raise ValueError(f"{self.name}: need finite lower <= upper, got "
                             f"{self.lower}, {self.upper}")
        if not self.lower <= self.default <= self.upper:
            raise ValueError(f"{self.name}: default {self.default} outside "
                             f"[{self.lower}, {self.upper}]")
        if not self.ops:
            raise ValueError(f"{self.name}: at least one op is needed")
        return self


class ParamSpace(BaseModel):
    """The declared parameter space: every name an advisor may touch, with bounds."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    specs: tuple[ParamSpec, ...]

    @field_validator("specs")
    @classmethod
    def _unique(cls, v: tuple[ParamSpec, ...]) -> tuple[ParamSpec, ...]:
        names = [s.name for s in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate parameter names: {dup}")
        return v

    def __getitem__(self, name: str) -> ParamSpec:
        for s in self.specs:
            if s.name == name:
                return s
        raise KeyError(name)

    @property
    def names(self) -> list[str]:
        """All names, in declaration order."""
        return [s.name for s in self.specs]

    def defaults(self) -> dict[str, float]:
        """The starting parameters, by name."""
        return {s.name: s.default for s in self.specs}

    def of_kind(self, kinds: Iterable[str]) -> list[ParamSpec]:
        """Specs of the given kinds, in declaration order."""
        ks = set(kinds)
        return [s for s in self.specs if s.kind in ks]

    def split(self, params: Mapping[str, float]) -> dict[str, dict[str, float]]:
        """``{"lambda": {...}, "zeta": {...}}``: reward weights and controller gains by name."""
        out: dict[str, dict[str, float]] = {"lambda": {}, "zeta": {}}
        for s in self.specs:
            out["lambda" if s.kind == "reward_weight" else "zeta"][s.name] = float(params[s.name])
        return out


class Change(BaseModel):
    """One change to one parameter: ``value`` multiplies (``"mul"``) or replaces (``"set"``) it."""

    model_config = ConfigDict(extra="forbid")

    name: str
    op: Op
    value: float
    reason: str = ""

    @field_validator("value")
    @classmethod
    def _finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("value must be a finite number")
        return v

    @field_validator("reason")
    @classmethod
    def _cut(cls, v: str) -> str:
        return _cut(v)

    @model_validator(mode="after")
    def _positive(self) -> Change:
        if self.value <= 0:
            raise ValueError(f"{self.name}: value must be > 0 for op {self.op!r} "
                             f"(got {self.value})")
        return self


class Proposal(BaseModel):
    """The advisor's decision for one iteration (Fig. 2's Selector and Parser output).

    Validation context (optional): ``space`` (:class:`ParamSpace`) and ``allowed`` (names the
    current stage may change). With them, unknown names, names outside the stage and ops a
    parameter does not allow are errors whose text names the valid choices.
    """

    model_config = ConfigDict(extra="ignore")

    changes: list[Change] = Field(default_factory=list)
    bottleneck: Bottleneck = "none"
    terminate: bool = False
    reason: str = ""

    @field_validator("reason")
    @classmethod
    def _cut(cls, v: str) -> str:
        return _cut(v)

    @field_validator("changes")
    @classmethod
    def _known(cls, v: list[Change], info: ValidationInfo) -> list[Change]:
        ctx = info.context or {}
        space: ParamSpace | None = ctx.get("space")
        if space is None:
            return v
        allowed = set(ctx.get("allowed") or space.names)
        seen: set[str] = set()
        for c in v:
            if c.name not in space.names:
                raise ValueError(
                    f"unknown parameter {c.name!r}; valid names: {sorted(allowed)}"
                )
            if c.name not in allowed:
                raise ValueError(
                    f"parameter {c.name!r} may not change in this stage; valid: {sorted(allowed)}"
                )
            if c.op not in space[c.name].ops:
                raise ValueError(f"{c.name}: op {c.op!r} not allowed "
                                 f"(allowed: {space[c.name].ops})")
            if c.name in seen:
                raise ValueError(f"parameter {c.name!r} changed twice; give one change per name")
            seen.add(c.name)
        return v

    def describe(self) -> str:
        """A short human-readable form, e.g. ``"yaw.zeta1*=10, reward.waypoint=40"``."""
        parts = [f"{c.name}*={c.value:g}" if c.op == "mul" else f"{c.name}={c.value:g}"
                 for c in self.changes]
        return ", ".join(parts) if parts else "no change"


@dataclass(frozen=True, slots=True)
class Clamp:
    """A requested value that was outside its bounds and what was applied instead."""

    name: str
    requested: float
    applied: float
    bound: Literal["lower", "upper"]


@dataclass(frozen=True, slots=True)
class Applied:
    """The result of applying a proposal: the new parameters and every clamp made."""

    params: dict[str, float]
    clamps: tuple[Clamp, ...]


def apply_proposal(params: Mapping[str, float], proposal: Proposal, space: ParamSpace) -> Applied:
    """Apply ``proposal`` to ``params`` inside ``space``'s bounds; nothing is executed.

    Args:
        params: current values by name (not modified).
        proposal: a validated proposal (names must exist in ``space``).
        space: the declared parameter space.

    Returns:
        The new parameters and the clamps applied (never silent).

    Raises:
        KeyError: a change names a parameter missing from ``space`` (validate first).
    """
    new = {k: float(v) for k, v in params.items()}
    clamps: list[Clamp] = []
    for c in proposal.changes:
        spec = space[c.name]
        want = new[c.name] * c.value if c.op == "mul" else c.value
        got = min(max(want, spec.lower), spec.upper)
        if got != want:
            clamps.append(Clamp(c.name, want, got, "lower" if want < spec.lower else "upper"))
        new[c.name] = got
    return Applied(new, tuple(clamps))


def _cut(text: str) -> str:
    if len(text) <= MAX_REASON_CHARS:
        return text
    return text[:MAX_REASON_CHARS] + " …[truncated]"
