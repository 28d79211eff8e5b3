"""3D data collection (paper Sec. IV; its ref. [11]): AUVs serve sensor nodes on the seabed.

Pure, batched task logic; the environment (``auvlab.envs``) moves the vehicles and calls, once
per RL step, :func:`step` (buffers, service, hovering, targets), :func:`reward_terms` and
:func:`update_metrics`. All arrays carry a leading batch axis ``n_envs``; positions are NED
[m] (x north, y east, z down = depth), the area is ``[0, area_x] × [0, area_y]``.

Task rules (FACTS.md, from the authors' demo with its bugs fixed):

* 60 nodes on the seabed, uniform in ``[10, 190]²``; each has a Poisson arrival rate drawn from
  {4, 6, 9, 12} per second and a buffer of 5000 (initially uniform in [0, 1000)). Arrivals that
  do not fit a full buffer are lost and counted as an overflow of that node in that step.
* Each AUV has its own target node (never shared). At reset the AUVs take the most urgent nodes
  (urgency = rate × buffer / 5000); after a service the best of ``urgency − 0.05 · distance``
  among the nodes no AUV targets.
* An AUV that is not hovering serves its target when the 3-D distance is < 18 m. The node's
  buffer then empties, and the AUV hovers (the environment holds station) for
  ``⌈Q · fill / R(d)⌉`` s, Q = 2 Mbit for a full buffer, R the acoustic link rate
  (:mod:`auvlab.tasks.acoustics`). When the hover ends it picks its next target.
* Reward (paper Eq. (7)): ``R = scale · Σ λ_i R_i`` over the terms of :func:`reward_terms`, with
  λ in :class:`RewardWeights` (the demo's (4000, 4000, 0.1, 6, 12, 500) / 100, plus a crash
  term of 10000 / 100). The waypoint term rewards progress toward the target rather than
  charging the distance, and a termination costs a crash penalty: with the demo's dense
  negative distance every step alive cost reward, so a trained policy learned to stop and to
  end episodes on the seabed (the demo never terminated, so it never met this).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field, ValidationInfo, field_validator

from auvlab.config import StrictModel
from auvlab.tasks.acoustics import AcousticLinkParams, link_rate
from auvlab.tasks.energy import EnergyParams
from auvlab.tasks.metrics import (
    CommonMetrics,
    auv_contact,
    common_summary,
    init_common,
    update_common,
)
from auvlab.tasks.placement import MAX_DRAWS, place_separated
from auvlab.tasks.rewards import (
    border_penalty,
    clip,
    depth_band_penalty,
    distances,
    proximity_penalty,
    weighted_sum,
)

__all__ = [
    "SeabedDepthFn",
    "RewardWeights",
    "DataCollectionConfig",
    "NodeField",
    "DataCollectionState",
    "DataCollectionEvents",
    "DataCollectionMetrics",
    "sample_node_field",
    "sample_start_positions",
    "reset",
    "urgency",
    "node_distances",
    "initial_targets",
    "select_targets",
    "add_arrivals",
    "hover_duration",
    "step",
    "reward_terms",
    "reward",
    "task_features",
    "init_metrics",
    "update_metrics",
    "summary",
]

SeabedDepthFn = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""Seabed depth lookup: horizontal positions (..., 2) [m] -> depth (...) [m, positive down]."""

