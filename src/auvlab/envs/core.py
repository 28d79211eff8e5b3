"""The batched environment core over ``(n_envs, n_auvs)``: one RL step in one batched call.

Every adapter (Gymnasium env, PettingZoo ``ParallelEnv``, native ``VectorEnv``) drives a
:class:`BatchedCore`: :class:`DataCollectionCore` or :class:`TargetTrackingCore`. One
:meth:`BatchedCore.step` does, for all environments at once:

1. **Action** (paper Eq. (6)): ``a ∈ [-1, 1]³`` per AUV → ``[θ_ref, ψ̇_ref, n_ref]`` by
   :class:`~auvlab.envs.config.ActionScales`. An AUV the task says hovers ignores its action;
   station-keeping references hold it over its hold point (:class:`StationKeeping`).
2. **Sub-steps**: ``rl_step_s / control_step_s`` (20) closed-loop sub-steps of the configured
   controller, sea and REMUS 100 in one compiled call (:func:`auvlab.envs.kernels.env_kernels`),
   every environment with its own sea realisation and clock; the controller sees the ADCP
   (true water velocity plus noise).
3. **Task**: the task step (buffers, service, hovering / target motion), the reward terms R_i
   and their weighted sum (paper Eq. (7)), and the episode metrics from the sub-step logs
   (energy per sub-step, danger time per sub-step below 10 m altitude, path length, collisions).
   Data collection runs it in one compiled call, :func:`auvlab.tasks.kernels.
   data_collection_step` (``task_backend = "numpy"`` runs the numpy functions it reproduces).
4. **Limits**: ``terminated`` on seabed contact or collision (and optionally leaving the area or
   broaching, :class:`Limits`); ``truncated`` at the episode length.
5. **Observation** (paper Eq. (5), :mod:`auvlab.tasks.observation`) from the sensors: ADCP
   water velocity, depth sensor, IMU attitude and rates, sonar fan, USBL fixes (when ``usbl``)
   from a USV that follows the AUVs; all noiseless when ``noise=False``. The noise is drawn
   and the USBL fixes made here; the vector is assembled by the compiled
   :func:`~auvlab.envs.kernels.assemble_observation` (``observation_backend = "numpy"`` runs
   its reference, the :mod:`auvlab.tasks.observation` functions, instead). Fewer than
   :data:`~auvlab.envs.kernels.OBSERVE_FEW_BELOW` vehicles without USBL (a single env, a
   training batch of 8) do all of it in one compiled call,
   :func:`~auvlab.envs.kernels.observe_few`, with the same draws and bits.

**Randomness.** Each environment of the batch owns one ``np.random.Generator`` and every draw
for that environment (episode layout, sea phases, Poisson arrivals, target manoeuvres, sensor
noise) comes from it, in a fixed order. Environment ``i`` of a batch therefore plays exactly the
episode a single environment plays with the same generator: a :class:`~auvlab.envs.vector.
DataCollectionVectorEnv` seeded ``s`` equals single environments seeded ``s, s + 1, ...`` bit for
bit. (Tasks draw from one generator for the whole batch; :class:`_RowGenerators` splits those
draws per environment.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from auvlab.config import validate
from auvlab.control import base as cb
from auvlab.control.registry import make_controller
from auvlab.control.s_surface import LANES
from auvlab.envs.config import EnvOptions
from auvlab.envs.draws import (
    NORMAL_FILL_ADDRESS,
    PARALLEL_ROWS,
    RowGenerators,
    every_row,
    poisson_rows,
    standard_normal_rows,
)
from auvlab.envs.kernels import (
    LIMITS,
    OBSERVE_FEW_BELOW,
    action_references,
    assemble_observation,
    assemble_observation_parallel,
    data_collection_step_drawing,
    env_kernels,
    ideal_env_substeps,
    lane_scratch,
    limit_checks,
    observe_few,
    seabed_bounds,
    seabed_depths,
    sonar_ranges,
    usv_follow,
)
from auvlab.errors import ConfigError
from auvlab.sim.gnc import euler_to_quaternion
from auvlab.sim.sea.kernels import water_velocity_batch, wave_work_size
from auvlab.sim.sea.states import Sea, draw_sea, realise_seas, sea_preset
from auvlab.sim.sensors.imu import quaternion_multiply
from auvlab.sim.sensors.sonar import beam_directions
from auvlab.sim.sensors.usbl import Usbl, slant_range
from auvlab.sim.terrain import (
    TRACKING_TERRAIN,
    Bathymetry,
    CylinderConfig,
    TerrainConfig,
    make_bathymetry,
    make_obstacles,
)
from auvlab.sim.vehicle.params import Remus100Params
from auvlab.sim.vehicle.remus100 import SERIAL_BELOW  # vehicles; fewer run on one thread
from auvlab.tasks import data_collection as dc
from auvlab.tasks import kernels as tk
from auvlab.tasks import observation as ob
from auvlab.tasks import target_tracking as tt
from auvlab.tasks.energy import shaft_power_from_torque
from auvlab.tasks.rewards import clip, norm
from auvlab.viz.record import EpisodeRecord

__all__ = ["StepResult", "BatchedCore", "DataCollectionCore", "TargetTrackingCore", "CORES"]

F64 = NDArray[np.float64]
_WAVE_GRID = 12  # wave-surface samples per axis in a record
_WAVE_EVERY_S = 10.0  # wave-surface sample period in a record [s]


@dataclass(frozen=True, slots=True)
class StepResult:
    """What one batched step returns.

    Attributes:
        obs: (n_envs, n_auvs, D) float32 observations in [-1, 1].
        reward: (n_envs, n_auvs) float64 per-AUV rewards (paper Eq. (7)).
        terminated: (n_envs,) bool, seabed contact or collision (see :class:`Limits`).
        truncated: (n_envs,) bool, the episode length was reached.
        info: per-environment arrays; ``reward_terms`` maps each term name to the unweighted
            (n_envs, n_auvs) R_i, ``reward_weighted`` to ``scale · λ_i · R_i``.
    """

    obs: NDArray[np.float32]
    reward: F64
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    info: dict[str, Any]


@dataclass(frozen=True, slots=True)
class _Measured:
    """One observation's inputs, ``(R, N, ...)`` for R environments of N AUVs.

    ``eta``/``nu`` true pose and body velocity; ``vw`` ADCP-measured NED water velocity; ``pos``
    reported positions (USBL xy when enabled, measured depth); ``goal`` each AUV's reported
    goal; ``ranges`` exact sonar ranges; ``task`` task features. Noise inputs (None when that
    sensor is noiseless): ``att_rv`` attitude-noise rotation vectors [rad], ``gyro`` gyro bias
    plus noise [rad/s], ``sonar_z`` standard normals of the range noise.
    """

    eta: F64
    nu: F64
    vw: F64
    pos: F64
    goal: F64
    ranges: F64
    task: F64
    att_rv: F64 | None
    gyro: F64 | None
    sonar_z: F64 | None


class _RowGenerators:
    """Duck-typed generator for task functions that draw for the whole batch at once.

    Splits each draw by environment so that environment ``e`` consumes only its own
    generator, exactly as a single environment would. Only rows in ``active`` draw (the rest get
    zeros). Supports the two call shapes the tasks use: ``poisson(lam)`` with the environment
    on axis 0 (arrivals) and ``random((k, n_envs))`` with the environment last (manoeuvres).
    """

    def __init__(self, gens: RowGenerators, active: NDArray[np.bool_]) -> None:
        self.gens = gens
        self.active = active

    def poisson(self, lam: Any) -> NDArray[np.int64]:
        lam = np.asarray(lam)
        if lam.shape[0] != len(self.gens):
            raise ConfigError("rng", f"poisson: env axis 0 expected, got shape {lam.shape}")
        return poisson_rows(self.gens, lam, self.active)

    def random(self, size: tuple[int, ...]) -> F64:
        size = tuple(np.atleast_1d(size))
        if size[-1] != len(self.gens):
            raise ConfigError("rng", f"random: env axis last expected, got size {size}")
        out = np.zeros(size)
        for e in np.flatnonzero(self.active):
            out[..., e] = self.gens[e].random(size[:-1])
        return out


#: BatchedCore._limits's result: terminated (E,), reasons by name (E,) each, culprits (E, N).
_Limits = tuple[NDArray[np.bool_], dict[str, NDArray[np.bool_]], NDArray[np.bool_]]


_PLANS: dict[type, tuple[tuple[str, bool], ...]] = {}


def _plan(batch: Any) -> tuple[tuple[str, bool], ...]:
    """(field name, whether it holds a dataclass) per field of the dataclass ``batch``.

    The row helpers below run on every reset, where ``dataclasses.fields``, ``is_dataclass`` and
    ``replace`` per field and level cost more than the copies themselves; each class is inspected
    once (a field holds a dataclass or an array, the same for every instance).
    """
    cls = type(batch)
    plan = _PLANS.get(cls)
    if plan is None:
        plan = _PLANS[cls] = tuple((f.name, is_dataclass(getattr(batch, f.name)))
                                   for f in fields(batch))
    return plan


def _set_rows(batch: Any, rows: NDArray[np.int64], new: Any) -> Any:
    """Copy of a (nested) frozen dataclass of arrays with rows ``rows`` taken from ``new``."""
    out = {}
    for name, nested in _plan(batch):
        a, b = getattr(batch, name), getattr(new, name)
        if nested:
            out[name] = _set_rows(a, rows, b)
        else:
            arr = np.array(a, copy=True)
            arr[rows] = b
            out[name] = arr
    return type(batch)(**out)


def _take_rows(batch: Any, rows: NDArray[np.int64]) -> Any:
    out = {}
    for name, nested in _plan(batch):
        a = getattr(batch, name)
        out[name] = _take_rows(a, rows) if nested else np.asarray(a)[rows]
    return type(batch)(**out)


def _concat_rows(parts: list[Any]) -> Any:
    if len(parts) == 1:  # one environment's part already has its one row
        return parts[0]
    out = {}
    for name, nested in _plan(parts[0]):
        vals = [getattr(p, name) for p in parts]
        out[name] = _concat_rows(vals) if nested else np.concatenate(vals, 0)
    return type(parts[0])(**out)


class BatchedCore:
    """Shared machinery of the two task cores (see the module docstring).

    Args:
        n_envs: number of environments in the batch.
        options: validated options (:func:`~auvlab.envs.config.build_options`).

    Attributes:
        n_envs, n_auvs: batch shape. obs_dim: D, one AUV's observation length.
        cfg: the task constants (with the options' ``n_auvs``, ``episode_s``, ``weights``).
    """

    task_name: ClassVar[str]
    task_features_n: ClassVar[int] = 3
    observation_backend: str = "numba"
    """'numba': the compiled Eq. (5) assembly; 'numpy': its reference (for tests). Set on an
    instance to switch one core."""
    observe_few_path: bool = True
    """Whether a few vehicles without USBL observe in one compiled call
    (:func:`~auvlab.envs.kernels.observe_few`); False: the general path (the same bits)."""

    def __init__(self, n_envs: int, options: EnvOptions) -> None:
        if n_envs < 1:
            raise ConfigError("num_envs", f"must be >= 1, got {n_envs}")
        self.opts = options
        self.n_envs = int(n_envs)
        self.n_auvs = options.n_auvs
        self._cfg: Any = self._task_config()
        self.n_sub = int(self.cfg.n_substeps)
        self.n_steps = int(self.cfg.n_steps)
        self.rl_dt = float(self.cfg.rl_step_s)
        self.dt = float(self.cfg.control_step_s)
        self.bathy: Bathymetry = make_bathymetry(self._terrain_config())
        self.obstacles = make_obstacles(self._obstacle_configs())
        b = self.bathy
        self._geo = (np.ascontiguousarray(b.depth), np.array([b.x0, b.y0, b.dx, b.dy]))
        self._lane_scratch: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.sea_cfg = sea_preset(options.sea)
        vcfg = options.vehicle.model_copy(update={"dt": self.dt})
        self.params = Remus100Params.from_config(vcfg)
        self._p = self.params.pack()
        self._method = {"euler": 0, "rk4": 1}[vcfg.integrator]
        B = self.n_envs * self.n_auvs
        self.controller = make_controller(options.controller, **options.controller_gains,
                                          batch=B)
        self.kinematic = bool(getattr(self.controller, "kinematic", False))
        self._cp = self.controller.packed()
        sensors = options.sensors
        if not options.noise:
            sensors = sensors.model_copy(update={
                k: getattr(sensors, k).model_copy(update={"noiseless": True})
                for k in ("adcp", "sonar", "usbl", "imu", "depth")
            })
        self._sensors = sensors
        self._usbl = Usbl(sensors.usbl)
        self.beams = beam_directions(sensors.sonar)
        self.n_sonar = int(self.beams.shape[0])
        self.scales = options.scales.model_copy(
            update={"sonar_range_m": sensors.sonar.max_range})
        self.obs_dim = ob.observation_size(self.n_auvs, self.n_sonar, self.task_features_n)
        # the observation kernel's constant arguments, packed once
        sc, so = self.scales, sensors.sonar
        self._scale_vec = np.array([sc.position_m, sc.current_mps, sc.depth_m,
                                    sc.angular_rate_rps, sc.sonar_range_m])
        self._adcp_bias = (np.zeros(3) if sensors.adcp.noiseless
                           else np.asarray(sensors.adcp.bias, dtype=np.float64))
        self._sonar_noise = np.array([so.noise_std, so.noise_frac, so.max_range])
        # the sonar's skip bounds and the seas' reference depth are computed once, so the grid
        # must not change under them
        self.bathy.depth.setflags(write=False)
        self._seabed_bounds = seabed_bounds(self.bathy.depth, self.bathy.dx, self.bathy.dy)
        self._mean_depth = self.bathy.mean_depth
        self._every = np.ones(n_envs, dtype=bool)  # "every environment" masks (never written)
        self._every.setflags(write=False)
        # observe_few's constant arguments: the noise layout and sensor constants, the sonar's
        # and the assembly's
        need, imu, b, obs_ = self._noise_layout(0), sensors.imu, self.bathy, self.obstacles
        self._few_args = (
            np.array([need["depth"], need["att"], need["gyro"], need["sonar"]], np.int64),
            np.array([sensors.depth.bias, sensors.depth.noise_std]),
            np.array([float(np.deg2rad(imu.attitude_noise_deg)), *imu.gyro_bias,
                      imu.gyro_noise_std]),
            (self.beams, b.depth, b.x0, b.y0, b.dx, b.dy, obs_.center, obs_.radius,
             so.max_range, so.step, *self._seabed_bounds),
            (self._scale_vec, self._adcp_bias, self._sonar_noise))
        # the step kernels' constant arguments, packed once (the options and config are fixed)
        a, st = options.action, options.station
        self._ref_scales = np.array([a.pitch_max_rad, a.yaw_rate_max_rps, a.rpm_max, st.rpm_max,
                                     st.radius_m])
        lim = options.limits
        self._limits_on = np.array([True, lim.seabed, lim.collision, lim.outside_m is not None,
                                    lim.surface])
        self._limit_bounds = self._limit_box(lim)
        self._drag_fit = tk.drag_fit_constants(self.cfg.energy)
        self.rngs = [np.random.default_rng(0)] * self.n_envs
        self.record_env: int | None = 0 if self.n_envs == 1 else None
        self._alloc()

    # ------------------------------------------------------------------ task hooks
    def _task_config(self) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def _terrain_config(self) -> TerrainConfig:  # pragma: no cover - abstract
        raise NotImplementedError

    def _obstacle_configs(self) -> tuple[CylinderConfig, ...]:
        return ()

    def _merged_task(self, model: type, weights_model: type) -> Any:
        o = self.opts
        data = dict(o.task)
        data["n_auvs"] = o.n_auvs
        if o.episode_s is not None:
            data["episode_s"] = o.episode_s
        w = dict(data.pop("weights", {}) or {})
        w.update(o.weights)
        data["weights"] = validate(weights_model, w, prefix="weights")
        return validate(model, data, prefix="task")

    # ------------------------------------------------------------------ state
    def _alloc(self) -> None:
        E, N, K, B = self.n_envs, self.n_auvs, self.n_sub, self.n_envs * self.n_auvs
        self.eta = np.zeros((B, 6))
        self.nu = np.zeros((B, 6))
        self.ua = np.zeros((B, 3))
        self.time_s = np.zeros(E)
        self.steps = np.zeros(E, dtype=np.int64)
        self.usv_xy = np.zeros((E, 2))
        self.pos_est = np.zeros((E, N, 3))
        self.hold = np.zeros((E, N, 3))
        self.seas_obj: list[Sea | None] = [None] * E
        self.seas = np.zeros((E, 8))
        self.log_eta = np.zeros((B, K, 6))
        self.log_nu = np.zeros((B, K, 6))
        self.log_ua = np.zeros((B, K, 3))
        self.log_vw = np.zeros((B, K, 3))
        self.log_speed = np.zeros((B, K))
        self.log_alt = np.zeros((B, K))
        self.vw_obs = np.zeros((B, 3))  # measured NED water velocity for the observation
        self._rec: dict[str, list[Any]] = {}

    @property
    def rngs(self) -> RowGenerators:
        """Each environment's generator, row order (assign a list or a :class:`RowGenerators`;
        the compiled draws read the C addresses it keeps)."""
        return self._rngs

    @rngs.setter
    def rngs(self, gens: Sequence[np.random.Generator]) -> None:
        self._rngs = gens if isinstance(gens, RowGenerators) else RowGenerators(gens)

    @property
    def cfg(self) -> Any:
        """The task constants, fixed at construction like :attr:`sensors`: the sub-step count,
        the limits and the compiled task step's constants and reward weights are packed from
        them once (build a new environment for other constants)."""
        return self._cfg

    @property
    def sensors(self) -> Any:
        """The sensor configuration (:class:`~auvlab.sim.world.SensorsConfig`), fixed at
        construction: the observation and sub-step kernels' constants are packed from it once,
        so it has no setter (build a new environment for other sensors)."""
        return self._sensors

    @property
    def positions(self) -> F64:
        """(n_envs, n_auvs, 3) true AUV positions, NED [m]."""
        return self.eta[:, :3].reshape(self.n_envs, self.n_auvs, 3)

    def seabed(self, xy: F64) -> F64:
        """Seabed depth [m] at (..., 2) points: :meth:`~auvlab.sim.terrain.Bathymetry.depth_at`,
        compiled (:func:`~auvlab.envs.kernels.seabed_depths`, the same bits) unless a point is
        not finite."""
        xy = np.asarray(xy, dtype=np.float64)
        flat = np.ascontiguousarray(xy.reshape(-1, 2))
        out = np.empty(flat.shape[0])
        b = self.bathy
        if seabed_depths(b.depth, b.x0, b.y0, b.dx, b.dy, flat, out):
            return out.reshape(xy.shape[:-1])
        return b.depth_at(xy)

    def goals(self) -> F64:
        """(n_envs, n_auvs or 1, 3) each AUV's current goal, NED [m]: its target node (data
        collection) or the tracked target (target tracking, one row broadcast over AUVs)."""
        return self._goal(np.arange(self.n_envs))

    # ------------------------------------------------------------------ reset
    def reset(self, rows: Any, rngs: list[np.random.Generator]) -> NDArray[np.float32]:
        """Start new episodes in environments ``rows`` with the given generators.

        Args:
            rows: environment indices (sequence of int).
            rngs: one generator per row; it becomes that environment's generator.

        Returns:
            (len(rows), n_auvs, D) float32 initial observations.
        """
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if rows.size and (rows.min() < 0 or rows.max() >= self.n_envs
                          or (rows.size > 1 and np.unique(rows).size != rows.size)):
            raise ValueError(f"reset: rows must be distinct environment indices in "
                             f"[0, {self.n_envs}), got {rows.tolist()}")
        for e, g in zip(rows, rngs, strict=True):
            self.rngs[e] = g
        starts = []
        task_parts = []
        sea_draws = []
        for e in rows:  # each environment's draws in its order: task, sea, headings
            g = self.rngs[e]
            part, start = self._task_reset(g)
            task_parts.append(part)
            sea_draws.append(draw_sea(self.sea_cfg, g))
            heading = np.pi * (2.0 * g.random(self.n_auvs) - 1.0)
            starts.append(np.concatenate([start[0], heading[:, None]], axis=-1))
        seas = realise_seas(self.sea_cfg, self._mean_depth, sea_draws)
        if self.seas.shape[1] != seas[0].packed.shape[0]:
            self.seas = np.zeros((self.n_envs, seas[0].packed.shape[0]))
        for e, sea in zip(rows, seas, strict=True):
            self.seas_obj[e] = sea
            self.seas[e] = sea.packed
        self._task_set_rows(rows, task_parts)
        N = self.n_auvs
        vidx = (rows[:, None] * N + np.arange(N)).reshape(-1)
        st = np.stack(starts).reshape(-1, 4)
        self.eta[vidx] = 0.0
        self.eta[vidx, :3] = st[:, :3]
        self.eta[vidx, 5] = st[:, 3]
        self.nu[vidx] = 0.0
        self.ua[vidx] = 0.0
        mask = np.zeros(self.n_envs * N, dtype=bool)
        mask[vidx] = True
        self.controller.reset(mask=mask)
        self.time_s[rows] = 0.0
        self.steps[rows] = 0
        pos = self.positions[rows]
        self.usv_xy[rows] = np.add.reduce(pos[..., :2], axis=1) / N  # .mean's bits, no wrapper
        self.pos_est[rows] = pos
        self.hold[rows] = pos
        for e in rows:
            self.vw_obs[e * N:(e + 1) * N] = water_velocity_batch(
                self.seas[e], np.ascontiguousarray(self.eta[e * N:(e + 1) * N, :3]), 0.0)
        if not self.sensors.adcp.noiseless:
            self.vw_obs[vidx] += self._adcp_noise(self.rngs.take(rows), self._every[:rows.size],
                                                  N * 3).reshape(-1, 3)
        obs = self._observe(rows, None)
        if self.record_env is not None and self.record_env in rows:
            self._record_start()
        return obs

    # ------------------------------------------------------------------ step
    def references(self, action: F64, hovering: NDArray[np.bool_]) -> F64:
        """(B, N_REF) references from (n_envs, n_auvs, 3) actions (clipped to [-1, 1], NaN
        counts as 0) by :class:`~auvlab.envs.config.ActionScales`. Where hovering, station
        keeping (:class:`~auvlab.envs.config.StationKeeping`): heading to the hold point (the
        current heading within 1e-6 m of it), its depth, and ``rpm_max · clip(d / radius − 1,
        0, 1)`` at horizontal distance d (compiled: :func:`~auvlab.envs.kernels.
        action_references`)."""
        ref = np.zeros((self.n_envs * self.n_auvs, cb.N_REF))
        action_references(np.asarray(action, dtype=np.float64).reshape(-1, 3),
                          np.asarray(hovering, dtype=bool).reshape(-1), self.hold.reshape(-1, 3),
                          self.eta, self._ref_scales, ref)
        return ref

    def _references_numpy(self, action: F64, hovering: NDArray[np.bool_]) -> F64:
        """:meth:`references` in numpy (the reference; ``tests/envs/test_kernels.py`` holds the
        two equal)."""
        a = clip(np.asarray(action, dtype=np.float64).reshape(-1, 3), -1.0, 1.0)
        a[np.isnan(a)] = 0.0  # clip keeps NaN; +-inf are clipped to +-1 (as nan_to_num then clip)
        s = self.opts.action
        ref = np.zeros((a.shape[0], cb.N_REF))
        ref[:, cb.REF_THETA] = a[:, 0] * s.pitch_max_rad
        ref[:, cb.REF_PSI_DOT] = a[:, 1] * s.yaw_rate_max_rps
        ref[:, cb.REF_N] = 0.5 * (a[:, 2] + 1.0) * s.rpm_max
        hv = np.asarray(hovering, dtype=bool).reshape(-1)
        if hv.any():
            st = self.opts.station
            hold = self.hold.reshape(-1, 3)[hv]
            e = self.eta[hv]
            d = hold[:, :2] - e[:, :2]
            dist = np.hypot(d[:, 0], d[:, 1])
            ref[hv, cb.REF_THETA] = 0.0
            ref[hv, cb.REF_PSI_DOT] = 0.0
            ref[hv, cb.REF_PSI] = np.where(dist > 1e-6, np.arctan2(d[:, 1], d[:, 0]), e[:, 5])
            ref[hv, cb.REF_HEADING_MODE] = 1.0
            ref[hv, cb.REF_Z] = hold[:, 2]
            ref[hv, cb.REF_DEPTH_MODE] = 1.0
            ref[hv, cb.REF_N] = st.rpm_max * np.clip(dist / st.radius_m - 1.0, 0.0, 1.0)
        return ref

    def _adcp_noise(self, gens: RowGenerators, active: NDArray[np.bool_], m: int) -> F64:
        """(len(gens), m) ADCP noise: row e is ``gens[e].normal(0, noise_std, m)`` where
        ``active``, else 0 (NumPy's ``random_normal`` is ``0 + s * standard normal`` element by
        element, so one call of :func:`~auvlab.envs.draws.standard_normal_rows` gives it)."""
        z = np.zeros((len(gens), m))
        standard_normal_rows(gens, z, active)
        return 0.0 + self.sensors.adcp.noise_std * z

    def _simulate(self, ref: F64, active: NDArray[np.bool_]
                  ) -> tuple[F64, NDArray[np.bool_]]:
        """Run the sub-steps in place; returns the (B, 3) ADCP-measured water velocity of the
        last sub-step (the observation's) and the (B,) vehicles whose pose is not finite."""
        B, K, N = self.n_envs * self.n_auvs, self.n_sub, self.n_auvs
        adcp = self.sensors.adcp
        if not adcp.noiseless and not self.kinematic:
            noise = self._adcp_noise(self.rngs, active, N * K * 3).reshape(B, K, 3)
        else:
            noise = np.zeros((B, K, 3))
        t0 = self.time_s.copy()
        if self.kinematic:
            ideal_env_substeps(self._cp, self.seas, N, self.eta, self.nu, ref, t0, self.dt, K,
                               self.log_eta, self.log_nu, self.log_vw, *self._geo,
                               self.log_speed, self.log_alt)
            self.log_ua[:] = 0.0
            if not adcp.noiseless:
                noise[:, -1] = self._adcp_noise(self.rngs, active, N * 3).reshape(B, 3)
            return (self.log_vw[:, -1] + noise[:, -1],
                    ~np.logical_and.reduce(np.isfinite(self.eta), axis=1))
        # the law over lanes from a chunk's worth of vehicles on (same bits either way; a few
        # vehicles in 16 lanes cost more than they save: the single env 0.95x)
        lanes = self.controller.lanes if B >= LANES else None
        kern = env_kernels(self.controller.law, self.opts.flow_every, lanes)[
            1 if B < SERIAL_BELOW else 0]
        vw_meas, diverged = np.empty((B, 3)), np.empty(B, dtype=bool)
        if lanes is not None and (self._lane_scratch is None or self._lane_scratch[1].shape[2]
                                  != wave_work_size(self.seas[0])):
            self._lane_scratch = lane_scratch(B, self.seas)
        kern(self._cp, self.controller.state.data, self._p, self.seas,
             N, self.eta, self.nu, self.ua, ref, noise, t0, self.dt, K, self._method,
             self.log_eta, self.log_nu, self.log_ua, self.log_vw, *self._geo, self.log_speed,
             self.log_alt, vw_meas, diverged, self._lane_scratch)
        return vw_meas, diverged

    def _power(self, hovering: NDArray[np.bool_]) -> tuple[F64, F64]:
        """(n_envs, n_auvs, K) electrical power at each sub-step and (n_envs, n_auvs) its mean
        over the step [W]."""
        E, N, K = self.n_envs, self.n_auvs, self.n_sub
        energy = self.cfg.energy
        speed = self.log_speed
        if energy.model == "drag_fit":
            kern = tk.drag_fit_power if E * N < SERIAL_BELOW else tk.drag_fit_power_parallel
            p, mean = kern(speed, np.asarray(hovering, bool).reshape(E * N), self._drag_fit)
            return p.reshape(E, N, K), mean.reshape(E, N)
        from auvlab.sim.vehicle.remus100 import _propeller  # see report: make it public

        n = self.log_ua[..., 2]
        _, q = _propeller(self.params, n.reshape(-1), speed.reshape(-1))
        p = shaft_power_from_torque(q.reshape(n.shape), n) / energy.motor_efficiency
        p = (p + energy.hotel_power_w).reshape(E, N, K)
        return p, p.mean(axis=-1)

    def step(self, action: F64, active: NDArray[np.bool_] | None = None) -> StepResult:
        """Advance every environment by one RL step.

        Args:
            action: (n_envs, n_auvs, 3) actions in [-1, 1] (clipped; NaN counts as 0).
            active: (n_envs,) bool; only these environments draw random numbers (the others,
                e.g. about to be autoreset, are stepped but their results are discarded).

        Returns:
            The :class:`StepResult`.
        """
        E, N, K = self.n_envs, self.n_auvs, self.n_sub
        active = self._every if active is None else np.asarray(active, dtype=bool)
        hovering = self._hovering()
        start = self.positions.copy()
        ref = self.references(np.asarray(action).reshape(E, N, 3), hovering)
        self.vw_obs, diverged = self._simulate(ref, active)
        diverged = diverged.reshape(E, N)
        if np.logical_or.reduce(diverged, axis=None):  # (= .all, .any: without their wrappers)
            self._sanitize()
        pos_sub = self.log_eta[..., :3].reshape(E, N, K, 3)
        positions = np.concatenate([start[:, :, None], pos_sub], axis=2)
        altitude = self.log_alt.reshape(E, N, K)
        power, power_w = self._power(hovering)  # power_w: the reward's and info's
        end = pos_sub[:, :, -1]
        seabed_end = altitude[..., -1] + end[..., 2]
        # AUV-AUV contact at any sub-step, once: the collision limit and the metrics both use it
        contact = tk.auv_contact(pos_sub, self.cfg.crash_distance_m)
        # limits first: the task's reward charges the AUVs that end the episode (crash term)
        terminated, reasons, culprits = self._limits(pos_sub, altitude, diverged, contact)
        rng = _RowGenerators(self.rngs, active)
        terms, reward, info = self._task_step(rng, start, end, seabed_end, power, power_w,
                                              altitude, positions, culprits, contact)
        self.time_s += self.rl_dt
        self.steps += 1
        usv = np.empty_like(self.usv_xy)  # usv_step, compiled
        usv_follow(self.usv_xy, end, self.sensors.usv.max_speed * self.rl_dt, usv)
        self.usv_xy = usv
        truncated = (self.steps >= self.n_steps) & ~terminated
        rows = active.nonzero()[0]
        if every_row(rows, self.n_envs):  # (_observe returns a new array)
            obs = self._observe(rows, info.get("_events"))
        else:
            obs = np.zeros((E, N, self.obs_dim), dtype=np.float32)
            if rows.size:
                obs[rows] = self._observe(rows, info.get("_events"))
        info.pop("_events", None)
        w = self.cfg.weights
        info["reward_terms"] = terms
        weighted = info.pop("_weighted", None)  # a compiled task step's (same bits)
        info["reward_weighted"] = weighted if weighted is not None else {
            k: w.scale * getattr(w, k) * v for k, v in terms.items()}
        info["terminated_by"] = reasons
        info["time_s"] = self.time_s.copy()
        info["power_w"] = power_w
        done = terminated | truncated
        if np.logical_or.reduce(done):
            info["episode"] = self.summary()
        if self.record_env is not None and active[self.record_env]:
            self._record_step(info)
        return StepResult(obs, reward, terminated, truncated, info)

    def _sanitize(self) -> None:
        bad = ~np.isfinite(self.eta).all(axis=1) | ~np.isfinite(self.nu).all(axis=1)
        self.eta[bad] = np.nan_to_num(self.eta[bad], nan=0.0, posinf=0.0, neginf=0.0)
        self.nu[bad] = 0.0
        self.ua[bad] = 0.0
        self.log_eta[bad] = self.eta[bad][:, None]
        self.log_nu[bad] = 0.0
        self.log_speed[bad] = 0.0
        self.log_alt[bad] = (self.seabed(self.eta[bad, :2]) - self.eta[bad, 2])[:, None]

    def _limits(self, pos_sub: F64, altitude: F64, diverged: NDArray[np.bool_],
                contact: NDArray[np.bool_]) -> _Limits:
        """Termination per environment, its reasons, and the AUVs that caused it (compiled:
        :func:`~auvlab.envs.kernels.limit_checks`).

        Args:
            pos_sub: (n_envs, n_auvs, K, 3) sub-step positions [m].
            altitude: (n_envs, n_auvs, K) sub-step altitudes [m].
            diverged: (n_envs, n_auvs) AUVs whose state became non-finite.
            contact: (n_envs, n_auvs) AUVs within the crash distance of another at any sub-step
                (:func:`~auvlab.tasks.metrics.auv_contact`).

        Returns:
            ``terminated`` (n_envs,); ``reasons``: name -> (n_envs,) bool; ``culprits``
            (n_envs, n_auvs): the AUVs that met a limit this step (both AUVs of a colliding
            pair), the ones a task's crash term charges.
        """
        E, N = self.n_envs, self.n_auvs
        lim = self.opts.limits
        collided = (self._collided(pos_sub, contact) if lim.collision
                    else np.zeros((E, N), dtype=bool))
        culprits = np.zeros((E, N), dtype=bool)
        reasons = np.zeros((len(LIMITS), E), dtype=bool)
        terminated = np.zeros(E, dtype=bool)
        limit_checks(np.asarray(diverged, dtype=bool), collided, altitude, pos_sub,
                     self._limit_bounds, self._limits_on, culprits, reasons, terminated)
        return terminated, {k: reasons[r] for r, k in enumerate(LIMITS)
                            if self._limits_on[r]}, culprits

    def _limit_box(self, lim: Any) -> F64:
        """:func:`~auvlab.envs.kernels.limit_checks`'s bounds: the seabed contact altitude and
        the outside box (the area widened by ``outside_m``) [m]."""
        ax, ay = self._area()
        m = lim.outside_m if lim.outside_m is not None else 0.0
        return np.array([lim.seabed_contact_m, -m, ax + m, ay + m])

    def _limits_numpy(self, pos_sub: F64, altitude: F64, diverged: NDArray[np.bool_],
                      contact: NDArray[np.bool_]) -> _Limits:
        """:meth:`_limits` in numpy (the reference; ``tests/envs/test_kernels.py`` holds the two
        equal)."""
        lim = self.opts.limits
        anyof = np.logical_or.reduce  # = ndarray.any, without the method's Python wrapper
        per_auv: dict[str, NDArray[np.bool_]] = {"diverged": np.asarray(diverged, dtype=bool)}
        if lim.seabed:
            per_auv["seabed"] = anyof(altitude < lim.seabed_contact_m, axis=2)
        if lim.collision:
            per_auv["collision"] = self._collided(pos_sub, contact)
        if lim.outside_m is not None:
            ax, ay = self._area()
            xy = pos_sub[..., :2]
            m = lim.outside_m
            out = (xy[..., 0] < -m) | (xy[..., 0] > ax + m) | (xy[..., 1] < -m) | (
                xy[..., 1] > ay + m)
            per_auv["outside"] = anyof(out, axis=2)
        if lim.surface:
            per_auv["surface"] = anyof(pos_sub[..., 2] < 0.0, axis=2)
        culprits = np.zeros((self.n_envs, self.n_auvs), dtype=bool)
        for v in per_auv.values():
            culprits |= v
        reasons = {k: anyof(v, axis=1) for k, v in per_auv.items()}
        return anyof(culprits, axis=1), reasons, culprits

    def _collided(self, pos_sub: F64, contact: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """(n_envs, n_auvs) AUVs that collided this step: the AUV-AUV ``contact`` (the target
        tracking adds its obstacles). Returns ``contact`` itself, which the metrics use too: an
        override must copy it before changing it."""
        return contact

    # ------------------------------------------------------------------ observation
    def _observe(self, rows: NDArray[np.int64], events: Any) -> NDArray[np.float32]:
        """Paper Eq. (5) for environments ``rows``: (len(rows), n_auvs, D) float32."""
        N, S = self.n_auvs, self.n_sonar
        R = rows.size
        if every_row(rows, self.n_envs):  # views (only read here), no gathers
            eta, nu = self.eta.reshape(R, N, 6), self.nu.reshape(R, N, 6)
            vw = self.vw_obs.reshape(R, N, 3)
        else:
            vidx = (rows[:, None] * N + np.arange(N)).reshape(-1)
            eta, nu = self.eta[vidx].reshape(R, N, 6), self.nu[vidx].reshape(R, N, 6)
            vw = self.vw_obs[vidx].reshape(R, N, 3)
        sn = self.sensors
        goal_true = self._goal(rows)
        n_goal = goal_true.shape[1] if self._goal_is_target else 0
        if (self.observe_few_path and R * N < OBSERVE_FEW_BELOW and NORMAL_FILL_ADDRESS
                and not self.opts.usbl and self._backend("observation_backend") == "numba"):
            return self._observe_few(rows, eta, nu, vw, goal_true, events)
        need = self._noise_layout(n_goal)
        total = sum(need.values())
        z = np.zeros((R, total))
        if total:
            standard_normal_rows(self.rngs.take(rows), z, self._every[:R])
        cut, off = {}, 0
        for k, n in need.items():
            cut[k] = z[:, off:off + n]
            off += n
        pos = eta[..., :3]
        pos_obs = pos
        goal = goal_true
        if self.opts.usbl:
            usv = self.usv_xy[rows]
            pts = pos if not n_goal else np.concatenate([pos, goal_true], axis=1)
            r = slant_range(usv, pts)
            valid = r <= sn.usbl.max_range
            fix = pts.copy()
            if need["usbl"]:
                fix = fix + cut["usbl"].reshape(pts.shape) * self._usbl.sigma(r)[..., None]
            prev = self.pos_est[rows]
            own = np.where(valid[:, :N, None], fix[:, :N], prev)
            self.pos_est[rows] = own
            pos_obs = own
            if n_goal:
                goal = np.where(valid[:, N:, None], fix[:, N:], goal_true)
        z_meas = pos[..., 2].copy()
        if need["depth"]:
            z_meas = z_meas + sn.depth.bias + sn.depth.noise_std * cut["depth"]
        pos_rep = np.concatenate([pos_obs[..., :2], z_meas[..., None]], axis=-1)
        att_rv = gyro = None
        if need["att"]:
            att_rv = np.deg2rad(sn.imu.attitude_noise_deg) * cut["att"].reshape(R, N, 3)
            gyro = np.asarray(sn.imu.gyro_bias) + sn.imu.gyro_noise_std * cut["gyro"].reshape(
                R, N, 3)
        ranges = np.empty((R * N, S))
        b = self.bathy
        sonar_ranges(np.ascontiguousarray(eta.reshape(R * N, 6)), self.beams, b.depth, b.x0,
                     b.y0, b.dx, b.dy, self.obstacles.center, self.obstacles.radius,
                     sn.sonar.max_range, sn.sonar.step, ranges, self._seabed_bounds)
        m = _Measured(eta=eta, nu=nu, vw=vw, pos=pos_rep,
                      goal=goal if goal.shape == (R, N, 3) else np.broadcast_to(goal, (R, N, 3)),
                      ranges=ranges.reshape(R, N, S),
                      task=np.asarray(self._task_obs(rows, eta, events), dtype=np.float64),
                      att_rv=att_rv, gyro=gyro,
                      sonar_z=cut["sonar"].reshape(R, N, S) if need["sonar"] else None)
        if self._backend("observation_backend") == "numba":
            return self._assemble_numba(m)
        return self._assemble_numpy(m)

    def _noise_layout(self, n_goal: int) -> dict[str, int]:
        """Standard normals per environment and observation, by sensor, in drawing order (one
        block per environment): USBL fixes (the AUVs', then ``n_goal`` goals'), depth, attitude,
        gyro, sonar; 0 for a noiseless sensor."""
        sn, N = self.sensors, self.n_auvs
        return {"usbl": 3 * (N + n_goal) if self.opts.usbl and not sn.usbl.noiseless else 0,
                "depth": 0 if sn.depth.noiseless else N,
                "att": 0 if sn.imu.noiseless else 3 * N,
                "gyro": 0 if sn.imu.noiseless else 3 * N,
                "sonar": 0 if sn.sonar.noiseless else self.n_sonar * N}

    def _observe_few(self, rows: NDArray[np.int64], eta: F64, nu: F64, vw: F64, goal: F64,
                     events: Any) -> NDArray[np.float32]:
        """:meth:`_observe` without USBL for a few vehicles in one compiled call
        (:func:`~auvlab.envs.kernels.observe_few`; the same draws and bits as the general
        path, which ``tests/envs/test_kernels.py`` checks)."""
        R, N = rows.size, self.n_auvs
        B = R * N
        layout, dep, imu_n, sonar, assembly = self._few_args
        task = np.asarray(self._task_obs(rows, eta, events), dtype=np.float64)
        out = np.empty((B, self.obs_dim), dtype=np.float32)
        observe_few(NORMAL_FILL_ADDRESS, self.rngs.take(rows).bitgen, layout,
                    np.ascontiguousarray(eta.reshape(B, 6)), np.ascontiguousarray(nu.reshape(B, 6)),
                    np.ascontiguousarray(vw.reshape(B, 3)),
                    np.ascontiguousarray(np.broadcast_to(goal, (R, N, 3)).reshape(B, 3)),
                    np.ascontiguousarray(task.reshape(B, -1)), N, dep, imu_n, *sonar, *assembly,
                    out)
        return out.reshape(R, N, self.obs_dim)

    def _backend(self, name: str) -> str:
        """The value of the backend switch ``name``: 'numba' (compiled) or 'numpy' (reference)."""
        value = getattr(self, name)
        if value not in ("numba", "numpy"):
            raise ConfigError(name, f"must be 'numba' or 'numpy', got {value!r}")
        return str(value)

    def _assemble_numba(self, m: _Measured) -> NDArray[np.float32]:
        """Paper Eq. (5) from the measurements (compiled: :func:`~auvlab.envs.kernels.
        assemble_observation`)."""
        R, N, S = m.ranges.shape
        B = R * N

        def flat(a: F64 | None, k: int) -> F64:
            if a is None:
                return np.zeros((0, k))
            return np.ascontiguousarray(a, dtype=np.float64).reshape(B, k)

        gyro = flat(m.gyro, 3) if m.gyro is not None else np.zeros((B, 3))
        out = np.empty((B, self.obs_dim), dtype=np.float32)
        b = self.bathy
        kern = assemble_observation if B < SERIAL_BELOW else assemble_observation_parallel
        kern(
            flat(m.eta, 6), flat(m.nu, 6), flat(m.vw, 3), flat(m.pos, 3), flat(m.goal, 3),
            flat(m.ranges, S), flat(m.task, m.task.shape[-1]), N, b.depth, b.x0, b.y0, b.dx,
            b.dy, self._scale_vec, self._adcp_bias, flat(m.att_rv, 3), gyro,
            flat(m.sonar_z, S), self._sonar_noise, out)
        return out.reshape(R, N, self.obs_dim)

    def _assemble_numpy(self, m: _Measured) -> NDArray[np.float32]:
        """:meth:`_assemble_numba` with the numpy functions of :mod:`auvlab.tasks.observation`
        (the reference; ``tests/envs/test_kernels.py`` holds the two equal)."""
        sn, sc = self.sensors, self.scales
        eta, pos_obs = m.eta, m.pos
        eta_obs = eta.copy()
        eta_obs[..., :3] = pos_obs
        v_body = ob.to_body(eta, m.vw)
        if not sn.adcp.noiseless:
            v_body = v_body + np.asarray(sn.adcp.bias)
        q = euler_to_quaternion(eta[..., 3:6])
        rates = m.nu.copy()
        if m.att_rv is not None:
            rv = m.att_rv
            ang = np.linalg.norm(rv, axis=-1, keepdims=True)
            axis = np.divide(rv, ang, out=np.zeros_like(rv), where=ang > 0)
            dq = np.concatenate([np.cos(0.5 * ang), axis * np.sin(0.5 * ang)], axis=-1)
            q = quaternion_multiply(q, dq)
            q = q / np.linalg.norm(q, axis=-1, keepdims=True)
            q = np.where(q[..., :1] < 0.0, -q, q)
        if m.gyro is not None:
            rates[..., 3:6] += m.gyro
        ranges = m.ranges
        if m.sonar_z is not None:
            sd = np.hypot(sn.sonar.noise_std, sn.sonar.noise_frac * ranges)
            noisy = np.clip(ranges + m.sonar_z * sd, 0.0, sn.sonar.max_range)
            ranges = np.where(ranges < sn.sonar.max_range, noisy, ranges)
        parts = [
            ob.goal_offset(eta_obs, m.goal, sc),
            ob.water_velocity(eta, v_body, sc, "body"),
            ob.depth_features(pos_obs[..., 2], self.seabed(eta[..., :2]), sc),
            q,
            ob.angular_rates(rates, sc),
            ob.sonar_features(ranges, sc),
            ob.other_auvs(eta_obs, pos_obs, sc),
            ob.task_features(m.task),
        ]
        obs = np.concatenate(parts, axis=-1)
        return np.clip(np.nan_to_num(obs), -1.0, 1.0).astype(np.float32)

    def _take(self, batch: Any, rows: NDArray[np.int64]) -> Any:
        """:func:`_take_rows`, or ``batch`` itself when ``rows`` is every environment in order:
        read-only callers need no copies."""
        return batch if every_row(rows, self.n_envs) else _take_rows(batch, rows)

    _goal_is_target: ClassVar[bool] = False

    # ------------------------------------------------------------------ task hooks (abstract)
    def _task_reset(self, rng: np.random.Generator) -> tuple[Any, F64]:  # pragma: no cover
        raise NotImplementedError

    def _task_set_rows(self, rows: NDArray[np.int64], parts: list[Any]) -> None:  # pragma: no cover
        raise NotImplementedError

    def _task_step(self, rng: Any, start: F64, end: F64, seabed_end: F64, power: F64,
                   power_w: F64, altitude: F64, positions: F64, culprits: NDArray[np.bool_],
                   contact: NDArray[np.bool_]
                   ) -> tuple[dict[str, F64], F64, dict[str, Any]]:  # pragma: no cover
        """Task step, reward terms and metrics; ``start``/``end`` (E, N, 3) positions at the
        step's start and end, ``power`` (E, N, K) the sub-steps' power and ``power_w`` (E, N)
        its mean, ``culprits`` (E, N) the AUVs that ended the episode, ``contact`` (E, N) the
        AUV-AUV contacts of the step (for the metrics)."""
        raise NotImplementedError

    def _task_obs(self, rows: NDArray[np.int64], eta: F64, events: Any) -> F64:  # pragma: no cover
        raise NotImplementedError

    def _goal(self, rows: NDArray[np.int64]) -> F64:  # pragma: no cover
        raise NotImplementedError

    def _hovering(self) -> NDArray[np.bool_]:
        return np.zeros((self.n_envs, self.n_auvs), dtype=bool)

    def _area(self) -> tuple[float, float]:  # pragma: no cover
        raise NotImplementedError

    def summary(self) -> dict[str, F64]:  # pragma: no cover
        """Per-environment episode metrics so far, each (n_envs,)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ recording
    def _record_start(self) -> None:
        e = self.record_env
        assert e is not None
        self._rec = {k: [] for k in ("t", "pose", "commands", "target", "usv",
                                     "service_t", "service_node", "service_auv", "wave_t",
                                     "wave_eta")}
        self._record_sample(e)

    def _record_sample(self, e: int) -> None:
        N = self.n_auvs
        r = self._rec
        t = float(self.time_s[e])
        r["t"].append(t)
        r["pose"].append(self.eta[e * N:(e + 1) * N].copy())  # split in record()
        r["commands"].append(self.ua[e * N:(e + 1) * N].copy())
        r["usv"].append(self.usv_xy[e].copy())
        tgt = self._record_target(e)
        if tgt is not None:
            r["target"].append(tgt)
        sea = self.seas_obj[e]
        # only the sample times: record() evaluates the surfaces not evaluated yet (this
        # episode's sea is fixed), so a step costs no wave sum and rendering every step stays O(T)
        if sea is not None and sea.waves is not None and (
                not r["wave_t"] or t - r["wave_t"][-1] >= _WAVE_EVERY_S - 1e-9):
            r["wave_t"].append(t)

    def _record_target(self, e: int) -> F64 | None:
        return None

    def _record_step(self, info: dict[str, Any]) -> None:
        e = self.record_env
        assert e is not None
        if not self._rec:
            return
        self._record_sample(e)
        served = info.get("served")
        node = info.get("served_node")
        if served is not None:
            for i in served[e].nonzero()[0]:
                self._rec["service_t"].append(float(self.time_s[e]))
                self._rec["service_node"].append(int(node[e, i]))
                self._rec["service_auv"].append(int(i))

    def record(self, metadata: dict[str, Any] | None = None) -> EpisodeRecord:
        """The recorded episode of environment :attr:`record_env` so far, one sample per RL step.

        Raises:
            ConfigError: nothing was recorded (no reset yet, or a batch without ``record_env``).
        """
        e = self.record_env
        if e is None or not self._rec:
            raise ConfigError("record", "no episode recorded yet: call reset() first")
        r = self._rec
        b = self.bathy
        nx, ny = b.shape
        pose = np.stack(r["pose"])
        meta = {"sea": self.opts.sea, "controller": self.opts.controller,
                "n_auvs": self.n_auvs, "usbl": self.opts.usbl, "noise": self.opts.noise,
                "episode_s": float(self.cfg.episode_s)}
        meta.update(metadata or {})
        kwargs: dict[str, Any] = dict(
            task=self.task_name,
            t=np.asarray(r["t"]),
            pos=np.ascontiguousarray(pose[..., :3]),
            euler=np.ascontiguousarray(pose[..., 3:6]),
            seabed_x=b.x0 + b.dx * np.arange(nx),
            seabed_y=b.y0 + b.dy * np.arange(ny),
            seabed_depth=b.depth.T,
            commands=np.stack(r["commands"]),
            command_names=("delta_r [rad]", "delta_s [rad]", "n [rpm]"),
            usv=np.stack(r["usv"]),
            metadata=meta,
        )
        if r["target"]:
            kwargs["target"] = np.stack(r["target"])
        if self.obstacles.count:
            kwargs["obstacles"] = np.column_stack([self.obstacles.center, self.obstacles.radius])
        if r["wave_t"]:
            ax, ay = self._area()
            gx, gy = np.linspace(0.0, ax, _WAVE_GRID), np.linspace(0.0, ay, _WAVE_GRID)
            X, Y = np.meshgrid(gx, gy)
            xy = np.stack([X.ravel(), Y.ravel()], axis=-1)
            sea = self.seas_obj[e]
            for t in r["wave_t"][len(r["wave_eta"]):]:
                r["wave_eta"].append(sea.elevation(xy, t).reshape(_WAVE_GRID, _WAVE_GRID))
            kwargs.update(wave_t=np.asarray(r["wave_t"]), wave_x=gx, wave_y=gy,
                          wave_eta=np.stack(r["wave_eta"]))
        kwargs.update(self._record_extra(e))
        return EpisodeRecord(**kwargs)

    def _record_extra(self, e: int) -> dict[str, Any]:
        return {}


class DataCollectionCore(BatchedCore):
    """Batched 3D data collection (:mod:`auvlab.tasks.data_collection`)."""

    task_name = "data_collection"

    def _task_config(self) -> dc.DataCollectionConfig:
        return self._merged_task(dc.DataCollectionConfig, dc.RewardWeights)

    def _terrain_config(self) -> TerrainConfig:
        return TerrainConfig(size_n=self.cfg.area_x_m, size_e=self.cfg.area_y_m)

    def _area(self) -> tuple[float, float]:
        return float(self.cfg.area_x_m), float(self.cfg.area_y_m)

    task_backend: str = "numba"
    """'numba': the task step in one compiled call (:mod:`auvlab.tasks.kernels`); 'numpy': the
    :mod:`auvlab.tasks.data_collection` functions it reproduces bit for bit. Set on an instance
    to switch one core."""

    def _alloc(self) -> None:
        super()._alloc()
        # (state, events, their o_task) of the compiled step
        self._features: tuple[Any, ...] = (None, None, None)
        self._step_constants = tk.step_constants(self.cfg, self.n_sub)
        E, N = self.n_envs, self.n_auvs
        M = self.cfg.n_nodes
        self.state = dc.DataCollectionState(
            nodes=dc.NodeField(np.zeros((E, M, 3)), np.ones((E, M)), np.zeros((E, M))),
            targets=np.tile(np.arange(N, dtype=np.int64), (E, 1)),
            hover_s=np.zeros((E, N)),
            time_s=np.zeros(E),
        )
        self.metrics = dc.init_metrics(E, N)
        self.last_events = self._no_events(E)

    def _no_events(self, n: int) -> dc.DataCollectionEvents:
        N = self.n_auvs
        return dc.DataCollectionEvents(
            served=np.zeros((n, N), dtype=bool),
            served_node=np.full((n, N), -1, dtype=np.int64),
            link_rate_bps=np.zeros((n, N)),
            hover_assigned_s=np.zeros((n, N)),
            retargeted=np.zeros((n, N), dtype=bool),
            overflows=np.zeros(n, dtype=np.int64),
            held_targets=np.zeros((n, N), dtype=np.int64),
        )

    def _task_reset(self, rng: np.random.Generator) -> tuple[Any, F64]:
        return dc.reset(self.cfg, rng, 1, self.seabed)

    def _task_set_rows(self, rows: NDArray[np.int64], parts: list[Any]) -> None:
        new = _concat_rows(parts)
        self.state = _set_rows(self.state, rows, new)
        self.metrics = _set_rows(self.metrics, rows, dc.init_metrics(rows.size, self.n_auvs))
        self.last_events = _set_rows(self.last_events, rows, self._no_events(rows.size))

    def _hovering(self) -> NDArray[np.bool_]:
        return self.state.hovering

    def _goal(self, rows: NDArray[np.int64]) -> F64:
        # one flat gather: 2.5x faster than indexing with two index arrays (1024 envs), the
        # same values
        pos = self.state.nodes.positions
        flat = (rows[:, None] * pos.shape[1] + self.state.targets[rows]).reshape(-1)
        return pos.reshape(-1, 3)[flat].reshape(rows.size, -1, 3)

    def _task_step(self, rng: Any, start: F64, end: F64, seabed_end: F64, power: F64,
                   power_w: F64, altitude: F64, positions: F64, culprits: NDArray[np.bool_],
                   contact: NDArray[np.bool_]) -> tuple[dict[str, F64], F64, dict[str, Any]]:
        hovering_before = self.state.hovering
        step = (self._task_step_numba if self._backend("task_backend") == "numba"
                else self._task_step_numpy)
        state, events, terms, reward, self.metrics, weighted = step(
            rng, start, end, seabed_end, power, power_w, altitude, positions, culprits, contact)
        if events.served.any():
            self.hold = np.where(events.served[..., None], end, self.hold)
        self.state = state
        self.last_events = events
        info = {"served": events.served, "served_node": events.served_node,
                "hovering": state.hovering, "action_ignored": hovering_before,
                "targets": state.targets.copy(), "overflows": events.overflows,
                "_events": events, "_weighted": weighted}
        return terms, reward, info

    def _task_step_numpy(self, rng: Any, start: F64, end: F64, seabed_end: F64, power: F64,
                         power_w: F64, altitude: F64, positions: F64, culprits: NDArray[np.bool_],
                         contact: NDArray[np.bool_]) -> tuple[Any, ...]:
        """The task's step, reward and metrics by the numpy functions of
        :mod:`auvlab.tasks.data_collection` (the reference)."""
        cfg = self.cfg
        state, events = dc.step(cfg, self.state, rng, end)
        terms = dc.reward_terms(cfg, state, events, end, seabed_end, power_w, start, culprits)
        metrics = dc.update_metrics(cfg, self.metrics, events, power_w=power,
                                    altitude_m=altitude, positions=positions, contact=contact)
        return state, events, terms, dc.reward(cfg, terms), metrics, None

    def _task_step_numba(self, rng: Any, start: F64, end: F64, seabed_end: F64, power: F64,
                         power_w: F64, altitude: F64, positions: F64, culprits: NDArray[np.bool_],
                         contact: NDArray[np.bool_]) -> tuple[Any, ...]:
        """:meth:`_task_step_numpy` in one compiled call
        (:func:`auvlab.tasks.kernels.data_collection_step`), the arrivals drawn first as
        :func:`~auvlab.tasks.data_collection.add_arrivals` draws them: in the same call for
        fewer than ``PARALLEL_ROWS`` environments
        (:func:`~auvlab.envs.kernels.data_collection_step_drawing`), else by the threaded
        :func:`~auvlab.envs.draws.poisson_rows` and the step on numba's threads
        (:func:`~auvlab.tasks.kernels.data_collection_step_parallel`, the same bits)."""
        cfg, st, m = self.cfg, self.state, self.metrics
        c, w = self._step_constants
        nodes, mc = st.nodes, m.common
        rest = (st.targets, st.hover_s, st.time_s, start, end, seabed_end, power_w, power,
                altitude, positions, culprits, contact, mc.time_s, mc.energy_j, mc.danger_time_s,
                mc.distance_m, mc.collisions, m.served, m.overflows, c, w)
        ok = False
        if isinstance(rng, _RowGenerators) and self.n_envs < PARALLEL_ROWS:
            g = rng.gens
            ok, out = data_collection_step_drawing(g.next_double, g.state, g.pcg64, rng.active,
                                                   cfg.rl_step_s, nodes.positions, nodes.rates,
                                                   nodes.buffers, *rest)
        if not ok:  # (a mean NumPy refuses: its own draw raises the error)
            arrivals = rng.poisson(nodes.rates * cfg.rl_step_s)
            kern = (tk.data_collection_step if self.n_envs < PARALLEL_ROWS
                    else tk.data_collection_step_parallel)
            out = kern(nodes.positions, nodes.rates, nodes.buffers, arrivals, *rest)
        state, events, terms, reward, metrics, weighted, feat = tk.unpack_step(nodes, out)
        self._features = (state, events, feat)
        return state, events, terms, reward, metrics, weighted

    def _task_obs(self, rows: NDArray[np.int64], eta: F64, events: Any) -> F64:
        events = events if events is not None else self.last_events
        st, ev, feat = self._features
        if not (st is self.state and ev is events):  # else the compiled step computed these
            # row-wise arithmetic: the whole batch's features, then the rows, is the same bits
            # and cheaper than gathering the rows of every state and event array first
            feat = dc.task_features(self.cfg, self.state, events)
        return feat if every_row(rows, self.n_envs) else feat[rows]

    def summary(self) -> dict[str, F64]:
        """Per-environment episode metrics so far (SSN, EC, DT, ...), each (n_envs,)."""
        return dc.summary(self.metrics)

    def _record_extra(self, e: int) -> dict[str, Any]:
        r = self._rec
        return {"nodes": self.state.nodes.positions[e].copy(),
                "service_t": np.asarray(r["service_t"], dtype=np.float64),
                "service_node": np.asarray(r["service_node"], dtype=np.int64),
                "service_auv": np.asarray(r["service_auv"], dtype=np.int64)}


class TargetTrackingCore(BatchedCore):
    """Batched 3D target tracking (:mod:`auvlab.tasks.target_tracking`)."""

    task_name = "target_tracking"
    _goal_is_target = True

    def _task_config(self) -> tt.TargetTrackingConfig:
        return self._merged_task(tt.TargetTrackingConfig, tt.TrackingRewardWeights)

    def _terrain_config(self) -> TerrainConfig:
        return TRACKING_TERRAIN.model_copy(
            update={"size_n": self.cfg.region_x_m, "size_e": self.cfg.region_y_m})

    def _obstacle_configs(self) -> tuple[CylinderConfig, ...]:
        return tuple(self.cfg.obstacles)

    def _area(self) -> tuple[float, float]:
        return float(self.cfg.region_x_m), float(self.cfg.region_y_m)

    def _alloc(self) -> None:
        super()._alloc()
        E, N = self.n_envs, self.n_auvs
        z = np.zeros(E)
        self.target = tt.TargetState(np.zeros((E, 3)), z.copy(), z.copy(), z.copy(), z.copy(),
                                     z.copy())
        self.metrics = tt.init_metrics(E, N)

    def _task_reset(self, rng: np.random.Generator) -> tuple[Any, F64]:
        return tt.reset(self.cfg, rng, 1)

    def _task_set_rows(self, rows: NDArray[np.int64], parts: list[Any]) -> None:
        self.target = _set_rows(self.target, rows, _concat_rows(parts))
        self.metrics = _set_rows(self.metrics, rows, tt.init_metrics(rows.size, self.n_auvs))

    def _goal(self, rows: NDArray[np.int64]) -> F64:
        return self.target.position[rows][:, None, :]

    def _collided(self, pos_sub: F64, contact: NDArray[np.bool_]) -> NDArray[np.bool_]:
        hit = super()._collided(pos_sub, contact).copy()
        if self.obstacles.count:
            s = tt.obstacle_surface_distance(self.cfg, pos_sub[..., :2])  # (E, N, K, M)
            hit |= (s <= 0.0).any(axis=(2, 3))
        return hit

    def _task_step(self, rng: Any, start: F64, end: F64, seabed_end: F64, power: F64,
                   power_w: F64, altitude: F64, positions: F64, culprits: NDArray[np.bool_],
                   contact: NDArray[np.bool_]) -> tuple[dict[str, F64], F64, dict[str, Any]]:
        cfg = self.cfg
        self.target = tt.step_target(cfg, self.target, rng, self.rl_dt)
        terms = tt.reward_terms(cfg, self.target.position, end, seabed_end, power_w)
        reward = tt.reward(cfg, terms)
        self.metrics = tt.update_metrics(cfg, self.metrics, target_pos=self.target.position,
                                         power_w=power, altitude_m=altitude, positions=positions,
                                         contact=contact)
        d = norm(end - self.target.position[:, None, :])
        info = {"target_distance_m": d, "target": self.target.position.copy()}
        return terms, reward, info

    def _task_obs(self, rows: NDArray[np.int64], eta: F64, events: Any) -> F64:
        return tt.task_features(self.cfg, self._take(self.target, rows), eta)

    def summary(self) -> dict[str, F64]:
        """Per-environment episode metrics so far (tracking distance, time in range, ...)."""
        return tt.summary(self.metrics)

    def _record_target(self, e: int) -> F64 | None:
        return self.target.position[e].copy()


#: task name -> core class.
CORES: dict[str, type[BatchedCore]] = {
    "data_collection": DataCollectionCore,
    "target_tracking": TargetTrackingCore,
}
