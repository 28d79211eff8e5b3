"""Train TD3 over an auvlab task: config → seeded envs → SB3 TD3 learner(s) → loop → save.

Reads like CleanRL's ``td3_continuous_action.py``: a warm-up of ``learning_starts`` steps, then
the actor plus Gaussian exploration noise. The warm-up (``TrainConfig.warmup``) is CleanRL's
uniform random actions, or (``"scripted"``) the replay buffer is seeded with demonstrations from
a scripted guidance policy (:mod:`auvlab.rl.scripted`: steer to the target from the true state)
plus the same Gaussian noise; every transition into the replay buffer(s); ``updates_per_step``
SB3 TD3 updates per environment step (smoothed target, clipped double-Q, delayed actor,
Polyak: :meth:`stable_baselines3.TD3.train`). The loop is ours rather than SB3's ``learn()``
because SB3 drives one agent per environment, and the paper trains one independent TD3 per AUV
(:mod:`auvlab.rl.agents`). One torch thread (FACTS.md: two threads are slower on 2 cores).

A run folder ``DIR`` holds:

* ``config.toml``: the exact resolved :class:`~auvlab.rl.config.TrainConfig` (hyper-parameters
  spelled out); ``versions.json``: auvlab, python, numpy, torch, SB3, gymnasium;
* ``progress.csv``: one row per finished training episode: ``step``, ``episode``, ``wall_s``,
  ``return`` (team), ``return_auv<i>``, ``length``, the env's episode metrics (``ssn``,
  ``ec``, ``dt``, ...), and per reward term the episode sum over AUVs of the unweighted term
  (``term/<name>``) and of its weighted contribution (``reward/<name>``): the series the LLM
  loop reads (:func:`read_series`);
* ``evaluations.csv``: periodic deterministic evaluations (mean metrics); ``tb/``: TensorBoard;
* ``checkpoints/step_<N>/`` (policy with optimisers, replay buffers with their sampling
  generators, loop state with the exploration generator and torch's RNG state; nothing in
  the loop draws from the global ``np.random``), the newest named by ``checkpoints/latest.json``;
  each is written to a temporary folder and renamed, so a kill leaves the last complete one;
* ``final_model.zip`` (:meth:`~auvlab.rl.agents.Learners.save`) and ``summary.json``;
  ``best_model.zip``: the policy at the periodic evaluation with the best score (SSN for data
  collection, else the team return), SB3's ``EvalCallback`` convention; ``summary.json`` names
  its step and score.

:func:`resume` continues a killed run from its newest checkpoint: the step count, the replay
buffers, the optimisers and the RNG streams; environments restart fresh episodes (the partial
ones are lost), and ``progress.csv`` is cut back to the checkpoint's step. At most one
checkpoint interval of work is lost.
"""

from __future__ import annotations

import csv
import io
import json
import pickle
import platform
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from auvlab.config import dump_toml, load_toml
from auvlab.errors import ConfigError, DataFileError
from auvlab.rl.agents import Learners, load_learners
from auvlab.rl.batch import AgentBatch, BatchStep, make_batch
from auvlab.rl.config import TD3Hyperparams, TrainConfig, resolve, with_overrides
from auvlab.rl.evaluate import METRIC_RENAMES, aggregate, atomic_write_text, run_episodes

__all__ = [
    "Progress",
    "ProgressHook",
    "TrainResult",
    "train",
    "resume",
    "latest_checkpoint",
    "read_series",
    "versions",
]

CHECKPOINTS = "checkpoints"
LATEST = "latest.json"


@dataclass(frozen=True, slots=True)
class Progress:
    """What the progress hook receives (the CLI draws a tqdm bar from it).

    Attributes:
        step: environment steps done; total: the run's budget.
        episodes: training episodes finished; updates: gradient updates per learner.
        last_return: team return of the newest finished episode (None before the first).
        last_ssn: its SSN (data collection; None otherwise or before the first episode).
        samples_per_s: environment steps per second of wall time in this session.
        updates_per_s: gradient updates per learner per second in this session.
        eval_mean: the newest periodic evaluation's mean metrics (None before the first).
    """

    step: int
    total: int
    episodes: int
    updates: int
    last_return: float | None
    last_ssn: float | None
    samples_per_s: float
    updates_per_s: float
    eval_mean: dict[str, float] | None = None


ProgressHook = Callable[[Progress], None]


