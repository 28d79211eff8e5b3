"""3D target tracking (paper Sec. IV and Fig. 6b; its ref. [45]): AUVs follow a moving target.

No code for this task exists upstream; the scene follows the paper's description (FACTS.md): a
region of about 350 × 300 m over a 40-55 m seabed, one target near 20 m depth whose path turns
unpredictably, three vertical cylindrical obstacles, a USV on the surface (positioning and
relay, handled by the environment's sensors), N AUVs that must keep the target within tracking
range, avoid terrain, obstacles and each other, keep a safe depth and stay in communication.

Target motion (seeded, batched): piecewise-constant manoeuvres. Each manoeuvre lasts
U(segment_min, segment_max) s and has a turn rate U(−ω_max, ω_max), a speed U(v_min, v_max) and a
depth goal U(d − Δd, d + Δd) approached at ≤ ``target_vertical_speed_mps``. Inside
``target_border_margin_m`` of the border the target steers towards the region centre, and inside
``target_obstacle_margin_m`` of an obstacle it steers along the obstacle's tangent (away side),
both with turn rate ``clip(k · ssa(ψ_d − ψ), ±ω_max)``. With the defaults the turning radius
v_max/ω_max = 15 m fits twice into the 40 m border margin; a final projection keeps the target
inside the region and outside the obstacles' clearance in any case.

Reward terms (the group's earlier tracking work used collision, tracking, exploration and
Laplacian-connectivity terms): tracking, collision, depth band, communication, connectivity
(N > 2) and energy. There is no exploration term: the target position is known to the AUVs (USBL
via the USV), and exploration is the learner's job (TD3 action noise), not the reward's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field, ValidationInfo, field_validator

from auvlab.config import StrictModel
from auvlab.sim.gnc import ssa
from auvlab.sim.terrain import CylinderConfig
from auvlab.tasks.energy import EnergyParams
from auvlab.tasks.metrics import (
    CommonMetrics,
    auv_contact,
    common_summary,
    init_common,
    update_common,
)
from auvlab.tasks.observation import to_body
from auvlab.tasks.placement import place_separated
from auvlab.tasks.rewards import (
    algebraic_connectivity,
    clip,
    depth_band_penalty,
    is_connected,
    norm,
    pairwise_distances,
    proximity_penalty,
    weighted_sum,
)

__all__ = [
    "TrackingRewardWeights",
    "TargetTrackingConfig",
    "TargetState",
    "TrackingMetrics",
    "sample_target",
    "step_target",
    "sample_start_positions",
    "reset",
    "obstacle_surface_distance",
    "connectivity_term",
    "reward_terms",
    "reward",
    "task_features",
    "init_metrics",
    "update_metrics",
    "summary",
]

_DEFAULT_OBSTACLES = (
    CylinderConfig(north=110.0, east=90.0, radius=10.0),
    CylinderConfig(north=180.0, east=200.0, radius=12.0),
    CylinderConfig(north=260.0, east=110.0, radius=8.0),
)


class TrackingRewardWeights(StrictModel):
    """λ of paper Eq. (7) for target tracking; field names equal the reward-term names (≥ 0).

    Defaults make a 1 m error of each kind cost about the same; they are the LLM loop's
    starting point, not tuned values. The energy weight keeps the scripted guidance's mean
    power (~480 W per AUV under ES) near −0.25 per step, below the +1 of a step in range, so
    that a step alive near the target earns reward. At the earlier 0.01 / W it cost ~−5 per
    step: every step alive lowered the return, an early collision was the best return an
    agent could get, and the policy shipped until 2026-12-18, trained on it, crashed in all
    10 evaluation episodes.
    """

    tracking: float = Field(1.0, ge=0.0, description="in-range bonus / out-of-range per range")
    collision: float = Field(1.0, ge=0.0, description="per m of intrusion")
    depth_band: float = Field(1.0, ge=0.0, description="per m inside the seabed/surface band")
    communication: float = Field(1.0, ge=0.0, description="per range beyond the link range")
    connectivity: float = Field(1.0, ge=0.0, description="1 − λ₂/N, for N > 2")
    energy: float = Field(0.0005, ge=0.0, description="per W")
    scale: float = Field(1.0, gt=0.0, description="overall factor")


class TargetTrackingConfig(StrictModel):
    """Constants of the 3D target-tracking task (FACTS.md; scene of paper Fig. 6b)."""

    n_auvs: int = Field(2, ge=1, description="number of AUVs")
    region_x_m: float = Field(350.0, gt=0.0, description="region extent north [m]")
    region_y_m: float = Field(300.0, gt=0.0, description="region extent east [m]")
    episode_s: float = Field(1000.0, gt=0.0, description="episode length [s]")
    rl_step_s: float = Field(1.0, gt=0.0, description="RL decision period [s]")
    control_step_s: float = Field(0.05, gt=0.0, description="controller sub-step [s]")
    target_depth_m: float = Field(20.0, gt=0.0, description="mean target depth [m]")
    target_depth_variation_m: float = Field(2.0, ge=0.0, description="depth goal ± this [m]")
    target_vertical_speed_mps: float = Field(0.1, ge=0.0, description="max |ż| [m/s]")
    target_speed_min_mps: float = Field(0.5, ge=0.0, description="slowest manoeuvre [m/s]")
    target_speed_max_mps: float = Field(
        1.5, gt=0.0, description="fastest manoeuvre (below REMUS's 2.3 m/s) [m/s]"
    )
    target_turn_rate_max_rps: float = Field(0.1, gt=0.0, description="ω_max [rad/s]")
    target_segment_min_s: float = Field(10.0, gt=0.0, description="shortest manoeuvre [s]")
    target_segment_max_s: float = Field(60.0, gt=0.0, description="longest manoeuvre [s]")
    target_border_margin_m: float = Field(40.0, ge=0.0, description="turn back inside this [m]")
    target_obstacle_margin_m: float = Field(
        15.0, ge=0.0, description="steer around obstacles inside this of their surface [m]"
    )
    target_obstacle_clearance_m: float = Field(
        3.0, ge=0.0, description="hard minimum target-obstacle gap [m]"
    )
    target_avoid_gain: float = Field(1.0, gt=0.0, description="k of the avoidance turn [1/s]")
    obstacles: tuple[CylinderConfig, ...] = Field(_DEFAULT_OBSTACLES)
    tracking_range_m: float = Field(30.0, gt=0.0, description="keep the target this close [m]")
    comm_range_m: float = Field(100.0, gt=0.0, description="AUV-AUV acoustic link range [m]")
    safe_distance_m: float = Field(10.0, gt=0.0, description="inter-AUV penalty distance [m]")
    crash_distance_m: float = Field(5.0, gt=0.0, description="inter-AUV collision metric [m]")
    obstacle_clearance_m: float = Field(
        5.0, ge=0.0, description="AUV-obstacle penalty distance from the surface [m]"
    )
    terrain_contact_m: float = Field(
        1.0, ge=0.0, description="altitude counted as seabed contact (demo FX: 1 m) [m]"
    )
    seabed_band_m: float = Field(10.0, ge=0.0, description="keep this far above the seabed [m]")
    surface_band_m: float = Field(5.0, ge=0.0, description="keep this far below surface [m]")
    danger_altitude_m: float = Field(10.0, gt=0.0, description="DT threshold [m]")
    start_distance_min_m: float = Field(10.0, ge=0.0, description="AUV start ring, inner [m]")
    start_distance_max_m: float = Field(25.0, gt=0.0, description="AUV start ring, outer [m]")
    start_separation_m: float = Field(10.0, ge=0.0, description="min start gap between AUVs [m]")
    energy: EnergyParams = Field(default_factory=EnergyParams)
    weights: TrackingRewardWeights = Field(default_factory=TrackingRewardWeights)

    @field_validator("target_speed_max_mps")
    @classmethod
    def _speed_order(cls, v: float, info: ValidationInfo) -> float:
        lo = info.data.get("target_speed_min_mps")
        if lo is not None and v < lo:
            raise ValueError(f"must be ≥ target_speed_min_mps ({lo})")
        return v

    @field_validator("target_segment_max_s")
    @classmethod
    def _segment_order(cls, v: float, info: ValidationInfo) -> float:
        lo = info.data.get("target_segment_min_s")
        if lo is not None and v < lo:
            raise ValueError(f"must be ≥ target_segment_min_s ({lo})")
        return v

    @field_validator("target_border_margin_m")
    @classmethod
    def _margin_fits(cls, v: float, info: ValidationInfo) -> float:
        ax, ay = info.data.get("region_x_m"), info.data.get("region_y_m")
        if ax is not None and ay is not None and 2.0 * v >= min(ax, ay):
            raise ValueError("twice the margin must be below the region size")
        return v

    @field_validator("obstacles")
    @classmethod
    def _obstacles_inside(cls, v: tuple[CylinderConfig, ...], info: ValidationInfo) -> tuple:
        ax, ay = info.data.get("region_x_m"), info.data.get("region_y_m")
        for k, c in enumerate(v):
            if ax is not None and ay is not None and not (0 < c.north < ax and 0 < c.east < ay):
                raise ValueError(f"obstacle {k} centre lies outside the region")
        return v

    @field_validator("start_distance_max_m")
    @classmethod
    def _ring_order(cls, v: float, info: ValidationInfo) -> float:
        lo = info.data.get("start_distance_min_m")
        if lo is not None and v < lo:
            raise ValueError(f"must be ≥ start_distance_min_m ({lo})")
        return v

    @property
    def n_substeps(self) -> int:
        """Controller sub-steps per RL step."""
        return round(self.rl_step_s / self.control_step_s)

    @property
    def n_steps(self) -> int:
        """RL steps per episode."""
        return math.ceil(self.episode_s / self.rl_step_s - 1e-9)

    def obstacle_array(self) -> NDArray[np.float64]:
        """(n_obstacles, 3) rows ``[x, y, radius]`` [m]."""
        return np.array([[c.north, c.east, c.radius] for c in self.obstacles]).reshape(-1, 3)


@dataclass(frozen=True, slots=True)
class TargetState:
    """The moving target of a batch of environments.

    Attributes:
        position: (n_envs, 3) NED position [m].
        heading: (n_envs,) course ψ [rad], in [-π, π).
        speed: (n_envs,) horizontal speed [m/s].
        turn_rate: (n_envs,) manoeuvre turn rate [rad/s].
        depth_goal: (n_envs,) manoeuvre depth [m].
        segment_left_s: (n_envs,) time until the next manoeuvre [s].
    """

    position: NDArray[np.float64]
    heading: NDArray[np.float64]
    speed: NDArray[np.float64]
    turn_rate: NDArray[np.float64]
    depth_goal: NDArray[np.float64]
    segment_left_s: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class TrackingMetrics:
    """Episode accumulators: the shared ones plus tracking and communication.

    Attributes:
        common: EC, DT, distance, collisions.
        tracking_distance_s: (n_envs, n_auvs) ∫ distance-to-target dt [m s].
        time_in_range_s: (n_envs, n_auvs) time within ``tracking_range_m`` [s].
        time_connected_s: (n_envs,) time the AUV communication graph was connected [s].
    """

    common: CommonMetrics
    tracking_distance_s: NDArray[np.float64]
    time_in_range_s: NDArray[np.float64]
    time_connected_s: NDArray[np.float64]


def _draw_manoeuvre(
    cfg: TargetTrackingConfig, rng: np.random.Generator, n: int
) -> tuple[NDArray[np.float64], ...]:
    """(turn rate, speed, depth goal, duration), each (n,); always the same number of draws."""
    u = rng.random((4, n))
    w = cfg.target_turn_rate_max_rps * (2.0 * u[0] - 1.0)
    v = cfg.target_speed_min_mps + (cfg.target_speed_max_mps - cfg.target_speed_min_mps) * u[1]
    z = cfg.target_depth_m + cfg.target_depth_variation_m * (2.0 * u[2] - 1.0)
    t = cfg.target_segment_min_s + (cfg.target_segment_max_s - cfg.target_segment_min_s) * u[3]
    return w, v, z, t


def _unit(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """(cos a, sin a) on a new last axis (= np.stack([cos, sin], -1), without its wrapper)."""
    out = np.empty(np.shape(angle) + (2,))
    out[..., 0] = np.cos(angle)
    out[..., 1] = np.sin(angle)
    return out


def obstacle_surface_distance(
    cfg: TargetTrackingConfig, xy: ArrayLike
) -> NDArray[np.float64]:
    """Horizontal distance to each obstacle's surface (< 0 inside): (..., 2) -> (..., M) [m]."""
    obs = cfg.obstacle_array()
    p = np.asarray(xy, dtype=np.float64)
    return norm(p[..., None, :] - obs[:, :2]) - obs[:, 2]


