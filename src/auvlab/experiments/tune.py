"""``auvlab tune``: the LLM-enhanced joint optimisation (paper Sec. III-C) on the real task.

:func:`auvlab.tuning.run_tuning` is generic over three callables; this module supplies them:

* :class:`TrainStep` (``train``): :func:`auvlab.rl.train.train` in the first iteration, then
  :func:`auvlab.rl.train.resume` from the previous iteration's checkpoint, with the reward
  weights λ and controller gains ζ of the iteration written into the run's ``config.toml``
  (the **Ideal** controller in the Ideal stage: no control characteristics, paper Sec. III-C).
  Each iteration trains in its own folder ``iter_NNN/train``, seeded from a copy of the previous
  one (checkpoint files hard-linked: they are written once), so a kill during iteration k
  leaves iterations < k untouched and a resumed iteration k restarts from exactly the same
  state. It returns the iteration's per-episode series (:func:`auvlab.rl.train.read_series`)
  tagged higher- or lower-is-better.
* :class:`EvaluateStep` (``evaluate``): deterministic evaluation with the building blocks of
  :mod:`auvlab.rl.evaluate` (``metrics.json``, ``metrics.md``, ``episode.npz``): SSN, EC [W],
  DT [s] and the rest, the first episode's 2-D trajectories for the Fig. 3 panel, and that
  episode's actions mapped through the environment's action scales (paper Eq. (6)) into the
  policy's own reference record ``[θ_ref, ψ̇_ref, n_ref]`` (``policy_reference.npz``). The
  environment exposes neither in its record nor in ``info``; the actions are what the policy
  commanded (while an AUV hovers the environment overrides them with station keeping).
* :class:`TrackStep` (``track``): the tracking experiment
  (:func:`auvlab.experiments.tracking.track_one`) with the iteration's ζ, on a reference built
  from that record: heading ψ_ref = ψ0 + ∫ψ̇_ref dt (what the S-surface integrates internally),
  depth z_ref = z0 − ∫ U sin θ_ref dt (U the recorded speed), n_ref as commanded. When the
  record is unusable (shorter than ``min_reference_s``, mean propeller reference below
  ``min_rpm``, or heading and depth references without excitation) it falls back to the shipped
  Fig. 4 reference, and the iteration record's ``tracking_info`` says so and why. Features per
  channel are :func:`auvlab.control.metrics.channel_features`; one PNG per channel.

:func:`build_space` derives the parameter space from the config models: every weight field of
the task's reward-weight model (kind ``reward_weight``; ``scale``, the overall factor, is not a
term) and the controller's gain fields (kind ``controller_gain``; :data:`GAIN_SELECTORS`), each
bounded to default/100 … default×100 or the model's own tighter bounds. :func:`env_facts` builds
the environment abstract from the configs. :func:`run_tune` puts it together and writes the run
folder (``iterations.jsonl``, ``transcript.jsonl``, ``run.json``, ``summary.json``, the plots
under ``iter_NNN/`` and the Fig. 3-style ``summary.png``).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from auvlab.config import dump_toml, load_toml
from auvlab.control.metrics import channel_features
from auvlab.control.reference import load_reference
from auvlab.control.registry import make_controller
from auvlab.errors import ConfigError
from auvlab.rl.config import TrainConfig, resolve, with_overrides
from auvlab.tuning.advisors import Advisor, make_advisor
from auvlab.tuning.config import TuneConfig
from auvlab.tuning.figures import summary_figure
from auvlab.tuning.loop import Stage, TuningProblem, TuningResult, run_tuning
from auvlab.tuning.preferences import Preferences, load_preferences
from auvlab.tuning.protocols import (
    ChannelTracking,
    Evaluation,
    IterationState,
    TrackingResult,
    TrainResult,
)
from auvlab.tuning.schemas import ParamSpace, ParamSpec
from auvlab.tuning.transcript import Transcript

__all__ = [
    "GAIN_SELECTORS",
    "REWARD_WEIGHT_MODELS",
    "UNDER_REGULATED",
    "GainField",
    "demonstrated_train_config",
    "build_space",
    "env_facts",
    "gains_to_config",
    "TrainStep",
    "EvaluateStep",
    "TrackStep",
    "run_tune",
    "small_real_run",
]

UNDER_REGULATED: dict[str, float] = {"yaw.zeta1": 0.1, "yaw.zeta2": 1.0}
"""Paper Fig. 3's under-regulated yaw start, ζ = (0.1, 1)."""