@dataclass(frozen=True, slots=True)
class TrainResult:
    """The finished run.

    Attributes:
        run_dir: the run folder; final_model: its ``final_model.zip``.
        steps, episodes, updates: totals at the end (updates per learner).
        wall_s: wall time of the whole run, resumed sessions summed [s].
        series: per-episode series from ``progress.csv`` (oldest first).
        summary: the contents of ``summary.json``.
    """

    run_dir: Path
    final_model: Path
    steps: int
    episodes: int
    updates: int
    wall_s: float
    series: dict[str, list[float]] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)


@dataclass(slots=True)
class _LoopState:
    """What a checkpoint stores besides the learners."""

    step: int = 0
    episodes: int = 0
    update_debt: float = 0.0
    wall_s: float = 0.0
    sessions: int = 0
    next_eval: int = 0
    next_checkpoint: int = 0
    rng_state: dict[str, Any] | None = None  # exploration generator
    torch_rng: Any = None  # SB3's target-smoothing noise draws from torch's generator
    last_eval: dict[str, float] | None = None
    pretrained: bool = False  # Learners.pretrain ran (at learning_starts)
    best_score: float | None = None  # best periodic evaluation (best_model.zip)
    best_step: int = 0


def versions() -> dict[str, str]:
    """Versions of auvlab and of what a run's numbers depend on."""
    import gymnasium
    import stable_baselines3

    import auvlab

    return {"auvlab": auvlab.__version__, "python": platform.python_version(),
            "numpy": np.__version__, "torch": th.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "gymnasium": gymnasium.__version__}


# ---------------------------------------------------------------------------- public API
def train(config: TrainConfig, out: str | Path, *, on_progress: ProgressHook | None = None
          ) -> TrainResult:
    """Train from scratch into the run folder ``out``.

    Args:
        config: the run's config (resolved here; the result goes to ``out/config.toml``).
        out: run folder; it must not already hold a run (use :func:`resume`).
        on_progress: called after every finished episode and every 0.5 % of the budget.

    Raises:
        ConfigError: an invalid config or a folder that already holds a run.
    """
    cfg = resolve(config)
    run = Path(out)
    if (run / "config.toml").exists() or latest_checkpoint(run) is not None:
        raise ConfigError("out", f"{run} already holds a run; use resume or another folder")
    run.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run / "config.toml", dump_toml(cfg))
    atomic_write_text(run / "versions.json", json.dumps(versions(), indent=2))
    hp = TD3Hyperparams.model_validate(cfg.hyperparams)
    th.manual_seed(cfg.seed)
    batch = _make_train_batch(cfg)
    learners = Learners.build(batch.observation_space, batch.action_space, batch.n_agents,
                              cfg.learner, hp, cfg.seed)
    st = _LoopState(next_eval=cfg.eval_every, next_checkpoint=cfg.checkpoint_every)
    st.rng_state = np.random.default_rng(np.random.SeedSequence([cfg.seed, 1])
                                         ).bit_generator.state
    return _loop(cfg, hp, run, batch, learners, st, on_progress)


def resume(run_dir: str | Path, *, steps: int | None = None,
           on_progress: ProgressHook | None = None) -> TrainResult:
    """Continue a run from its newest checkpoint (step count, buffers, optimisers, RNGs).

    Args:
        run_dir: the run folder.
        steps: new total budget (default: the recorded one); must exceed the checkpoint's.
        on_progress: as for :func:`train`.

    Raises:
        DataFileError: no config or no checkpoint in ``run_dir``.
        ConfigError: ``steps`` not above the checkpoint's step.
    """
    run = Path(run_dir)
    if not (run / "config.toml").is_file():
        raise DataFileError(str(run / "config.toml"), "not a run folder (no config.toml)")
    cfg = load_toml(TrainConfig, run / "config.toml")
    if steps is not None:
        cfg = with_overrides(cfg, steps=steps)
        atomic_write_text(run / "config.toml", dump_toml(cfg))
    ck = latest_checkpoint(run)
    if ck is None:
        raise DataFileError(str(run / CHECKPOINTS), "no checkpoint to resume from")
    with open(ck / "state.pkl", "rb") as fh:
        st: _LoopState = pickle.load(fh)
    if st.step >= cfg.steps:
        raise ConfigError("steps", f"the checkpoint is at step {st.step}; ask for more steps")
    hp = TD3Hyperparams.model_validate(cfg.hyperparams)
    learners = load_learners(ck / "policy.zip", buffers_dir=ck)
    learners.set_engine(hp.update_engine)
    th.set_rng_state(st.torch_rng)
    _truncate_csv(run / "progress.csv", st.step)
    _truncate_csv(run / "evaluations.csv", st.step)
    batch = _make_train_batch(cfg)
    return _loop(cfg, hp, run, batch, learners, st, on_progress)


