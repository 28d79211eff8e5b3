"""LLM-enhanced joint optimisation of reward weights and controller gains (paper Sec. III-C).

Modules: :mod:`~auvlab.tuning.schemas` (parameter space, bounded proposal), :mod:`.protocols`
(the injected ``train``/``evaluate``/``track`` callables; tracking features come from
:func:`auvlab.control.metrics.channel_features`), :mod:`.preferences` (requirements TOML,
utility Υ), :mod:`.context` (Fig. 2 context), :mod:`.memory`, :mod:`.templates`
(``prompts/*.md``), :mod:`.client` (OpenAI-compatible), :mod:`.transcript` (JSONL, redaction,
replay), :mod:`.advisors` (openai, heuristic, optuna), :mod:`.loop` (:func:`run_tuning`),
:mod:`.figures` (Fig. 3-style summary). The real-task adapters are
:mod:`auvlab.experiments.tune`.
"""

from __future__ import annotations

from auvlab.tuning.advisors import HeuristicAdvisor, OpenAIAdvisor, OptunaAdvisor, make_advisor
from auvlab.tuning.config import TuneConfig
from auvlab.tuning.loop import Stage, TuningProblem, TuningResult, default_stages, run_tuning
from auvlab.tuning.preferences import Preferences, load_preferences
from auvlab.tuning.protocols import (
    ChannelTracking,
    Evaluation,
    IterationState,
    TrackingResult,
    TrainResult,
)
from auvlab.tuning.schemas import ParamSpace, ParamSpec, Proposal

__all__ = [
    "TuneConfig",
    "run_tuning",
    "TuningProblem",
    "TuningResult",
    "Stage",
    "default_stages",
    "make_advisor",
    "OpenAIAdvisor",
    "HeuristicAdvisor",
    "OptunaAdvisor",
    "ParamSpec",
    "ParamSpace",
    "Proposal",
    "Preferences",
    "load_preferences",
    "IterationState",
    "TrainResult",
    "Evaluation",
    "ChannelTracking",
    "TrackingResult",
]
