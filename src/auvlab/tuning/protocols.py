"""The three callables the loop is generic over, and the small records they return.

One iteration (issue 7 item 2) is ``train`` (or continue) the policy with the current λ and ζ →
``evaluate`` it → ``track``: run the tracking experiment on references taken from that run. The
loop needs nothing else from the simulator, the RL code or the tracking experiment.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

__all__ = [
    "IterationState",
    "TrainResult",
    "Evaluation",
    "ChannelTracking",
    "TrackingResult",
    "Train",
    "Evaluate",
    "Track",
]


@dataclass(frozen=True, slots=True)
class IterationState:
    """Where the loop stands when it calls the injected callables.

    Attributes:
        iteration: 0-based iteration number over the whole run.
        stage: ``"ideal"`` (preliminary reward-only stage, no control characteristics) or
            ``"controlled"``.
        ideal: True in the Ideal setting: the policy moves the vehicle directly.
        seed: the run seed.
        checkpoint: the latest policy checkpoint: before ``train``, the previous iteration's
            (None at the start: train from scratch); for ``evaluate`` and ``track``, the one
            ``train`` just returned.
    """

    iteration: int
    stage: str
    ideal: bool
    seed: int
    checkpoint: str | None = None


@dataclass(frozen=True, slots=True)
class TrainResult:
    """A training run's log.

    Attributes:
        series: per-metric values over training, oldest first (e.g. per episode):
            ``{"ssn": [...], "danger_time": [...]}``. The context summarises each as 10-point
            mean/std series.
        higher_is_better: direction of each series; missing names default to True.
        checkpoint: path of the trained policy, passed back as ``IterationState.checkpoint``.
        info: anything else JSON-serialisable worth recording (steps, wall time).
    """

    series: Mapping[str, list[float]]
    higher_is_better: Mapping[str, bool] = field(default_factory=dict)
    checkpoint: str | None = None
    info: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Evaluation:
    """Evaluation of the trained policy.

    Attributes:
        metrics: scalar task metrics by name (``"ssn"``, ``"energy_kj"``, ``"danger_time"``).
        trajectories: optional 2-D projections for the summary figure:
            ``{"auv0": [[x0, x1, ...], [y0, y1, ...]]}`` in metres.
    """

    metrics: Mapping[str, float]
    trajectories: Mapping[str, list[list[float]]] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class ChannelTracking:
    """Tracking performance of one controller channel.

    Attributes:
        features: numeric features (:func:`auvlab.control.metrics.channel_features`, units in
            :data:`~auvlab.control.metrics.METRIC_DOC`); always sent with the plot because
            LLMs misread plots.
        plot: path of the reference-vs-response PNG, or None.
    """

    features: Mapping[str, float]
    plot: Path | None = None


@dataclass(frozen=True, slots=True)
class TrackingResult:
    """The tracking experiment's result, by channel (``"yaw"``, ``"depth"``).

    Attributes:
        channels: per-channel features and plot.
        info: anything JSON-serialisable the iteration record should keep (e.g. where the
            reference came from); written as the record's ``tracking_info``.
    """

    channels: Mapping[str, ChannelTracking]
    info: Mapping[str, Any] = field(default_factory=dict)


class Train(Protocol):
    """Train (or continue training) the policy with ``params`` for ``budget`` steps."""

    def __call__(
        self, params: Mapping[str, float], budget: int, workdir: Path, state: IterationState
    ) -> TrainResult: ...


class Evaluate(Protocol):
    """Evaluate the policy just trained; return its metrics (a plain mapping is accepted)."""

    def __call__(
        self, params: Mapping[str, float], train: TrainResult, workdir: Path, state: IterationState
    ) -> Evaluation | Mapping[str, float]: ...


class Track(Protocol):
    """Run the tracking experiment with the controller gains in ``params``."""

    def __call__(
        self, params: Mapping[str, float], workdir: Path, state: IterationState
    ) -> TrackingResult: ...