def latest_checkpoint(run_dir: str | Path) -> Path | None:
    """The newest complete checkpoint folder of a run, or None."""
    p = Path(run_dir) / CHECKPOINTS / LATEST
    if not p.is_file():
        return None
    ck = p.parent / json.loads(p.read_text())["dir"]
    return ck if (ck / "state.pkl").is_file() else None


def read_series(run_dir: str | Path) -> dict[str, list[float]]:
    """``progress.csv`` as per-column series (numeric columns only, oldest first)."""
    p = Path(run_dir) / "progress.csv"
    if not p.is_file():
        return {}
    with open(p, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, list[float]] = {}
    for k in rows[0] if rows else []:
        try:
            out[k] = [float(r[k]) for r in rows if r[k] != ""]
        except ValueError:
            continue
    return out


# ---------------------------------------------------------------------------- the loop
def _make_train_batch(cfg: TrainConfig) -> AgentBatch:
    return make_batch(cfg.resolved_env_id, cfg.n_envs, cfg.n_auvs, **cfg.env_kwargs())


def _env_seed(cfg: TrainConfig, st: _LoopState) -> int:
    """Environment seed of a session: the run seed, then a fresh stream per resumed session."""
    if st.sessions == 0:
        return cfg.seed
    return int(np.random.SeedSequence([cfg.seed, 2, st.sessions]).generate_state(1)[0])


