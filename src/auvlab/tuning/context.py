"""The advisor's context, as in paper Fig. 2, built from numbers and rendered as plain text.

Sections: environment abstract (from a dict of config facts), task requirements and human
preferences (TOML), domain expertise (meaning of ζ1, ζ2 per channel and of each reward term), λ
with the reward terms, the training log as 10-point mean/std series tagged ``[HGH]``/``[LOW]``
(the ERFSL format), tracking features per channel (the numbers always go with the plots), and
the bounded memory. Paths never enter the text, so a replayed run asks byte-identical prompts.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auvlab.control.metrics import METRIC_DOC
from auvlab.tuning.memory import MemoryRecord
from auvlab.tuning.preferences import Preferences, RequirementStatus
from auvlab.tuning.protocols import TrackingResult, TrainResult
from auvlab.tuning.schemas import ParamSpace

__all__ = [
    "SeriesSummary",
    "Context",
    "summarise_series",
    "summarise_log",
    "environment_abstract",
    "domain_expertise",
    "ZETA_MEANING",
]

ZETA_MEANING = {
    "zeta1": ("error gain ζ1 of the S-surface u = 2/(1+exp(-ζ1 e - ζ2 ė)) - 1 (paper Eq. (8)): "
              "larger = stiffer, faster response, but more overshoot and fin saturation; "
              "too small = sluggish, large lag and steady error"),
    "zeta2": ("error-rate gain ζ2 of the S-surface: damping; larger = less overshoot and "
              "oscillation, slower settling if excessive and more sensitive to noise in ė"),
}


@dataclass(frozen=True, slots=True)
class SeriesSummary:
    """One training-log metric as 10 chunk means and standard deviations (ERFSL format)."""

    name: str
    higher_is_better: bool
    avg: tuple[float, ...]
    std: tuple[float, ...]

    def render(self) -> str:
        """``[HGH] ssn | AVG: 0.1, 0.7, ... | STD: ...``."""
        tag = "[HGH]" if self.higher_is_better else "[LOW]"
        a = ", ".join(f"{v:.4g}" for v in self.avg)
        s = ", ".join(f"{v:.3g}" for v in self.std)
        return f"{tag} {self.name} | AVG: {a} | STD: {s}"


def summarise_series(name: str, values: Sequence[float], higher_is_better: bool = True,
                     points: int = 10) -> SeriesSummary:
    """Split ``values`` into ``points`` consecutive chunks and give each chunk's mean and std.

    Args:
        name: metric name.
        values: the series, oldest first (fewer than ``points`` values give one per value).
        higher_is_better: direction tag.
        points: number of chunks (ERFSL: 10).
    """
    v = np.asarray(list(values), dtype=float)
    if v.size == 0:
        return SeriesSummary(name, higher_is_better, (), ())
    chunks = np.array_split(v, min(points, v.size))
    return SeriesSummary(name, higher_is_better, tuple(float(c.mean()) for c in chunks),
                         tuple(float(c.std()) for c in chunks))


def summarise_log(result: TrainResult, points: int = 10) -> list[SeriesSummary]:
    """ERFSL summaries of every series in a training log, in its order."""
    return [summarise_series(k, v, result.higher_is_better.get(k, True), points)
            for k, v in result.series.items()]


def environment_abstract(facts: Mapping[str, Any], prefix: str = "") -> str:
    """Bullet list of config facts (nested dicts become dotted names).

    Args:
        facts: e.g. ``{"sea": {"preset": "ES", "max_water_speed_m_s": 2.0}, ...}``.
        prefix: name prefix (used in recursion).
    """
    lines = []
    for k, v in facts.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            lines.append(environment_abstract(v, prefix=f"{name}."))
        else:
            lines.append(f"- {name}: {_fmt(v)}")
    return "\n".join(x for x in lines if x)


def domain_expertise(space: ParamSpace, prefs: Preferences) -> str:
    """Meaning of every parameter: ζ1/ζ2 per channel, each reward term, any spec description."""
    lines = []
    for s in space.specs:
        text = s.description or prefs.terms.get(s.name, "")
        if s.kind == "controller_gain" and s.role in ZETA_MEANING:
            text = f"{s.channel or ''} channel, {ZETA_MEANING[s.role]}. {text}".strip()
        lines.append(f"- {s.name} ({s.kind}, bounds [{s.lower:g}, {s.upper:g}], "
                     f"ops {'/'.join(s.ops)}): {text or 'no description'}")
    for ch, spec in prefs.tracking.items():
        if spec.description:
            lines.append(f"- tracking channel {ch}: {spec.description}")
    return "\n".join(lines)


@dataclass(frozen=True, slots=True)
class Context:
    """Everything an advisor may use for one decision.

    Attributes:
        iteration: iteration number.
        stage: ``"ideal"`` or ``"controlled"``.
        ideal: True in the Ideal setting (no controller; tracking is absent).
        space: the declared parameter space.
        allowed: names the advisor may change in this stage.
        params: current values by name.
        metrics: evaluation metrics and ``"<channel>.<feature>"`` tracking features.
        utility: Υ of this iteration.
        status: per-requirement status.
        log: ERFSL summaries of the training log.
        tracking: tracking result (None in the Ideal stage).
        memory: the bounded memory (latest records plus the best), oldest first.
        history: every earlier (params, utility) pair of this run, oldest first (Optuna).
        preferences: task requirements and preferences.
        env_abstract: the rendered environment abstract.
    """

    iteration: int
    stage: str
    ideal: bool
    space: ParamSpace
    allowed: tuple[str, ...]
    params: Mapping[str, float]
    metrics: Mapping[str, float]
    utility: float
    status: tuple[RequirementStatus, ...]
    log: tuple[SeriesSummary, ...]
    tracking: TrackingResult | None
    memory: tuple[MemoryRecord, ...]
    history: tuple[tuple[Mapping[str, float], float], ...]
    preferences: Preferences
    env_abstract: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)

    def sections(self) -> dict[str, str]:
        """The context as named plain-text sections for the prompt templates."""
        prefs = self.preferences
        reqs = "\n".join(
            f"- {s.requirement.metric} ({s.requirement.goal} is better, target "
            f"{s.requirement.target:g}, weight {s.requirement.weight:g}"
            + (f", driven by {s.requirement.term}" if s.requirement.term else "")
            + f"): now {_fmt(s.value)} -> {'MET' if s.met else f'not met (score {s.score:.2f})'}"
            + (f". {s.requirement.description}" if s.requirement.description else "")
            for s in self.status
        ) or "(none declared)"
        lam = "\n".join(f"- {s.name} = {self.params[s.name]:.6g}: {prefs.terms.get(s.name, '')}"
                        for s in self.space.specs if s.kind == "reward_weight")
        zeta = "\n".join(f"- {s.name} = {self.params[s.name]:.6g}"
                         for s in self.space.specs if s.kind == "controller_gain")
        metrics = "\n".join(f"- {k} = {_fmt(v)}" for k, v in self.metrics.items())
        mem_lines = []
        best = max(self.memory, key=lambda r: r.utility) if self.memory else None
        for r in self.memory:
            p = ", ".join(f"{k}={v:.4g}" for k, v in r.params.items())
            m = ", ".join(f"{k}={v:.4g}" for k, v in r.metrics.items())
            tag = " (best so far)" if r is best else ""
            mem_lines.append(f"- iteration {r.iteration}{tag}: [{p}] -> [{m}], utility "
                             f"{r.utility:.4f}. Summary: {r.summary or '-'}")
        return {
            "iteration": str(self.iteration),
            "stage": self.stage + (" (Ideal setting: no control characteristics; reward "
                                   "weights only)" if self.ideal else
                                   " (controller-constrained)"),
            "environment": self.env_abstract or "(not given)",
            "task": f"{prefs.task}: {prefs.description}".strip(),
            "requirements": reqs,
            "preferences": "\n".join(f"- {p}" for p in prefs.preferences) or "(none)",
            "domain": domain_expertise(self.space, prefs),
            "weights": lam or "(none)",
            "gains": zeta or "(none)",
            "allowed": ", ".join(self.allowed) or "(none)",
            "training_log": "\n".join(s.render() for s in self.log) or "(no training log)",
            "metrics": metrics or "(none)",
            "utility": f"{self.utility:.4f}",
            "tracking": self.tracking_text(),
            "memory": "\n".join(mem_lines) or "(no earlier iterations)",
        }

    def tracking_text(self) -> str:
        """Numeric tracking features per channel with the gains and the channel's spec."""
        if self.tracking is None:
            return "(no tracking experiment in this stage)"
        lines = []
        keys: dict[str, None] = {}
        for ch, tr in self.tracking.channels.items():
            keys.update(dict.fromkeys(tr.features))
            gains = ", ".join(f"{s.role or s.name}={self.params[s.name]:.4g}"
                              for s in self.space.specs if s.channel == ch)
            feats = ", ".join(f"{k}={_fmt(float(v))}" for k, v in tr.features.items())
            spec = self.preferences.tracking.get(ch)
            limits = ""
            if spec is not None:
                lim = {k: v for k, v in spec.model_dump().items()
                       if k != "description" and v is not None}
                limits = " | spec (max): " + ", ".join(f"{k}<={v:g}" for k, v in lim.items())
            lines.append(f"- {ch} ({gains}): {feats}{limits}")
        lines.append("Feature meanings (n/a: does not apply to this reference): " + "; ".join(
            f"{k}: {METRIC_DOC[k]}" for k in keys if k in METRIC_DOC))
        return "\n".join(lines)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}" if np.isfinite(v) else "n/a"
    return "n/a" if v is None else str(v)