class RewardWeights(StrictModel):
    """λ of paper Eq. (7) for data collection; field names equal the reward-term names.

    Each term has a fixed sign (see :func:`reward_terms`), so every weight is ≥ 0. Defaults: the
    demo code, where one weight (4000) served both the waypoint term and the service bonus,
    plus ``crash`` (not in the demo, which never terminated an episode).

    Per-step magnitude of each weighted term ``scale · λ_i · R_i`` with the defaults (1 s step):

    ==========  ===============================================  =============================
    term        per step                                          typical range
    ==========  ===============================================  =============================
    waypoint    +0.140 per metre closed on the target            +0.21 at 1.5 m/s, +0.32 at
                                                                  2.3 m/s (−0.14/m moving away)
    service     +40 per node served                              ≈ 1 per 40–80 s per AUV
    energy      −0.001 per W                                     −0.015 stopped, −0.105
                                                                  hovering, −0.11 at 1.5 m/s,
                                                                  −0.24 at 2 m/s, −0.40 at 2.3
    border      −0.06 per m inside the 15 m margin               0 … −0.9 at the border,
                (bounded outside: −0.06 · (2 · 15 + 1) at most)  ≤ −1.86 outside
    depth_band  −0.12 per m inside the seabed (10 m) / surface   0 … −1.2 at the seabed,
                (20 m) band                                      −2.4 at the surface
    collision   −5 per m closer than 10 m to another AUV         0 … −25 at 5 m (crash)
    crash       −100 on the terminal step                        once per episode at most
    ==========  ===============================================  =============================

    So cruising toward the target pays about +0.1 per step net of energy (best near
    1.2–1.5 m/s; faster pays through the earlier service bonus), a service is worth ~400 such
    steps, and the safety terms only act near a limit, where they dominate on purpose.

    ``crash`` = 10000 (−100 after ``scale``): a termination must cost more than any way of
    staying alive. The worst sustained living penalty (at the seabed: depth band −1.2 plus
    full-speed energy −0.4 per step) summed over the discounted horizon 1/(1 − γ) = 33 steps of
    the paper's γ = 0.97 is −53, and escaping a seabed or collision approach takes a few steps
    (≤ −25 each in the collision band): −100 is worse than both, and worth 2.5 services, so
    dying is never a way to end an episode early.
    """

    waypoint: float = Field(
        4000.0, ge=0.0, description="progress toward the target / distance scale"
    )
    service: float = Field(4000.0, ge=0.0, description="bonus per node served [-]")
    energy: float = Field(0.1, ge=0.0, description="per W of electrical power")
    border: float = Field(6.0, ge=0.0, description="per m inside the x/y border margin")
    depth_band: float = Field(12.0, ge=0.0, description="per m inside the seabed/surface band")
    collision: float = Field(500.0, ge=0.0, description="per m closer than the safe distance")
    crash: float = Field(
        10000.0, ge=0.0, description="per termination caused (seabed contact, AUV collision)"
    )
    scale: float = Field(0.01, gt=0.0, description="overall factor (demo: /100)")