def _loop(cfg: TrainConfig, hp: TD3Hyperparams, run: Path, batch: AgentBatch,
          learners: Learners, st: _LoopState, on_progress: ProgressHook | None) -> TrainResult:
    th.set_num_threads(1)
    rng = np.random.default_rng()
    rng.bit_generator.state = st.rng_state
    logs = _Logs(run, cfg)
    eval_batch = None
    if cfg.eval_every:
        eval_batch = make_batch(cfg.resolved_env_id, cfg.eval_episodes, cfg.n_auvs,
                                **cfg.env_kwargs())
    E, N = batch.n_envs, batch.n_agents
    acc = _EpisodeSums(E, N)
    guide = _guide(cfg, hp, st, batch)
    obs = batch.reset(seed=_env_seed(cfg, st))
    st.sessions += 1
    t0, step0, upd0 = time.perf_counter(), st.step, learners.n_updates
    report_every = max(1, cfg.steps // 200)
    next_report = st.step + report_every
    last: dict[str, float] = {}

    def progress() -> Progress:
        dt = max(time.perf_counter() - t0, 1e-9)
        return Progress(st.step, cfg.steps, st.episodes, learners.n_updates,
                        last.get("return"), last.get("ssn"), (st.step - step0) / dt,
                        (learners.n_updates - upd0) / dt, st.last_eval)

    try:
        while st.step < cfg.steps:
            action = _explore(hp, st, obs, learners, guide, rng, batch.action_space.shape[0])
            s = batch.step(action)
            # a terminated/truncated step's s.obs is its true final observation (NEXT_STEP)
            learners.add(obs, s.obs, action, s.reward, s.terminated, s.valid)
            n_valid = int(s.valid.sum())
            st.step += n_valid
            # ALGO LOGIC: updates_per_step TD3 updates per environment step, per learner
            _pretrain(hp, st, learners, logs)
            if st.step >= hp.learning_starts:
                st.update_debt += hp.updates_per_step * n_valid
                n_upd = int(st.update_debt)
                st.update_debt -= n_upd
                losses = learners.train(n_upd, hp.batch_size)
                if losses and learners.n_updates % 1000 < n_upd:
                    logs.scalars(losses, st.step)
            for ep in acc.add(s):
                st.episodes += 1
                ep = {"step": st.step, "episode": st.episodes,
                      "wall_s": st.wall_s + time.perf_counter() - t0, **ep}
                logs.episode(ep)
                last = ep
                if on_progress is not None:
                    on_progress(progress())
            obs = s.obs
            if eval_batch is not None and st.step >= st.next_eval:
                st.next_eval += cfg.eval_every * (1 + (st.step - st.next_eval) // cfg.eval_every)
                _evaluate(cfg, run, learners, eval_batch, st, logs)
            if cfg.checkpoint_every and st.step >= st.next_checkpoint:
                st.next_checkpoint += cfg.checkpoint_every * (
                    1 + (st.step - st.next_checkpoint) // cfg.checkpoint_every)
                _checkpoint(run, cfg, learners, st, rng, t0)
            if on_progress is not None and st.step >= next_report:
                next_report = st.step + report_every
                on_progress(progress())
    finally:
        logs.close()
        batch.close()
        if eval_batch is not None:
            eval_batch.close()
    st.wall_s += time.perf_counter() - t0
    final = run / "final_model.zip"
    tmp = run / ".final_model.zip.tmp"
    learners.save(tmp)
    tmp.replace(final)
    dt = max(time.perf_counter() - t0, 1e-9)
    summary = {"steps": st.step, "episodes": st.episodes, "updates": learners.n_updates,
               "wall_s": st.wall_s, "samples_per_s": (st.step - step0) / dt,
               "updates_per_s": (learners.n_updates - upd0) / dt,
               "learners": len(learners.models), "last_eval": st.last_eval,
               "best_eval_score": st.best_score, "best_eval_step": st.best_step}
    atomic_write_text(run / "summary.json", json.dumps(summary, indent=2))
    if on_progress is not None:
        on_progress(progress())
    return TrainResult(run, final, st.step, st.episodes, learners.n_updates, st.wall_s,
                       read_series(run), summary)


def _guide(cfg: TrainConfig, hp: TD3Hyperparams, st: _LoopState, batch: AgentBatch) -> Any:
    """The scripted guidance policy of a scripted warm-up still to run, else None."""
    if cfg.warmup != "scripted" or st.step >= hp.learning_starts:
        return None
    from auvlab.rl.scripted import ScriptedGuidance, batch_core

    core = batch_core(batch)
    if core is None:
        raise ConfigError("warmup", "'scripted' needs an auvlab environment (true state)")
    return ScriptedGuidance(core)


def _pretrain(hp: TD3Hyperparams, st: _LoopState, learners: Learners, logs: _Logs) -> None:
    """Once, at ``learning_starts``: :meth:`Learners.pretrain` (if the profile asks for it)."""
    if st.step < hp.learning_starts or st.pretrained:
        return
    st.pretrained = True
    if hp.bc_steps or hp.critic_pretrain_steps:
        logs.scalars(learners.pretrain(hp.bc_steps, hp.critic_pretrain_steps, hp.batch_size),
                     st.step)


def _explore(hp: TD3Hyperparams, st: _LoopState, obs: np.ndarray, learners: Learners,
             guide: Any, rng: np.random.Generator, a_dim: int) -> np.ndarray:
    """The step's actions (E, N, A) in [-1, 1]."""
    E, N = obs.shape[:2]
    # ALGO LOGIC: warm-up (uniform, or scripted guidance plus noise), then the actor plus
    # Gaussian exploration noise
    if st.step < hp.learning_starts and guide is not None:
        action = guide.act(obs) + rng.normal(0.0, hp.action_noise_sigma, (E, N, a_dim))
    elif st.step < hp.learning_starts:
        action = rng.uniform(-1.0, 1.0, (E, N, a_dim))
    else:
        action = learners.act(obs) + rng.normal(0.0, hp.action_noise_sigma, (E, N, a_dim))
    return np.clip(action, -1.0, 1.0).astype(np.float32)


def _evaluate(cfg: TrainConfig, run: Path, learners: Learners, eval_batch: AgentBatch,
              st: _LoopState, logs: _Logs) -> None:
    """Periodic evaluation; keep ``best_model.zip`` (SSN for data collection, else return)."""
    rows, _ = run_episodes(learners, eval_batch, _eval_seed(cfg))
    st.last_eval = aggregate(rows)[0]
    logs.evaluation(st.step, st.last_eval)
    score = st.last_eval.get("ssn", st.last_eval["return"])
    if st.best_score is None or score > st.best_score:
        st.best_score, st.best_step = float(score), st.step
        learners.save(run / ".best_model.zip.tmp")
        (run / ".best_model.zip.tmp").replace(run / "best_model.zip")


def _eval_seed(cfg: TrainConfig) -> int:
    """Periodic evaluations replay the same episodes (comparable across training)."""
    return int(np.random.SeedSequence([cfg.seed, 3]).generate_state(1)[0] % (2**31))


class _EpisodeSums:
    """Per-environment running sums of reward, length and reward terms."""

    def __init__(self, n_envs: int, n_agents: int) -> None:
        self.ret = np.zeros((n_envs, n_agents))
        self.length = np.zeros(n_envs, dtype=np.int64)
        self.terms: dict[str, np.ndarray] = {}
        self.weighted: dict[str, np.ndarray] = {}

    def add(self, s: BatchStep) -> list[dict[str, float]]:
        """Add a step; return one row per episode that ended in it (and zero its sums)."""
        v = s.valid
        self.ret[v] += s.reward[v]
        self.length += v
        for src, dst in ((s.reward_terms, self.terms), (s.reward_weighted, self.weighted)):
            for k, x in src.items():
                dst.setdefault(k, np.zeros_like(self.ret))[v] += x[v]
        out = []
        for e in np.flatnonzero(s.terminated | s.truncated):
            row: dict[str, float] = {"return": float(self.ret[e].sum())}
            row.update({f"return_auv{i}": float(x) for i, x in enumerate(self.ret[e])})
            row["length"] = float(self.length[e])
            row["terminated"] = float(s.terminated[e])
            row.update({METRIC_RENAMES.get(k, k): x for k, x in s.episode.get(int(e), {}).items()})
            row.update({f"term/{k}": float(x[e].sum()) for k, x in self.terms.items()})
            row.update({f"reward/{k}": float(x[e].sum()) for k, x in self.weighted.items()})
            out.append(row)
            self.ret[e] = 0.0
            self.length[e] = 0
            for d in (self.terms, self.weighted):
                for x in d.values():
                    x[e] = 0.0
        return out


def _checkpoint(run: Path, cfg: TrainConfig, learners: Learners, st: _LoopState,
                rng: np.random.Generator, t0: float) -> Path:
    """Write ``checkpoints/step_<N>`` atomically, point ``latest.json`` at it, prune old ones."""
    root = run / CHECKPOINTS
    root.mkdir(parents=True, exist_ok=True)
    name = f"step_{st.step:012d}"
    tmp = root / f".tmp_{name}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    learners.save(tmp / "policy.zip", buffers_dir=tmp)
    snap = _LoopState(**{k: getattr(st, k) for k in _LoopState.__slots__})
    snap.wall_s = st.wall_s + time.perf_counter() - t0
    snap.rng_state = rng.bit_generator.state
    snap.torch_rng = th.get_rng_state()
    with open(tmp / "state.pkl", "wb") as fh:
        pickle.dump(snap, fh)
    final = root / name
    if final.exists():
        shutil.rmtree(final)
    tmp.rename(final)
    atomic_write_text(root / LATEST, json.dumps({"dir": name, "step": st.step}))
    kept = sorted(p for p in root.iterdir() if p.is_dir() and p.name.startswith("step_"))
    for old in kept[:-cfg.keep_checkpoints]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def _truncate_csv(path: Path, step: int) -> None:
    """Drop rows logged after ``step`` (they belong to the lost interval)."""
    if not path.is_file():
        return
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return
    head, body = rows[0], rows[1:]
    i = head.index("step")
    keep = [r for r in body if r and int(float(r[i])) <= step]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(head)
    w.writerows(keep)
    atomic_write_text(path, buf.getvalue())


class _Logs:
    """progress.csv, evaluations.csv and TensorBoard."""

    def __init__(self, run: Path, cfg: TrainConfig) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.run = run
        self.tb = SummaryWriter(str(run / "tb"))
        self._files: dict[str, tuple[Any, csv.DictWriter[str]]] = {}
        if not (run / "tb" / ".hparams").exists():
            self.tb.add_text("config", "```toml\n" + dump_toml(cfg) + "\n```", 0)
            (run / "tb" / ".hparams").touch()

    def _row(self, name: str, row: dict[str, Any]) -> None:
        if name not in self._files:
            path = self.run / name
            fields = list(row)
            if path.is_file() and path.stat().st_size:
                with open(path, newline="") as fh:
                    fields = next(csv.reader(fh))
                fh = open(path, "a", newline="")  # noqa: SIM115 - kept open for the run
            else:
                fh = open(path, "w", newline="")  # noqa: SIM115
            w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore", restval="")
            if fh.tell() == 0:
                w.writeheader()
            self._files[name] = (fh, w)
        fh, w = self._files[name]
        w.writerow(row)
        fh.flush()

    def episode(self, row: dict[str, float]) -> None:
        self._row("progress.csv", row)
        for k, v in row.items():
            if k not in ("step", "episode", "wall_s"):
                self.tb.add_scalar(f"episode/{k}", v, int(row["step"]))

    def evaluation(self, step: int, mean: dict[str, float]) -> None:
        self._row("evaluations.csv", {"step": step, **mean})
        for k, v in mean.items():
            self.tb.add_scalar(f"eval/{k}", v, step)

    def scalars(self, values: dict[str, float], step: int) -> None:
        for k, v in values.items():
            self.tb.add_scalar(k, v, step)

    def close(self) -> None:
        for fh, _ in self._files.values():
            fh.close()
        self.tb.close()