def _clear_of_obstacles(cfg: TargetTrackingConfig, xy: NDArray, gap: float) -> NDArray[np.bool_]:
    if not cfg.obstacles:
        return np.ones(xy.shape[:-1], dtype=bool)
    return (obstacle_surface_distance(cfg, xy) >= gap).all(axis=-1)


def sample_target(cfg: TargetTrackingConfig, rng: np.random.Generator, n_envs: int) -> TargetState:
    """Initial target: uniform inside the border margin and clear of the obstacle margin.

    Raises:
        SimulationError: no free start was found (obstacles cover the inner region).
    """
    m = cfg.target_border_margin_m
    lo = np.array([m, m])
    hi = np.array([cfg.region_x_m - m, cfg.region_y_m - m])

    def draw() -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        cand = lo + (hi - lo) * rng.random((n_envs, 2))
        return cand, _clear_of_obstacles(cfg, cand, cfg.target_obstacle_margin_m)

    xy = place_separated(
        draw, n_envs, 1, 0.0, lambda _: "no free target start: obstacles cover the inner region"
    )[:, 0]
    heading = np.pi * (2.0 * rng.random(n_envs) - 1.0)
    w, v, z, t = _draw_manoeuvre(cfg, rng, n_envs)
    t = t * rng.random(n_envs)  # start part-way through a manoeuvre
    pos = np.concatenate([xy, z[:, None]], axis=-1)
    return TargetState(pos, heading, v, w, z, t)