def demonstrated_train_config(train_steps: int, **fields: Any) -> TrainConfig:
    """Training settings for a tuning run: the shipped policies' recipe, scaled to its budget.

    The ``demo`` TD3 profile with the scripted-guidance warm-up (:mod:`auvlab.rl.scripted`)
    over the first half of iteration 0 (``learning_starts = train_steps // 2``), 1000
    behaviour-cloning and 1000 critic pre-training steps, then TD3+BC. Later iterations
    continue that policy. Why: with plain TD3 a policy trained for a tuning budget (thousands
    of steps) serves no nodes, so SSN, the task metric the loop must improve, stays at 0 and
    only the tracking metrics can move (measured: the heuristic run at 6000 steps per
    iteration). ``fields``: further :class:`~auvlab.rl.config.TrainConfig` fields.
    """
    hp = {"learning_starts": max(1, train_steps // 2), "bc_steps": 1000,
          "critic_pretrain_steps": 1000, **fields.pop("hyperparams", {})}
    return TrainConfig(profile="demo", warmup="scripted", hyperparams=hp, **fields)

#: series of ``progress.csv`` that are bookkeeping, not performance.
_SKIP_SERIES = ("step", "episode", "wall_s")
#: direction of the performance series (reward terms ``term/*`` and weighted ``reward/*``
#: always have a fixed sign such that higher is better, RewardWeights' docstring).
_LOWER_IS_BETTER = frozenset({"ec", "dt", "collisions", "overflows", "terminated",
                              "mean_tracking_distance_m"})


def _reward_weight_models() -> dict[str, type[BaseModel]]:
    from auvlab.tasks.data_collection import RewardWeights
    from auvlab.tasks.target_tracking import TrackingRewardWeights

    return {"data-collection": RewardWeights, "target-tracking": TrackingRewardWeights}


REWARD_WEIGHT_MODELS: dict[str, type[BaseModel]] = _reward_weight_models()
"""Task name -> its reward-weight model (λ of paper Eq. (7); field names = term names)."""

_NOT_A_TERM = ("scale",)  # the overall factor multiplies every term; it is no λ_i


# --------------------------------------------------------------------------------------------
# Parameter space
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class GainField:
    """One tunable gain of a controller config: where it sits and what it does.

    Attributes:
        path: field path in the config model, e.g. ``("yaw", "zeta1")`` or ``("K_d",)``.
        channel: tracking channel it acts on (``"yaw"`` or ``"depth"``).
        role: ``"zeta1"``/``"zeta2"`` (S-surface), ``"kp"``/``"ki"``/``"kd"`` (PID), None.
    """

    path: tuple[str, ...]
    channel: str
    role: str | None = None

    @property
    def name(self) -> str:
        """Parameter name: the dotted path (``"yaw.zeta1"``)."""
        return ".".join(self.path)


#: a controller sub-model's field name -> tracking channel (the pitch loop is the depth loop's
#: inner loop; the policy commands pitch directly, paper Eq. (6)).
_CHANNEL_OF = {"yaw": "yaw", "pitch": "depth", "depth": "depth"}


def _nested(config_type: type[BaseModel], roles: tuple[str, ...]) -> list[GainField]:
    """Gains of every sub-model field of ``config_type`` that has all of ``roles``' fields."""
    out = []
    for name, info in config_type.model_fields.items():
        sub = info.default
        if isinstance(sub, BaseModel) and all(r in type(sub).model_fields for r in roles) \
                and name in _CHANNEL_OF:
            out += [GainField((name, r), _CHANNEL_OF[name], r) for r in roles]
    return out


def _s_surface() -> list[GainField]:
    from auvlab.control.s_surface import SSurfaceConfig

    return _nested(SSurfaceConfig, ("zeta1", "zeta2"))


def _pid() -> list[GainField]:
    from auvlab.control.pid import PidConfig

    return _nested(PidConfig, ("kp", "ki", "kd"))


def _pvs() -> list[GainField]:
    # PvsConfig is flat, so its gains are named here: the SMC heading loop (Fossen 2021,
    # Sec. 16.3) and the depth/pitch loops; the reference-model and Nomoto parameters are
    # models, not gains, and stay fixed.
    yaw = ("lam", "K_d", "K_sigma")
    depth = ("Kp_z", "Kp_theta", "Kd_theta", "Ki_theta", "K_w")
    return [GainField((n,), "yaw") for n in yaw] + [GainField((n,), "depth") for n in depth]


GAIN_SELECTORS: dict[str, Callable[[], list[GainField]]] = {
    "s-surface": _s_surface,
    "pid": _pid,
    "pvs": _pvs,
    "pvs-paper": _pvs,
}
"""Controller name -> its tunable gains (STYLE rule 11: a registry, not if/elif)."""


def _bounds(info: FieldInfo, default: float) -> tuple[float, float]:
    """default/100 … default×100, tightened by the field's own ge/gt/le/lt constraints."""
    lo, hi = default / 100.0, default * 100.0
    for m in info.metadata:
        for attr, is_lower in (("ge", True), ("gt", True), ("le", False), ("lt", False)):
            v = getattr(m, attr, None)
            if v is None:
                continue
            if is_lower:
                lo = max(lo, float(v) if attr == "ge" else math.nextafter(float(v), math.inf))
            else:
                hi = min(hi, float(v) if attr == "le" else math.nextafter(float(v), -math.inf))
    return lo, hi


def _field_at(model: BaseModel, path: tuple[str, ...]) -> tuple[FieldInfo, float]:
    obj: Any = model
    for p in path[:-1]:
        obj = getattr(obj, p)
    return type(obj).model_fields[path[-1]], float(getattr(obj, path[-1]))


def build_space(task: str, controller: str, controller_config: BaseModel | None = None,
                weights: Mapping[str, float] | None = None) -> ParamSpace:
    """The declared λ and ζ of ``task`` under ``controller``, derived from the config models.

    Args:
        task: ``"data-collection"`` or ``"target-tracking"``.
        controller: a key of :data:`GAIN_SELECTORS`.
        controller_config: starting gains (default: the controller's defaults).
        weights: starting λ overrides (default: the task's defaults).

    Returns:
        Reward weights ``reward.<term>`` (positive defaults only: a zero weight cannot be
        scaled), then gains named by their path (``yaw.zeta1``, ``pitch.zeta2``, ``depth.kp``).

    Raises:
        ConfigError: unknown task or controller, or a weight override that is not a field.
    """
    model_type = REWARD_WEIGHT_MODELS.get(task)
    if model_type is None:
        raise ConfigError("task", f"unknown task {task!r}; known: {sorted(REWARD_WEIGHT_MODELS)}")
    select = GAIN_SELECTORS.get(controller)
    if select is None:
        raise ConfigError("controller", f"no tunable gains declared for {controller!r}; "
                          f"known: {sorted(GAIN_SELECTORS)}")
    from auvlab.config import validate

    wm = validate(model_type, dict(weights or {}), prefix="weights")
    specs: list[ParamSpec] = []
    for name, info in type(wm).model_fields.items():
        v = getattr(wm, name)
        if name in _NOT_A_TERM or isinstance(v, bool) or not isinstance(v, (int, float)) or v <= 0:
            continue
        lo, hi = _bounds(info, float(v))
        specs.append(ParamSpec(name=f"reward.{name}", kind="reward_weight", default=float(v),
                               lower=lo, upper=hi, description=info.description or ""))
    cfg = controller_config if controller_config is not None else make_controller(controller).config
    for g in select():
        info, v = _field_at(cfg, g.path)
        if v <= 0:
            continue
        lo, hi = _bounds(info, v)
        specs.append(ParamSpec(name=g.name, kind="controller_gain", default=v, lower=lo,
                               upper=hi, channel=g.channel, role=g.role,
                               description=f"{controller} {info.description or ''}".strip()))
    return ParamSpace(specs=tuple(specs))


def _split(params: Mapping[str, float], space: ParamSpace
           ) -> tuple[dict[str, float], dict[str, float]]:
    weights = {s.name.removeprefix("reward."): float(params[s.name])
               for s in space.specs if s.kind == "reward_weight"}
    gains = {s.name: float(params[s.name]) for s in space.specs if s.kind == "controller_gain"}
    return weights, gains


def gains_to_config(controller: str, gains: Mapping[str, float],
                    base: BaseModel | None = None) -> BaseModel:
    """The controller's config model with ``gains`` (dotted names) applied, validated.

    Raises:
        ConfigError: a gain outside the model's bounds (the field is named).
    """
    from auvlab.config import validate

    cfg = base if base is not None else make_controller(controller).config
    data = cfg.model_dump()
    for name, v in gains.items():
        node = data
        *head, last = name.split(".")
        for p in head:
            node = node[p]
        node[last] = float(v)
    return validate(type(cfg), data, prefix=controller)


# --------------------------------------------------------------------------------------------
# Environment abstract
# --------------------------------------------------------------------------------------------
def env_facts(config: TrainConfig, statistic_samples: int = 50) -> dict[str, Any]:
    """Facts for the environment abstract, from the configs (nothing typed by hand).

    Args:
        config: the training config (task, sea, AUVs, episode length, environment options).
        statistic_samples: instants sampled for the sea preset's max-speed statistic
            (:func:`auvlab.sim.sea.states.max_speed_statistic`, 400 points each).
    """
    from auvlab.envs.config import build_options
    from auvlab.sim.sea.states import build_sea, max_speed_statistic, sea_preset
    from auvlab.sim.terrain import TerrainConfig

    opts = build_options(**config.env_kwargs())
    sea_cfg = sea_preset(config.sea)
    sea = build_sea(sea_cfg, depth=40.0, rng=np.random.default_rng(0))
    vmax, p99 = max_speed_statistic(sea, np.random.default_rng(1), n_times=statistic_samples)
    terrain = TerrainConfig()
    ctrl = make_controller(config.controller).config
    act = getattr(ctrl, "actuators", None)
    facts: dict[str, Any] = {
        "task": {"name": config.task, "auvs": config.n_auvs,
                 "episode_s": config.episode_s if config.episode_s is not None else "task default"},
        "sea": {"preset": config.sea,
                "max_horizontal_water_speed_at_10m_m_s": round(vmax, 2),
                "p99_horizontal_water_speed_at_10m_m_s": round(p99, 2),
                "waves": sea_cfg.model_dump(mode="json").get("waves"),
                "steady_current": sea_cfg.model_dump(mode="json").get("current")},
        "terrain": {"kind": terrain.kind, "area_m": [terrain.size_n, terrain.size_e],
                    "depth_min_m": terrain.depth_min, "depth_max_m": terrain.depth_max,
                    "depth_mean_m": terrain.depth_mean},
        "vehicle": {"model": "REMUS 100",
                    "pitch_ref_max_deg": round(math.degrees(opts.action.pitch_max_rad), 1),
                    "yaw_rate_ref_max_deg_s": round(math.degrees(opts.action.yaw_rate_max_rps), 1),
                    "rpm_max": opts.action.rpm_max,
                    "control_step_s": opts.vehicle.dt},
        "controller": {"name": config.controller},
    }
    if act is not None:
        facts["vehicle"]["fin_limit_deg"] = round(math.degrees(act.delta_max), 1)
    return facts


# --------------------------------------------------------------------------------------------
# train
# --------------------------------------------------------------------------------------------
def _copy_run(src: Path, dst: Path) -> None:
    """Copy a training run folder; checkpoint files are hard-linked (written once)."""
    def copy(s: str, d: str) -> object:
        if f"{os.sep}checkpoints{os.sep}" in s:
            try:
                os.link(s, d)
                return d
            except OSError:
                pass
        return shutil.copy2(s, d)

    shutil.copytree(src, dst, copy_function=copy, ignore=shutil.ignore_patterns("tb", ".*.tmp"))


@dataclass
class TrainStep:
    """The loop's ``train``: TD3 with the iteration's λ and ζ (see module docstring).

    Args:
        base: the training config (task, sea, AUVs, profile, hyper-parameters, episode length);
            ``steps``, ``weights``, ``controller_gains`` and ``checkpoint_every`` are set here.
        space: the parameter space (to split params into λ and ζ).
    """

    base: TrainConfig
    space: ParamSpace

    def __call__(self, params: Mapping[str, float], budget: int, workdir: Path,
                 state: IterationState) -> TrainResult:
        from auvlab.rl.evaluate import atomic_write_text
        from auvlab.rl.train import latest_checkpoint, read_series, resume, train

        weights, gains = _split(params, self.space)
        controller = "ideal" if state.ideal else self.base.controller
        ctrl_gains = {} if state.ideal else gains_to_config(self.base.controller, gains
                                                            ).model_dump(mode="json")
        run = Path(workdir) / "train"
        if run.exists():  # a killed attempt at this iteration: start it again
            shutil.rmtree(run)
        start = 0
        if state.checkpoint is None:
            cfg = self.base.model_copy(update={
                "steps": budget, "controller": controller, "weights": weights,
                "controller_gains": ctrl_gains, "checkpoint_every": budget,
                "keep_checkpoints": 1, "seed": state.seed})
            result = train(cfg, run)
        else:
            _copy_run(Path(state.checkpoint), run)
            ck = latest_checkpoint(run)
            if ck is None:
                raise ConfigError("checkpoint", f"{state.checkpoint} holds no checkpoint")
            start = int(json.loads((ck.parent / "latest.json").read_text())["step"])
            old = load_toml(TrainConfig, run / "config.toml")
            cfg = with_overrides(old, steps=start + budget, controller=controller,
                                 weights=weights, controller_gains=ctrl_gains)
            atomic_write_text(run / "config.toml", dump_toml(cfg))
            result = resume(run)
        ck = latest_checkpoint(run)
        if ck is None or int(json.loads((ck.parent / "latest.json").read_text())["step"]) \
                != result.steps:
            raise ConfigError("train_steps", "the last checkpoint must fall on the iteration's "
                              "end: keep train_steps a multiple of the environment count")
        series_all = read_series(run)
        steps = series_all.get("step", [])
        keep = [i for i, s in enumerate(steps) if s > start]
        series = {k: [v[i] for i in keep] for k, v in series_all.items()
                  if k not in _SKIP_SERIES and not k.startswith("return_auv")
                  and len(v) == len(steps)}
        hib = {k: k not in _LOWER_IS_BETTER for k in series}
        info = {"steps": result.steps, "episodes": len(keep), "controller": controller,
                "wall_s": round(result.wall_s, 2), "updates": result.updates}
        return TrainResult(series=series, higher_is_better=hib, checkpoint=str(run), info=info)


# --------------------------------------------------------------------------------------------
# evaluate
# --------------------------------------------------------------------------------------------
class _RecordingActor:
    """Wraps the policy and keeps environment 0's actions (E, N, A) -> (N, A) per step."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.actions: list[np.ndarray] = []

    def act(self, obs: np.ndarray) -> np.ndarray:
        a = self.policy.act(obs)
        self.actions.append(np.clip(np.asarray(a[0], dtype=np.float64), -1.0, 1.0))
        return a


@dataclass
class EvaluateStep:
    """The loop's ``evaluate`` (see module docstring).

    Args:
        episodes: evaluation episodes (episode i from seed ``seed + i``).
        seed: evaluation seed (kept apart from the training seeds).
    """

    episodes: int = 2
    seed: int = 10_000

    def __call__(self, params: Mapping[str, float], train: TrainResult, workdir: Path,
                 state: IterationState) -> Evaluation:
        from auvlab.envs.config import build_options
        from auvlab.rl.evaluate import (
            atomic_write_text,
            load_run_policy,
            markdown_table,
            play_episodes,
        )
        from auvlab.viz.record import RECORD_FILENAME

        if train.checkpoint is None:
            raise ConfigError("checkpoint", "evaluate needs the trained run folder")
        learners, cfg = load_run_policy(train.checkpoint)
        out = Path(workdir) / "eval"
        actor = _RecordingActor(learners)
        rows, mean, std, rec = play_episodes(cfg, self.episodes, self.seed, actor, record=True)
        doc = {"policy": str(train.checkpoint), "controller": cfg.controller, "sea": cfg.sea,
               "seed": self.seed, "episodes": rows, "mean": mean, "std": std}
        atomic_write_text(out / "metrics.json", json.dumps(doc, indent=2))
        atomic_write_text(out / "metrics.md", markdown_table(rows, mean, std, f"iteration "
                                                             f"{state.iteration}"))
        traj: dict[str, list[list[float]]] = {}
        if rec is not None:
            rec.save(out / RECORD_FILENAME)
            for i in range(rec.pos.shape[1]):
                traj[f"auv{i}"] = [rec.pos[:, i, 0].tolist(), rec.pos[:, i, 1].tolist()]
            n = int(rows[0]["length"])
            acts = np.stack(actor.actions[:n])  # (T, N, 3)
            s = build_options(**cfg.env_kwargs()).action
            np.savez_compressed(
                out / "policy_reference.npz",
                t=np.asarray(rec.t[:n]), theta_ref=acts[..., 0] * s.pitch_max_rad,
                psi_dot_ref=acts[..., 1] * s.yaw_rate_max_rps,
                n_ref=0.5 * (acts[..., 2] + 1.0) * s.rpm_max,
                pos=np.asarray(rec.pos[: n + 1]), euler=np.asarray(rec.euler[: n + 1]))
        return Evaluation(metrics=mean, trajectories=traj)


# --------------------------------------------------------------------------------------------
# track
# --------------------------------------------------------------------------------------------
#: channel_features settings of the tracking experiment (as in experiments/tracking.track_one).
_YAW = {"angle": True, "band": 1.0, "min_step": 10.0, "settle_abs": 2.0}
_DEPTH = {"band": 0.1, "min_step": 1.0, "settle_abs": 0.2}


def _policy_reference(path: Path, dt: float, min_s: float, min_rpm: float,
                      water_depth: float) -> tuple[dict[str, np.ndarray] | None, str]:
    """The tracking reference from a policy record (AUV 0), or (None, why not)."""
    if not path.is_file():
        return None, "no policy reference record (the evaluation recorded no episode)"
    with np.load(path) as d:
        rec = {k: np.asarray(d[k]) for k in d.files}
    t_rl = rec["t"]
    if len(t_rl) < 2 or t_rl[-1] - t_rl[0] < min_s:
        return None, f"the evaluation episode is shorter than {min_s:g} s"
    rl_dt = float(t_rl[1] - t_rl[0])
    k = int(round(rl_dt / dt))
    theta = np.repeat(rec["theta_ref"][:, 0], k)
    psi_dot = np.repeat(rec["psi_dot_ref"][:, 0], k)
    n_ref = np.repeat(rec["n_ref"][:, 0], k)
    if float(np.mean(n_ref)) < min_rpm:
        return None, (f"the policy's mean propeller reference {np.mean(n_ref):.0f} rpm is below "
                      f"{min_rpm:g} rpm (the fins have no authority)")
    pos = rec["pos"][:, 0]
    speed = np.repeat(np.linalg.norm(np.diff(pos, axis=0), axis=1) / rl_dt, k)[: len(theta)]
    psi = rec["euler"][0, 0, 2] + np.concatenate([[0.0], np.cumsum(psi_dot[:-1]) * dt])
    z_dot = -speed * np.sin(theta)
    z = np.clip(pos[0, 2] + np.concatenate([[0.0], np.cumsum(z_dot[:-1]) * dt]),
                2.0, water_depth - 2.0)
    z_dot = np.gradient(z, dt)
    if np.ptp(np.degrees(psi)) < 10.0 and np.ptp(z) < 1.0:
        return None, "the policy's heading and depth references barely move (< 10 deg, < 1 m)"
    n = len(theta)
    return {"t": np.arange(n) * dt, "z_ref": z, "z_dot_ref": z_dot, "psi_ref": psi,
            "psi_dot_ref": psi_dot, "n_ref": n_ref}, "policy"


@dataclass
class TrackStep:
    """The loop's ``track`` (see module docstring).

    Args:
        controller: the controller whose gains are tuned (a law controller).
        sea: sea preset of the tracking run.
        space: the parameter space (to pick the gains out of params).
        reference: ``"policy"`` (the evaluation episode's record, Fig. 4 as fallback) or
            ``"fig4"`` (always the shipped Fig. 4 reference).
        duration_s: seconds of the reference tracked at most.
        min_reference_s: shortest usable policy record [s].
        min_rpm: smallest usable mean propeller reference [rpm].
        seed: sea realisation and ADCP-noise seed.
        plots: write one PNG per channel.
    """

    controller: str
    sea: str
    space: ParamSpace
    reference: Literal["policy", "fig4"] = "policy"
    duration_s: float = 200.0
    min_reference_s: float = 30.0
    min_rpm: float = 600.0
    seed: int = 0
    plots: bool = True
    water_depth: float = 40.0
    _fig4: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def _reference(self, workdir: Path, dt: float) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        why = "reference = fig4 was asked for"
        if self.reference == "policy":
            ref, why = _policy_reference(workdir / "eval" / "policy_reference.npz", dt,
                                         self.min_reference_s, self.min_rpm, self.water_depth)
            if ref is not None:
                n = min(len(ref["t"]), int(round(self.duration_s / dt)))
                return {k: v[:n] for k, v in ref.items()}, {
                    "reference": "policy", "source": "eval/policy_reference.npz (AUV 0)"}
        if not self._fig4:
            self._fig4.update(load_reference())
        n = min(len(self._fig4["t"]), int(round(self.duration_s / dt)))
        return {k: v[:n] for k, v in self._fig4.items()}, {
            "reference": "fig4", "fallback": self.reference == "policy", "why": why}

    def __call__(self, params: Mapping[str, float], workdir: Path,
                 state: IterationState) -> TrackingResult:
        from auvlab.experiments.tracking import track_one
        from auvlab.sim.vehicle.params import VehicleConfig

        _, gains = _split(params, self.space)
        cfg = gains_to_config(self.controller, gains)
        ref, info = self._reference(Path(workdir), float(VehicleConfig().dt))
        r = track_one(self.controller, self.sea, ref, self.seed, cfg,
                      water_depth=self.water_depth)
        t = r["t"]
        series = {"yaw": (np.degrees(ref["psi_ref"]), np.degrees(r["psi"]), _YAW, "deg"),
                  "depth": (ref["z_ref"], r["z"], _DEPTH, "m")}
        channels = {}
        for ch, (y_ref, y, opts, unit) in series.items():
            feats = dict(r["metrics"][ch])
            extra = channel_features(t, y_ref, y, **opts)
            feats.update({k: extra[k] for k in ("rise_reached", "nrmse", "lag")})
            plot = None
            if self.plots:
                label = ", ".join(f"{s.role or s.name}={params[s.name]:.3g}"
                                  for s in self.space.specs if s.channel == ch)
                plot = _plot(Path(workdir) / f"track_{ch}.png", t, y_ref, y, ch, unit, label,
                             state.iteration, info["reference"])
            channels[ch] = ChannelTracking(feats, plot)
        info["duration_s"] = round(float(t[-1] + t[1] - t[0]), 2)
        return TrackingResult(channels, info)


def _plot(path: Path, t: np.ndarray, ref: np.ndarray, y: np.ndarray, ch: str, unit: str,
          label: str, iteration: int, source: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 2.6))
    ax.plot(t, ref, "k--", lw=1.0, label="reference")
    ax.plot(t, y, lw=1.0, label=f"actual ({label})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{ch} [{unit}]")
    if ch == "depth":
        ax.invert_yaxis()
    ax.set_title(f"iteration {iteration}: {ch} tracking ({source} reference), {label}",
                 fontsize=8)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# run_tune
# --------------------------------------------------------------------------------------------
def run_tune(
    task: str,
    sea: str,
    advisor: str | Advisor,
    out: str | Path,
    *,
    config: TuneConfig | None = None,
    controller: str = "s-surface",
    train_config: TrainConfig | None = None,
    initial: Mapping[str, float] | None = None,
    preferences: Preferences | str | Path | None = None,
    reference: Literal["policy", "fig4"] = "policy",
    eval_episodes: int = 2,
    track_duration_s: float = 200.0,
    resume: bool = False,
    stages: list[Stage] | None = None,
) -> TuningResult:
    """Tune λ and ζ of ``task`` under ``controller`` in sea ``sea``; write the run folder ``out``.

    Args:
        task: ``"data-collection"`` or ``"target-tracking"``.
        sea: ``"calm"``, ``"es"`` or ``"ves"``.
        advisor: ``"heuristic"``, ``"openai"``, ``"optuna"``, or an advisor object.
        out: the run folder.
        config: loop settings (default :class:`TuneConfig` with ``advisor``).
        controller: the controller whose gains are tuned (``s-surface``; ``pid``/``pvs`` for
            the baselines, as the paper did before comparing).
        train_config: training settings (profile, AUVs, episode length, hyper-parameters);
            task, sea and controller are taken from the arguments. Default:
            :func:`demonstrated_train_config` for ``config.train_steps``.
        initial: starting values by parameter name (e.g. :data:`UNDER_REGULATED`); the rest
            start at the configs' defaults.
        preferences: requirements TOML path or model (default: the shipped one).
        reference: tracking reference source (see :class:`TrackStep`).
        eval_episodes: evaluation episodes per iteration.
        track_duration_s: seconds of reference tracked per iteration.
        resume: continue an interrupted run in ``out``.
        stages: stages (default: Ideal reward stage, then the controlled stage).

    Returns:
        The :class:`~auvlab.tuning.loop.TuningResult`; ``out/summary.png`` is the Fig. 3-style
        summary.

    Raises:
        ConfigError: an invalid task, sea, controller, initial value or setting (named).
        RunFolderError: ``out`` holds another run, or records without ``resume``.
    """
    from auvlab.config import validate

    cfg = config or TuneConfig()
    if isinstance(advisor, str):
        cfg = validate(TuneConfig, {**cfg.model_dump(), "advisor": advisor}, prefix="tune")
    base = (train_config or demonstrated_train_config(cfg.train_steps)).model_copy(
        update={"task": task, "sea": sea, "controller": controller, "seed": cfg.seed})
    base = resolve(validate(TrainConfig, base.model_dump(), prefix="train"))
    space = build_space(task, controller)
    start = space.defaults()
    for k, v in (initial or {}).items():
        if k not in start:
            raise ConfigError(f"initial.{k}", f"not a tuned parameter; known: {space.names}")
        s = space[k]
        if not s.lower <= float(v) <= s.upper:
            raise ConfigError(f"initial.{k}", f"{v} outside [{s.lower:g}, {s.upper:g}]")
        start[k] = float(v)
    prefs = preferences if isinstance(preferences, Preferences) else load_preferences(preferences)
    problem = TuningProblem(space=space, preferences=prefs, env_facts=env_facts(base),
                            initial=start)
    run_dir = Path(out)
    run_dir.mkdir(parents=True, exist_ok=True)
    transcript = Transcript(run_dir / "transcript.jsonl")
    adv = make_advisor(cfg, transcript) if isinstance(advisor, str) else advisor
    train = TrainStep(base, space)
    evaluate = EvaluateStep(eval_episodes, seed=10_000 + cfg.seed)
    track = TrackStep(controller, sea, space, reference=reference, duration_s=track_duration_s,
                      seed=cfg.seed)
    result = run_tuning(cfg, problem, train, evaluate, track, adv, run_dir, resume=resume,
                        stages=stages, transcript=getattr(getattr(adv, "client", None),
                                                          "transcript", None) or transcript)
    summary_figure(run_dir)
    return result


def small_real_run(advisor: str | Advisor, out: str | Path, **kw: Any) -> TuningResult:
    """Fig. 3's under-regulated yaw start on the real task at a budget 2 cores can afford.

    Data collection under ES, 2 AUVs, 300-s episodes; one Ideal and up to five controlled
    iterations of 6,000 training steps (:func:`demonstrated_train_config`, 0.25 updates per
    step), 4 evaluation episodes, 200 s of tracking, patience 3. The slow test
    (``tests/experiments/test_tune.py``) runs it with the heuristic advisor;
    ``examples/compare_advisors.py`` runs it with each offline advisor. ``kw``: further
    :func:`run_tune` arguments.
    """
    train = demonstrated_train_config(6000, n_auvs=2, episode_s=300.0,
                                      hyperparams={"updates_per_step": 0.25})
    cfg = TuneConfig(iterations=5, ideal_iterations=1, train_steps=6000, patience=3)
    return run_tune("data-collection", "es", advisor, out, config=cfg, train_config=train,
                    initial=UNDER_REGULATED, eval_episodes=4, track_duration_s=200.0, **kw)