class DataCollectionConfig(StrictModel):
    """Constants of the 3D data-collection task (FACTS.md; authors' demo code)."""

    n_auvs: int = Field(2, ge=1, description="number of AUVs")
    n_nodes: int = Field(60, ge=2, description="number of sensor nodes (> n_auvs)")
    area_x_m: float = Field(200.0, gt=0.0, description="area extent north [m]")
    area_y_m: float = Field(200.0, gt=0.0, description="area extent east [m]")
    node_margin_m: float = Field(10.0, ge=0.0, description="nodes lie this far inside [m]")
    arrival_rates: tuple[float, ...] = Field(
        (4.0, 6.0, 9.0, 12.0), min_length=1, description="Poisson rates to draw from [1/s]"
    )
    buffer_capacity: float = Field(5000.0, gt=0.0, description="node buffer size [packets]")
    initial_buffer_max: float = Field(
        1000.0, ge=0.0, description="initial buffers uniform in [0, this) [packets]"
    )
    node_data_mbit: float = Field(2.0, gt=0.0, description="data in a full buffer Q [Mbit]")
    service_radius_m: float = Field(18.0, gt=0.0, description="R_dc: 3-D serving distance [m]")
    episode_s: float = Field(1000.0, gt=0.0, description="episode length [s]")
    rl_step_s: float = Field(1.0, gt=0.0, description="RL decision period [s]")
    control_step_s: float = Field(0.05, gt=0.0, description="controller/vehicle sub-step [s]")
    start_altitude_m: float = Field(10.0, gt=0.0, description="AUVs start this high [m]")
    start_separation_m: float = Field(20.0, ge=0.0, description="min horizontal start gap [m]")
    start_margin_m: float = Field(10.0, ge=0.0, description="starts lie this far inside [m]")
    danger_altitude_m: float = Field(10.0, gt=0.0, description="DT threshold (paper) [m]")
    target_distance_weight: float = Field(
        0.05, ge=0.0, description="urgency − this × distance picks the next target [1/m]"
    )
    distance_scale_m: float = Field(
        285.6, gt=0.0, description="waypoint progress divisor (demo: ‖(200, 200, 39.3)‖) [m]"
    )
    safe_distance_m: float = Field(10.0, gt=0.0, description="inter-AUV penalty distance [m]")
    crash_distance_m: float = Field(5.0, gt=0.0, description="inter-AUV collision metric [m]")
    border_margin_m: float = Field(15.0, ge=0.0, description="x/y border penalty margin [m]")
    seabed_band_m: float = Field(10.0, ge=0.0, description="keep this far above the seabed [m]")
    surface_band_m: float = Field(20.0, ge=0.0, description="keep this far below surface [m]")
    link: AcousticLinkParams = Field(default_factory=AcousticLinkParams)
    energy: EnergyParams = Field(default_factory=EnergyParams)
    weights: RewardWeights = Field(default_factory=RewardWeights)

    @field_validator("n_nodes")
    @classmethod
    def _more_nodes_than_auvs(cls, v: int, info: ValidationInfo) -> int:
        n_auvs = info.data.get("n_auvs")
        if n_auvs is not None and v <= n_auvs:
            raise ValueError(f"must exceed n_auvs ({n_auvs}): targets are never shared")
        return v

    @field_validator("arrival_rates")
    @classmethod
    def _positive_rates(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if any(r <= 0.0 for r in v):
            raise ValueError("every rate must be > 0")
        return v

    @field_validator("node_margin_m", "start_margin_m")
    @classmethod
    def _margin_fits(cls, v: float, info: ValidationInfo) -> float:
        ax, ay = info.data.get("area_x_m"), info.data.get("area_y_m")
        if ax is not None and ay is not None and 2.0 * v >= min(ax, ay):
            raise ValueError(f"twice the margin must be below the area size ({min(ax, ay)} m)")
        return v

    @field_validator("initial_buffer_max")
    @classmethod
    def _initial_fits(cls, v: float, info: ValidationInfo) -> float:
        cap = info.data.get("buffer_capacity")
        if cap is not None and v > cap:
            raise ValueError(f"must not exceed buffer_capacity ({cap})")
        return v

    @field_validator("control_step_s")
    @classmethod
    def _divides_rl_step(cls, v: float, info: ValidationInfo) -> float:
        rl = info.data.get("rl_step_s")
        if rl is not None:
            k = round(rl / v)
            if k < 1 or abs(k * v - rl) > 1e-9 * rl:
                raise ValueError(f"must divide rl_step_s ({rl} s) a whole number of times")
        return v

    @property
    def n_substeps(self) -> int:
        """Controller sub-steps per RL step (20 by default)."""
        return round(self.rl_step_s / self.control_step_s)

    @property
    def n_steps(self) -> int:
        """RL steps per episode (1000 by default)."""
        return math.ceil(self.episode_s / self.rl_step_s - 1e-9)


@dataclass(frozen=True, slots=True)
class NodeField:
    """Sensor nodes of a batch of environments.

    Attributes:
        positions: (n_envs, n_nodes, 3) NED positions on the seabed [m].
        rates: (n_envs, n_nodes) Poisson arrival rates [packets/s].
        buffers: (n_envs, n_nodes) buffer contents [packets], in [0, capacity].
    """

    positions: NDArray[np.float64]
    rates: NDArray[np.float64]
    buffers: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class DataCollectionState:
    """Task state (the vehicles' states live in the environment).

    Attributes:
        nodes: the sensor nodes.
        targets: (n_envs, n_auvs) int64 index of each AUV's target node; distinct per env.
        hover_s: (n_envs, n_auvs) hover time left [s]; > 0 means hold station.
        time_s: (n_envs,) task time [s].
    """

    nodes: NodeField
    targets: NDArray[np.int64]
    hover_s: NDArray[np.float64]
    time_s: NDArray[np.float64]

    @property
    def hovering(self) -> NDArray[np.bool_]:
        """(n_envs, n_auvs) true while the AUV must hold station over its node."""
        return self.hover_s > 0.0


@dataclass(frozen=True, slots=True)
class DataCollectionEvents:
    """What happened in one RL step.

    Attributes:
        served: (n_envs, n_auvs) bool, the AUV started serving its target this step.
        served_node: (n_envs, n_auvs) int64 index of the node served, −1 if none.
        link_rate_bps: (n_envs, n_auvs) link rate of the service [bit/s], 0 if none.
        hover_assigned_s: (n_envs, n_auvs) hover time assigned by the service [s], 0 if none.
        retargeted: (n_envs, n_auvs) bool, the AUV picked a new target this step.
        overflows: (n_envs,) int64 nodes whose arrivals did not fit this step.
        held_targets: (n_envs, n_auvs) int64 target each AUV held during this step (before any
            retarget at its end): the goal of this step's waypoint progress.
    """

    served: NDArray[np.bool_]
    served_node: NDArray[np.int64]
    link_rate_bps: NDArray[np.float64]
    hover_assigned_s: NDArray[np.float64]
    retargeted: NDArray[np.bool_]
    overflows: NDArray[np.int64]
    held_targets: NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class DataCollectionMetrics:
    """Episode accumulators: the shared ones plus services and overflows.

    Attributes:
        common: EC, DT, distance, collisions (:class:`~auvlab.tasks.metrics.CommonMetrics`).
        served: (n_envs, n_auvs) int64 nodes served.
        overflows: (n_envs,) int64 node-steps with lost arrivals.
    """

    common: CommonMetrics
    served: NDArray[np.int64]
    overflows: NDArray[np.int64]


def _uniform_xy(
    rng: np.random.Generator, shape: tuple[int, ...], cfg: DataCollectionConfig, margin: float
) -> NDArray[np.float64]:
    lo = np.array([margin, margin])
    hi = np.array([cfg.area_x_m - margin, cfg.area_y_m - margin])
    return lo + (hi - lo) * rng.random((*shape, 2))


def sample_node_field(
    cfg: DataCollectionConfig, rng: np.random.Generator, n_envs: int, seabed_depth: SeabedDepthFn
) -> NodeField:
    """Draw node positions (on the seabed), rates and initial buffers for ``n_envs`` envs."""
    xy = _uniform_xy(rng, (n_envs, cfg.n_nodes), cfg, cfg.node_margin_m)
    rates = np.asarray(cfg.arrival_rates, dtype=np.float64)[
        rng.integers(0, len(cfg.arrival_rates), (n_envs, cfg.n_nodes))
    ]
    buffers = cfg.initial_buffer_max * rng.random((n_envs, cfg.n_nodes))
    z = np.asarray(seabed_depth(xy), dtype=np.float64)
    return NodeField(np.concatenate([xy, z[..., None]], axis=-1), rates, buffers)


def sample_start_positions(
    cfg: DataCollectionConfig, rng: np.random.Generator, n_envs: int, seabed_depth: SeabedDepthFn
) -> NDArray[np.float64]:
    """AUV starts: uniform inside the start margin, pairwise ≥ ``start_separation_m`` apart
    horizontally (rejection per AUV), ``start_altitude_m`` above the seabed.

    Returns:
        (n_envs, n_auvs, 3) NED positions [m].

    Raises:
        SimulationError: no separated placement was found (too many AUVs for the area).
    """
    all_ok = np.ones(n_envs, dtype=bool)
    xy = place_separated(
        lambda: (_uniform_xy(rng, (n_envs,), cfg, cfg.start_margin_m), all_ok),
        n_envs,
        cfg.n_auvs,
        cfg.start_separation_m,
        lambda i: (
            f"no start for AUV {i} {cfg.start_separation_m} m from the others after "
            f"{MAX_DRAWS} draws; lower start_separation_m or n_auvs"
        ),
    )
    z = np.asarray(seabed_depth(xy), dtype=np.float64) - cfg.start_altitude_m
    return np.concatenate([xy, z[..., None]], axis=-1)


def urgency(cfg: DataCollectionConfig, nodes: NodeField) -> NDArray[np.float64]:
    """Node urgency ``rate · buffer / capacity`` [packets/s]: (n_envs, n_nodes)."""
    return nodes.rates * nodes.buffers / cfg.buffer_capacity


def node_distances(nodes: NodeField, auv_pos: ArrayLike) -> NDArray[np.float64]:
    """3-D distances AUV-node: auv_pos (n_envs, n_auvs, 3) -> (n_envs, n_auvs, n_nodes) [m]."""
    p = np.asarray(auv_pos, dtype=np.float64)
    return distances(p[:, :, None, :], nodes.positions[:, None, :, :])


def _target_distance(
    nodes: NodeField, targets: NDArray[np.int64], p: NDArray[np.float64]
) -> NDArray[np.float64]:
    """3-D distance of each AUV to its own target: (n_envs, n_auvs) [m]."""
    return distances(p, nodes.positions[np.arange(p.shape[0])[:, None], targets])


def _target_fill(
    cfg: DataCollectionConfig, nodes: NodeField, targets: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Buffer fill in [0, 1] of each AUV's target node: (n_envs, n_auvs)."""
    return nodes.buffers[np.arange(targets.shape[0])[:, None], targets] / cfg.buffer_capacity


def initial_targets(cfg: DataCollectionConfig, nodes: NodeField) -> NDArray[np.int64]:
    """The ``n_auvs`` most urgent nodes, AUV 0 the most urgent: (n_envs, n_auvs) int64."""
    order = np.argsort(-urgency(cfg, nodes), axis=-1, kind="stable")
    return order[:, : cfg.n_auvs].astype(np.int64)


def select_targets(
    cfg: DataCollectionConfig,
    nodes: NodeField,
    auv_pos: ArrayLike,
    targets: ArrayLike,
    mask: ArrayLike,
) -> NDArray[np.int64]:
    """New targets for the AUVs in ``mask``: argmax of ``urgency − w · distance``.

    Nodes that any AUV of the same environment targets (its own included: the node it just
    served) are excluded; AUVs are handled in index order so that two AUVs choosing in the same
    step never pick the same node.

    Args:
        cfg: task constants.
        nodes: sensor nodes.
        auv_pos: (n_envs, n_auvs, 3) AUV positions [m].
        targets: (n_envs, n_auvs) current targets.
        mask: (n_envs, n_auvs) bool, which AUVs choose.

    Returns:
        (n_envs, n_auvs) int64 targets (unchanged outside ``mask``).
    """
    tgt = np.array(targets, dtype=np.int64, copy=True)
    mask = np.asarray(mask, dtype=bool)
    rows = np.logical_or.reduce(mask, axis=-1).nonzero()[0]
    if not rows.size:
        return tgt
    # scores of the environments that choose only (a batch retargets a few per step)
    sub = NodeField(nodes.positions[rows], nodes.rates[rows], nodes.buffers[rows])
    score_all = urgency(cfg, sub)[:, None, :] - cfg.target_distance_weight * node_distances(
        sub, np.asarray(auv_pos, dtype=np.float64)[rows]
    )
    held, m = tgt[rows], mask[rows]
    for i in range(tgt.shape[1]):
        if not m[:, i].any():
            continue
        score = score_all[:, i, :].copy()
        np.put_along_axis(score, held, -np.inf, axis=-1)
        best = np.argmax(score, axis=-1)
        held[:, i] = np.where(m[:, i], best, held[:, i])
    tgt[rows] = held
    return tgt


def add_arrivals(
    cfg: DataCollectionConfig, nodes: NodeField, rng: np.random.Generator
) -> tuple[NodeField, NDArray[np.int64]]:
    """One RL step of Poisson arrivals (mean ``rate · rl_step_s``), clamped at capacity.

    Returns:
        The new nodes and (n_envs,) int64 count of nodes whose arrivals did not fit (data lost).
        (The demo counted every node at capacity, lost data or not.)
    """
    new = nodes.buffers + rng.poisson(nodes.rates * cfg.rl_step_s)
    over = new > cfg.buffer_capacity
    buffers = np.minimum(new, cfg.buffer_capacity)
    return (
        NodeField(nodes.positions, nodes.rates, buffers),
        over.sum(axis=-1).astype(np.int64),
    )


def hover_duration(
    cfg: DataCollectionConfig, fill: ArrayLike, distance_m: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Upload time ``⌈Q · fill / R(d)⌉`` [s] and the link rate R(d) [bit/s], any shape.

    Args:
        cfg: task constants (Q = ``node_data_mbit`` · 1e6 bit for a full buffer).
        fill: buffer fill in [0, 1].
        distance_m: AUV-node distance [m].
    """
    rate = link_rate(cfg.link, distance_m)
    bits = cfg.node_data_mbit * 1e6 * np.asarray(fill, dtype=np.float64)
    return np.ceil(bits / rate), rate


def reset(
    cfg: DataCollectionConfig, rng: np.random.Generator, n_envs: int, seabed_depth: SeabedDepthFn
) -> tuple[DataCollectionState, NDArray[np.float64]]:
    """Start ``n_envs`` episodes.

    Draws, in this order, the node field and the AUV starts, then takes the most urgent nodes as
    targets. The same generator state gives the same episode, bit for bit.

    Returns:
        The task state and the AUV start positions (n_envs, n_auvs, 3) [m].
    """
    nodes = sample_node_field(cfg, rng, n_envs, seabed_depth)
    start = sample_start_positions(cfg, rng, n_envs, seabed_depth)
    state = DataCollectionState(
        nodes=nodes,
        targets=initial_targets(cfg, nodes),
        hover_s=np.zeros((n_envs, cfg.n_auvs)),
        time_s=np.zeros(n_envs),
    )
    return state, start


def step(
    cfg: DataCollectionConfig,
    state: DataCollectionState,
    rng: np.random.Generator,
    auv_pos: ArrayLike,
) -> tuple[DataCollectionState, DataCollectionEvents]:
    """Advance the task by one RL step, after the vehicles have moved.

    Order: (1) Poisson arrivals; (2) hover timers count down by ``rl_step_s``; (3) every AUV that
    was not hovering and is < ``service_radius_m`` from its own target serves it: the buffer
    empties and the AUV hovers for :func:`hover_duration`; (4) AUVs whose hover ended (or whose
    service needs no hover) pick new targets.

    While ``new_state.hovering`` is true the environment holds the AUV on station over its node
    (the demo kept driving it with the policy's stale actions) and may skip storing the
    transition; the buffer of the node being uploaded refills meanwhile.

    Args:
        cfg: task constants.
        state: task state at the start of the step.
        rng: the environment's generator (arrivals).
        auv_pos: (n_envs, n_auvs, 3) AUV positions at the end of the step [m].

    Returns:
        The new state and the step's events.
    """
    p = np.asarray(auv_pos, dtype=np.float64)
    nodes, overflows = add_arrivals(cfg, state.nodes, rng)
    was_hovering = state.hover_s > 0.0
    hover_s = np.maximum(state.hover_s - cfg.rl_step_s, 0.0)
    finished = was_hovering & (hover_s <= 0.0)

    dist = _target_distance(nodes, state.targets, p)
    served = ~was_hovering & (dist < cfg.service_radius_m)

    duration = np.zeros_like(dist)
    rate = np.zeros_like(dist)
    if served.any():  # the link budget is only needed when a service starts
        d_all, r_all = hover_duration(cfg, _target_fill(cfg, nodes, state.targets), dist)
        duration = np.where(served, d_all, 0.0)
        rate = np.where(served, r_all, 0.0)
        hover_s = np.where(served, duration, hover_s)
        buffers = nodes.buffers.copy()
        env_idx, auv_idx = np.nonzero(served)
        buffers[env_idx, state.targets[env_idx, auv_idx]] = 0.0
        nodes = NodeField(nodes.positions, nodes.rates, buffers)

    retarget = finished | (served & (hover_s <= 0.0))
    targets = select_targets(cfg, nodes, p, state.targets, retarget)
    new_state = DataCollectionState(nodes, targets, hover_s, state.time_s + cfg.rl_step_s)
    events = DataCollectionEvents(
        served=served,
        served_node=np.where(served, state.targets, -1).astype(np.int64),
        link_rate_bps=rate,
        hover_assigned_s=duration,
        retargeted=retarget,
        overflows=overflows,
        held_targets=state.targets.copy(),
    )
    return new_state, events


def reward_terms(
    cfg: DataCollectionConfig,
    state: DataCollectionState,
    events: DataCollectionEvents,
    auv_pos: ArrayLike,
    seabed_depth_m: ArrayLike,
    power_w: ArrayLike,
    start_pos: ArrayLike,
    crashed: ArrayLike | None = None,
) -> dict[str, NDArray[np.float64]]:
    """Unweighted reward terms R_i of paper Eq. (7), each (n_envs, n_auvs).

    Args:
        cfg: task constants.
        state: task state after :func:`step`.
        events: the events :func:`step` returned (``held_targets``: this step's goals).
        auv_pos: (n_envs, n_auvs, 3) AUV positions at the end of the step [m].
        seabed_depth_m: (n_envs, n_auvs) seabed depth under each AUV [m].
        power_w: (n_envs, n_auvs) mean electrical power over the step [W].
        start_pos: (n_envs, n_auvs, 3) AUV positions at the start of the step [m].
        crashed: (n_envs, n_auvs) bool, the AUV caused this step's termination (seabed
            contact, collision; the environment's limits decide); None: nobody.

    Returns:
        ``waypoint`` = (d_prev − d_now) / distance_scale [-], d the 3-D distance to the target
        held during the step (``events.held_targets``) at its start and at its end. This is the
        potential-based shaping of Ng, Harada & Russell (1999), potential −d / distance_scale
        (with γ = 1 in the difference): it rewards progress, so a policy cannot gain by stopping
        or by ending the episode early, as it could with the demo's dense −d / distance_scale
        (negative at every step, so every step alive cost reward and a seabed termination
        paid). Both distances use the same target, so a retarget after a service makes no jump;
        summed over an approach it is the net distance closed.
        ``service`` = 1 if the AUV served a node this step [-];
        ``energy`` = −P [W];
        ``border`` = :func:`~auvlab.tasks.rewards.border_penalty` with ``border_margin_m``
        inside the area, bounded outside (:func:`_bounded_border`) [m];
        ``depth_band`` = :func:`~auvlab.tasks.rewards.depth_band_penalty` (10 m above the
        seabed, 20 m below the surface) [m];
        ``collision`` = :func:`~auvlab.tasks.rewards.proximity_penalty` with
        ``safe_distance_m`` [m];
        ``crash`` = −1 on the step an AUV causes a termination, else 0 [-]: with the episode
        cut short, the end itself must cost more than staying alive (see
        :class:`RewardWeights` for the weight).
    """
    p = np.asarray(auv_pos, dtype=np.float64)
    p0 = np.asarray(start_pos, dtype=np.float64)
    held = events.held_targets
    d_prev = _target_distance(state.nodes, held, p0)
    d_now = _target_distance(state.nodes, held, p)
    crash = np.zeros(p.shape[:2]) if crashed is None else -np.asarray(crashed, dtype=np.float64)
    return {
        "waypoint": (d_prev - d_now) / cfg.distance_scale_m,
        "service": events.served.astype(np.float64),
        "energy": -np.asarray(power_w, dtype=np.float64) + np.zeros(p.shape[:2]),
        "border": _bounded_border(cfg, p[..., :2]),
        "depth_band": depth_band_penalty(
            p[..., 2], seabed_depth_m, cfg.seabed_band_m, cfg.surface_band_m
        ),
        "collision": proximity_penalty(p, cfg.safe_distance_m),
        "crash": crash + np.zeros(p.shape[:2]),
    }


def _bounded_border(cfg: DataCollectionConfig, xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Border term [m], bounded: the margin penalty at the nearest point of the area, minus 1
    while outside.

    Inside the area this is :func:`~auvlab.tasks.rewards.border_penalty`. Outside it stays at
    the value at the border (``−margin`` per violated axis) plus the outside indicator, so it is
    at most ``2 · margin + 1`` (31 m, −1.86 per step weighted) instead of growing with the
    distance outside. Why clip rather than terminate: an AUV that waves or a bad action push out
    of the area is not a crash (no seabed or vehicle contact), and an unbounded term let a
    drifted-out AUV accumulate penalties larger than any episode's services (thousands), which
    swamped the critics' targets. Outside is still strictly worse than any point inside (the −1
    and the full margin), and the waypoint term, whose targets all lie inside, gives the
    gradient back.
    """
    hi = np.array([cfg.area_x_m, cfg.area_y_m])
    inside = clip(xy, 0.0, hi)
    outside = np.logical_or.reduce((xy < 0.0) | (xy > hi), axis=-1)
    return border_penalty(inside, (0.0, 0.0), hi, cfg.border_margin_m) - outside


def reward(cfg: DataCollectionConfig, terms: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
    """Paper Eq. (7): ``scale · Σ λ_i R_i`` with ``cfg.weights``: (n_envs, n_auvs)."""
    return weighted_sum(terms, cfg.weights)


def task_features(
    cfg: DataCollectionConfig, state: DataCollectionState, events: DataCollectionEvents
) -> NDArray[np.float64]:
    """o_task of paper Eq. (5) besides the other AUVs' offsets: (n_envs, n_auvs, 3) in [-1, 1].

    ``[2 · fill(target) − 1, +1 if hovering else −1, 2 · overflows / n_nodes − 1]`` (the demo fed
    its FX flag and N_DO / 60 here).
    """
    fill = _target_fill(cfg, state.nodes, state.targets)
    out = np.empty(fill.shape + (3,))  # filled column by column: no stack of three arrays
    out[..., 0] = 2.0 * fill - 1.0
    out[..., 1] = np.where(state.hovering, 1.0, -1.0)
    out[..., 2] = (2.0 * events.overflows / cfg.n_nodes - 1.0)[:, None]
    return out


def init_metrics(n_envs: int, n_auvs: int) -> DataCollectionMetrics:
    """Zeroed episode accumulators."""
    return DataCollectionMetrics(
        common=init_common(n_envs, n_auvs),
        served=np.zeros((n_envs, n_auvs), dtype=np.int64),
        overflows=np.zeros(n_envs, dtype=np.int64),
    )


def update_metrics(
    cfg: DataCollectionConfig,
    m: DataCollectionMetrics,
    events: DataCollectionEvents,
    *,
    power_w: ArrayLike,
    altitude_m: ArrayLike,
    positions: ArrayLike,
    contact: ArrayLike | None = None,
) -> DataCollectionMetrics:
    """Add one RL step.

    Args:
        cfg: task constants; the sub-step duration is ``rl_step_s / K``.
        m: accumulators so far.
        events: the step's events.
        power_w: (n_envs, n_auvs, K) power at each sub-step [W].
        altitude_m: (n_envs, n_auvs, K) altitude at each sub-step [m].
        positions: (n_envs, n_auvs, K + 1, 3) positions, the step's start first [m].
        contact: (n_envs, n_auvs) :func:`~auvlab.tasks.metrics.auv_contact` of the K sub-step
            positions with ``crash_distance_m``, if the caller has it already; None computes it.

    A collision is an AUV within ``crash_distance_m`` of another at any sub-step.
    """
    pos = np.asarray(positions, dtype=np.float64)
    collided = (auv_contact(pos[:, :, 1:], cfg.crash_distance_m) if contact is None
                else np.asarray(contact, dtype=bool))
    dt = cfg.rl_step_s / np.asarray(power_w).shape[-1]
    return DataCollectionMetrics(
        common=update_common(
            m.common,
            dt_s=dt,
            power_w=power_w,
            altitude_m=altitude_m,
            positions=pos,
            collided=collided,
            danger_altitude_m=cfg.danger_altitude_m,
        ),
        served=m.served + events.served.astype(np.int64),
        overflows=m.overflows + events.overflows,
    )


def summary(m: DataCollectionMetrics) -> dict[str, NDArray[np.float64]]:
    """Per-environment episode metrics, each (n_envs,).

    Returns:
        ``ssn`` (nodes served, summed over AUVs), ``ec_w``, ``dt_s``, ``distance_m``,
        ``collisions`` (see :func:`~auvlab.tasks.metrics.common_summary`), ``overflows``.
    """
    out = {"ssn": m.served.sum(axis=-1).astype(np.float64)}
    out.update(common_summary(m.common))
    out["overflows"] = m.overflows.astype(np.float64)
    return out