def _avoidance_heading(
    cfg: TargetTrackingConfig, xy: NDArray[np.float64], heading: NDArray[np.float64]
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Which targets must avoid something, and the heading they steer to: (n,), (n,)."""
    centre = np.array([cfg.region_x_m, cfg.region_y_m]) / 2.0
    m = cfg.target_border_margin_m
    b = np.minimum(xy, np.array([cfg.region_x_m, cfg.region_y_m]) - xy).min(axis=-1)
    to_c = centre - xy
    near_border = b < m
    desired = np.arctan2(to_c[:, 1], to_c[:, 0])
    avoid = near_border.copy()
    if cfg.obstacles:
        obs = cfg.obstacle_array()
        s = obstacle_surface_distance(cfg, xy)  # (n, M)
        k = np.argmin(s, axis=-1)
        c = obs[k, :2]
        away = xy - c
        ang_away = np.arctan2(away[:, 1], away[:, 0])
        h = _unit(heading)
        closing = np.einsum("ni,ni->n", h, -away) > 0.0
        near_obs = (s[np.arange(len(k)), k] < cfg.target_obstacle_margin_m) & closing
        # tangent on the side the target already turns towards
        t_plus, t_minus = ang_away + np.pi / 2, ang_away - np.pi / 2
        tangent = np.where(
            np.abs(ssa(t_plus - heading)) < np.abs(ssa(t_minus - heading)), t_plus, t_minus
        )
        use_obs = near_obs & ~near_border
        desired = np.where(use_obs, tangent, desired)
        avoid |= use_obs
    return avoid, desired


def _project_free(
    cfg: TargetTrackingConfig, xy: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Push positions out of the obstacles' clearance and clip them into the region."""
    out = xy.copy()
    if cfg.obstacles:
        obs = cfg.obstacle_array()
        for c in obs:
            d = out - c[:2]
            r = norm(d)
            need = c[2] + cfg.target_obstacle_clearance_m
            inside = r < need
            safe_r = np.where(r > 0.0, r, 1.0)
            d = np.where((r > 0.0)[:, None], d, np.array([1.0, 0.0]))
            out = np.where(inside[:, None], c[:2] + d / safe_r[:, None] * need, out)
    return clip(out, 0.0, np.array([cfg.region_x_m, cfg.region_y_m]))


def step_target(
    cfg: TargetTrackingConfig, state: TargetState, rng: np.random.Generator, dt_s: float
) -> TargetState:
    """Advance the target by ``dt_s`` (forward Euler; the environment calls it once per RL step).

    Draws one manoeuvre per environment every call (used where the current one has ended), so
    the generator's consumption does not depend on the state.
    """
    w_new, v_new, z_new, t_new = _draw_manoeuvre(cfg, rng, state.heading.shape[0])
    left = state.segment_left_s - dt_s
    renew = left <= 0.0
    turn = np.where(renew, w_new, state.turn_rate)
    speed = np.where(renew, v_new, state.speed)
    depth_goal = np.where(renew, z_new, state.depth_goal)
    left = np.where(renew, left + t_new, left)

    xy = state.position[:, :2]
    avoid, desired = _avoidance_heading(cfg, xy, state.heading)
    w_max = cfg.target_turn_rate_max_rps
    w_avoid = clip(cfg.target_avoid_gain * ssa(desired - state.heading), -w_max, w_max)
    w = np.where(avoid, w_avoid, turn)
    heading = ssa(state.heading + w * dt_s)
    step = speed * dt_s
    xy_new = xy + step[:, None] * _unit(heading)
    xy_new = _project_free(cfg, xy_new)
    dz = clip(
        depth_goal - state.position[:, 2],
        -cfg.target_vertical_speed_mps * dt_s,
        cfg.target_vertical_speed_mps * dt_s,
    )
    pos = np.concatenate([xy_new, (state.position[:, 2] + dz)[:, None]], axis=-1)
    return TargetState(pos, heading, speed, turn, depth_goal, left)


def sample_start_positions(
    cfg: TargetTrackingConfig, rng: np.random.Generator, target_pos: ArrayLike
) -> NDArray[np.float64]:
    """AUV starts on a ring around the target at its depth, separated and clear of obstacles.

    Args:
        cfg: task constants.
        rng: generator.
        target_pos: (n_envs, 3) target positions [m].

    Returns:
        (n_envs, n_auvs, 3) NED positions [m].

    Raises:
        SimulationError: no placement was found.
    """
    tp = np.asarray(target_pos, dtype=np.float64)
    n_envs = tp.shape[0]
    lo, hi = cfg.start_distance_min_m, cfg.start_distance_max_m
    region = np.array([cfg.region_x_m, cfg.region_y_m])

    def draw() -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        u = rng.random((2, n_envs))
        r, a = lo + (hi - lo) * u[0], 2.0 * np.pi * u[1]
        cand = tp[:, :2] + r[:, None] * _unit(a)
        ok = _clear_of_obstacles(cfg, cand, cfg.obstacle_clearance_m)
        ok &= np.all((cand >= 0.0) & (cand <= region), axis=-1)
        return cand, ok

    xy = place_separated(
        draw,
        n_envs,
        cfg.n_auvs,
        cfg.start_separation_m,
        lambda i: f"no start for AUV {i}; widen the start ring or lower n_auvs",
    )
    z = np.broadcast_to(tp[:, None, 2:3], (n_envs, cfg.n_auvs, 1))
    return np.concatenate([xy, z], axis=-1)


def reset(
    cfg: TargetTrackingConfig, rng: np.random.Generator, n_envs: int
) -> tuple[TargetState, NDArray[np.float64]]:
    """Start ``n_envs`` episodes: the target, then the AUV starts, from one generator.

    Returns:
        The target state and the AUV start positions (n_envs, n_auvs, 3) [m].
    """
    target = sample_target(cfg, rng, n_envs)
    return target, sample_start_positions(cfg, rng, target.position)


def connectivity_term(cfg: TargetTrackingConfig, auv_pos: ArrayLike) -> NDArray[np.float64]:
    """Connectivity term ``λ₂(L)/N − 1`` in [−1, 0] for N > 2, else 0: (n_envs, N, 3) -> (n_envs,).

    ``L`` is the Laplacian of the graph linking AUVs within ``comm_range_m``; λ₂/N is 1 for the
    complete graph and 0 for a disconnected one. For N ≤ 2 the pairwise ``communication`` term
    already says everything (λ₂ = 2 a₁₂ for N = 2).
    """
    p = np.asarray(auv_pos, dtype=np.float64)
    n = p.shape[-2]
    if n <= 2:
        return np.zeros(p.shape[:-2])
    return algebraic_connectivity(p, cfg.comm_range_m) / n - 1.0


def reward_terms(
    cfg: TargetTrackingConfig,
    target_pos: ArrayLike,
    auv_pos: ArrayLike,
    seabed_depth_m: ArrayLike,
    power_w: ArrayLike,
) -> dict[str, NDArray[np.float64]]:
    """Unweighted reward terms R_i of paper Eq. (7), each (n_envs, n_auvs).

    Args:
        cfg: task constants.
        target_pos: (n_envs, 3) target position at the end of the step [m].
        auv_pos: (n_envs, n_auvs, 3) AUV positions at the end of the step [m].
        seabed_depth_m: (n_envs, n_auvs) seabed depth under each AUV [m].
        power_w: (n_envs, n_auvs) mean electrical power over the step [W].

    Returns:
        ``tracking`` = 1[d ≤ r] − max(0, d − r)/r, d the 3-D distance to the target, r the
        tracking range [-];
        ``collision`` = −(Σ_j max(0, d_safe − d_ij) + Σ_obstacles max(0, c − s) +
        max(0, h_contact − altitude)) with s the distance to an obstacle's surface [m];
        ``depth_band`` = seabed/surface band penalty (10 m above seabed, 5 m below surface) [m];
        ``communication`` = −Σ_j max(0, d_ij − R_c)/R_c [-];
        ``connectivity`` = :func:`connectivity_term`, the same for every AUV of an env [-];
        ``energy`` = −P [W].
    """
    p = np.asarray(auv_pos, dtype=np.float64)
    t = np.asarray(target_pos, dtype=np.float64)
    seabed = np.asarray(seabed_depth_m, dtype=np.float64)
    d_t = norm(p - t[:, None, :])
    r = cfg.tracking_range_m
    tracking = (d_t <= r).astype(np.float64) - np.maximum(d_t - r, 0.0) / r

    collision = proximity_penalty(p, cfg.safe_distance_m)
    if cfg.obstacles:
        s = obstacle_surface_distance(cfg, p[..., :2])
        collision = collision - np.maximum(cfg.obstacle_clearance_m - s, 0.0).sum(axis=-1)
    collision = collision - np.maximum(cfg.terrain_contact_m - (seabed - p[..., 2]), 0.0)

    d = pairwise_distances(p)
    far = np.maximum(d - cfg.comm_range_m, 0.0) / cfg.comm_range_m
    communication = -far.sum(axis=-1)  # diagonal is 0

    return {
        "tracking": tracking,
        "collision": collision,
        "depth_band": depth_band_penalty(
            p[..., 2], seabed, cfg.seabed_band_m, cfg.surface_band_m
        ),
        "communication": communication,
        "connectivity": np.broadcast_to(connectivity_term(cfg, p)[:, None], p.shape[:2]).copy(),
        "energy": -np.asarray(power_w, dtype=np.float64) + np.zeros(p.shape[:2]),
    }


def reward(cfg: TargetTrackingConfig, terms: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
    """Paper Eq. (7): ``scale · Σ λ_i R_i`` with ``cfg.weights``: (n_envs, n_auvs)."""
    return weighted_sum(terms, cfg.weights)


def task_features(
    cfg: TargetTrackingConfig, target: TargetState, eta: ArrayLike
) -> NDArray[np.float64]:
    """o_task besides the other AUVs' offsets: the target's velocity in each AUV's body frame.

    Args:
        cfg: task constants (the scale is ``target_speed_max_mps``).
        target: the target state.
        eta: (n_envs, n_auvs, 6) AUV generalized positions.

    Returns:
        (n_envs, n_auvs, 3) ``R(Θ)ᵀ v_target / v_max`` in [-1, 1] (the vertical rate is
        ignored: it is at most 0.1 m/s).
    """
    v = target.speed[:, None] * np.stack(
        [np.cos(target.heading), np.sin(target.heading), np.zeros_like(target.heading)], -1
    )
    e = np.asarray(eta, dtype=np.float64)
    vb = to_body(e, np.broadcast_to(v[:, None, :], (*e.shape[:-1], 3)))
    return clip(vb / max(cfg.target_speed_max_mps, 1e-9), -1.0, 1.0)


def init_metrics(n_envs: int, n_auvs: int) -> TrackingMetrics:
    """Zeroed episode accumulators."""
    return TrackingMetrics(
        common=init_common(n_envs, n_auvs),
        tracking_distance_s=np.zeros((n_envs, n_auvs)),
        time_in_range_s=np.zeros((n_envs, n_auvs)),
        time_connected_s=np.zeros(n_envs),
    )


def update_metrics(
    cfg: TargetTrackingConfig,
    m: TrackingMetrics,
    *,
    target_pos: ArrayLike,
    power_w: ArrayLike,
    altitude_m: ArrayLike,
    positions: ArrayLike,
    contact: ArrayLike | None = None,
) -> TrackingMetrics:
    """Add one RL step.

    Args:
        cfg: task constants; the sub-step duration is ``rl_step_s / K``.
        m: accumulators so far.
        target_pos: (n_envs, 3) target position at the end of the step [m].
        power_w: (n_envs, n_auvs, K) power at each sub-step [W].
        altitude_m: (n_envs, n_auvs, K) altitude at each sub-step [m].
        positions: (n_envs, n_auvs, K + 1, 3) positions, the step's start first [m].
        contact: (n_envs, n_auvs) :func:`~auvlab.tasks.metrics.auv_contact` of the K sub-step
            positions with ``crash_distance_m``, if the caller has it already; None computes it.

    Tracking distance, range and connectivity are sampled at the end of the step and weighted by
    ``rl_step_s``. A collision is, at any sub-step, another AUV within ``crash_distance_m``, an
    obstacle's surface reached, or an altitude below ``terrain_contact_m``.
    """
    pos = np.asarray(positions, dtype=np.float64)
    alt = np.asarray(altitude_m, dtype=np.float64)
    sub = pos[:, :, 1:]
    collided = (auv_contact(sub, cfg.crash_distance_m) if contact is None
                else np.array(contact, dtype=bool))  # a copy: |= below
    if cfg.obstacles:
        collided |= (obstacle_surface_distance(cfg, sub[..., :2]) <= 0.0).any(axis=(-2, -1))
    collided |= (alt < cfg.terrain_contact_m).any(axis=-1)

    end = pos[:, :, -1]
    d_t = norm(end - np.asarray(target_pos, dtype=np.float64)[:, None, :])
    n = end.shape[1]
    connected = (
        np.ones(end.shape[0], dtype=bool)
        if n == 1
        else is_connected(end, cfg.comm_range_m)
    )
    dt = cfg.rl_step_s
    return TrackingMetrics(
        common=update_common(
            m.common,
            dt_s=dt / np.asarray(power_w).shape[-1],
            power_w=power_w,
            altitude_m=alt,
            positions=pos,
            collided=collided,
            danger_altitude_m=cfg.danger_altitude_m,
        ),
        tracking_distance_s=m.tracking_distance_s + d_t * dt,
        time_in_range_s=m.time_in_range_s + (d_t <= cfg.tracking_range_m) * dt,
        time_connected_s=m.time_connected_s + connected * dt,
    )


def summary(m: TrackingMetrics) -> dict[str, NDArray[np.float64]]:
    """Per-environment episode metrics, each (n_envs,).

    Returns:
        ``mean_tracking_distance_m`` and ``time_in_range_s`` (averaged over AUVs),
        ``time_connected_s``, and ``ec_w``, ``dt_s``, ``distance_m``, ``collisions`` (see
        :func:`~auvlab.tasks.metrics.common_summary`).
    """
    t = np.maximum(m.common.time_s, np.finfo(np.float64).tiny)[:, None]
    out = {
        "mean_tracking_distance_m": (m.tracking_distance_s / t).mean(axis=-1),
        "time_in_range_s": m.time_in_range_s.mean(axis=-1),
        "time_connected_s": m.time_connected_s.copy(),
    }
    out.update(common_summary(m.common))
    return out
