"""TD3 learners for N agents: one per AUV (independent, the paper) or one shared.

Each learner is a plain Stable-Baselines3 :class:`~stable_baselines3.TD3` (actor, twin critics,
targets, optimisers and its ``train()`` update: smoothed target, clipped double-Q, delayed actor,
Polyak). SB3's ``learn()`` assumes one agent per environment, so the trainer
(:mod:`auvlab.rl.train`) runs the collection loop itself, as CleanRL does, and calls each
learner's ``train(gradient_steps, batch_size)``, the documented SB3 entry point of an update.

* ``independent``: learner i acts for and learns from AUV i only, with its own buffer (the
  paper: "one independent agent per AUV").
* ``shared``: one learner acts for every AUV and stores every AUV's transition in one buffer
  (parameter sharing; the same update count per environment step as one independent learner).

Updates run SB3's ``TD3.train`` learner by learner (``update_engine = "sb3"``) or, by default,
all learners at once with their networks stacked (:class:`~auvlab.rl.stacked.StackedTD3`, the
same update to float32 rounding); the stacked engine writes everything back into the SB3
models before they are saved or pre-trained, so archives, checkpoints and acting are the same
either way. Between those points it holds the newer state: code that changes an SB3 model's
weights directly must call :meth:`Learners.sync` first and ``set_engine`` (or ``pretrain``)
after, or the engine overwrites the change.

A policy is saved as one ``.zip`` archive holding ``policy.json`` (layout, agent count) and one
SB3 model archive per learner (``learner_<i>.zip``; ``TD3.load`` opens each).
"""

from __future__ import annotations

import io
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3 import TD3
from stable_baselines3.common.logger import Logger

from auvlab.errors import DataFileError
from auvlab.rl.buffers import SeededReplayBuffer
from auvlab.rl.config import TD3Hyperparams
from auvlab.rl.stacked import StackedTD3

__all__ = ["Learners", "TD3BC", "load_learners", "save_actors", "POLICY_FORMAT", "FUSED_ADAM"]

POLICY_FORMAT = "auvlab.TD3Policy/1"
"""Value of ``policy.json["format"]`` inside every saved policy archive."""

Layout = Literal["independent", "shared"]
Engine = Literal["stacked", "sb3"]


class _SpacesEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Carries one agent's spaces into SB3's constructor; never stepped."""

    def __init__(self, observation_space: spaces.Box, action_space: spaces.Box) -> None:
        self.observation_space = observation_space
        self.action_space = spaces.Box(-1.0, 1.0, action_space.shape, np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        raise NotImplementedError("auvlab.rl drives the environments itself")

    def step(self, action: Any) -> Any:
        raise NotImplementedError("auvlab.rl drives the environments itself")


def _critic_loss(m: TD3, d: Any) -> th.Tensor:
    """TD3's critic loss on a replay sample ``d``: target policy smoothing (clipped Gaussian
    noise on the target actor's action) and the clipped double-Q target, as SB3's
    ``TD3.train``; the sum of both critics' mean squared errors."""
    import torch.nn.functional as F

    with th.no_grad():
        noise = d.actions.clone().normal_(0, m.target_policy_noise)
        noise = noise.clamp(-m.target_noise_clip, m.target_noise_clip)
        a2 = (m.actor_target(d.next_observations) + noise).clamp(-1, 1)
        q2, _ = th.min(th.cat(m.critic_target(d.next_observations, a2), dim=1), dim=1,
                       keepdim=True)
        y = d.rewards + (1 - d.dones) * m.gamma * q2
    loss = sum(F.mse_loss(q, y) for q in m.critic(d.observations, d.actions))
    assert isinstance(loss, th.Tensor)
    return loss


class TD3BC(TD3):
    """SB3 TD3 with the TD3+BC actor loss of Fujimoto & Gu (2021) when ``bc_alpha > 0``.

    Actor loss ``−λ · Q1(s, π(s)) + ‖π(s) − a‖²`` with ``λ = bc_alpha / mean|Q1|`` over the
    minibatch (their normalisation; they use α = 2.5), ``a`` the stored action. It keeps the
    actor near the replay data, which the scripted warm-up (:mod:`auvlab.rl.scripted`) fills
    with demonstrations: plain TD3 on such narrow data follows the critics' extrapolation
    errors and, measured here, loses a cloned policy within ten updates. With
    ``bc_alpha == 0`` this is SB3's ``TD3.train`` unchanged. The critic update, target
    smoothing, delay and Polyak averaging are SB3's (same order as ``TD3.train``).
    """

    bc_alpha: float = 0.0

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        if not self.bc_alpha:
            super().train(gradient_steps, batch_size)
            return
        import torch.nn.functional as F
        from stable_baselines3.common.utils import polyak_update

        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            d = self.replay_buffer.sample(batch_size)  # type: ignore[union-attr]
            critic_loss = _critic_loss(self, d)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            if self._n_updates % self.policy_delay == 0:
                pi = self.actor(d.observations)
                q = self.critic.q1_forward(d.observations, pi)
                lam = self.bc_alpha / q.abs().mean().detach().clamp_min(1e-6)
                actor_loss = -lam * q.mean() + F.mse_loss(pi, d.actions)
                actor_losses.append(actor_loss.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target,
                              1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target,
                              1.0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", float(np.mean(actor_losses)))
        self.logger.record("train/critic_loss", float(np.mean(critic_losses)))


# torch's fused Adam (one kernel over all of a network's parameters) instead of its default on
# CPU, the per-tensor loop: the same update up to float32 rounding (~1e-7 after 100 steps) and
# ~1.3x more TD3 updates per second on this 2-core machine, where SB3's update is bound by
# per-op overhead, not arithmetic (`auvlab bench train`: td3_updates/sb3 vs td3_updates/sb3_adam).
FUSED_ADAM: dict[str, Any] = {"fused": True}


def _td3(obs_space: spaces.Box, act_space: spaces.Box, hp: TD3Hyperparams, seed: int,
         optimizer_kwargs: dict[str, Any] | None = None) -> TD3:
    opt = FUSED_ADAM if optimizer_kwargs is None else optimizer_kwargs
    model = TD3BC(
        "MlpPolicy",
        _SpacesEnv(obs_space, act_space),
        learning_rate=hp.learning_rate,
        buffer_size=hp.buffer_size,
        learning_starts=hp.learning_starts,
        batch_size=hp.batch_size,
        tau=hp.tau,
        gamma=hp.gamma,
        policy_delay=hp.policy_delay,
        target_policy_noise=hp.target_policy_noise,
        target_noise_clip=hp.target_noise_clip,
        replay_buffer_class=SeededReplayBuffer,
        replay_buffer_kwargs={"seed": seed},
        policy_kwargs={"net_arch": {"pi": list(hp.net_arch), "qf": list(hp.critic_arch)},
                       "optimizer_kwargs": dict(opt)},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    model.bc_alpha = float(hp.bc_alpha)
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


class Learners:
    """The TD3 learner(s) of a run.

    Args:
        models: one SB3 TD3 per agent (independent) or a single one (shared).
        layout: ``"independent"`` or ``"shared"``.
        n_agents: N.
    """

    def __init__(self, models: list[TD3], layout: Layout, n_agents: int) -> None:
        if layout == "independent" and len(models) != n_agents:
            raise ValueError(f"independent layout needs {n_agents} models, got {len(models)}")
        if layout == "shared" and len(models) != 1:
            raise ValueError("shared layout needs exactly one model")
        self.models = models
        self.layout: Layout = layout
        self.n_agents = n_agents
        self.engine: Engine = "sb3"
        self._stacked: StackedTD3 | None = None

    @classmethod
    def build(cls, obs_space: spaces.Box, act_space: spaces.Box, n_agents: int, layout: Layout,
              hp: TD3Hyperparams, seed: int,
              optimizer_kwargs: dict[str, Any] | None = None) -> Learners:
        """Fresh learners; learner i is seeded ``seed + i`` (networks and replay sampling).

        ``optimizer_kwargs`` go to each network's ``torch.optim.Adam`` (default
        :data:`FUSED_ADAM`; ``{}`` is SB3's default, the benchmark's baseline)."""
        n = n_agents if layout == "independent" else 1
        learners = cls([_td3(obs_space, act_space, hp, seed + i, optimizer_kwargs)
                        for i in range(n)], layout, n_agents)
        learners.set_engine(hp.update_engine)
        return learners

    def set_engine(self, engine: Engine) -> None:
        """Run later updates with ``engine`` (``"stacked"`` or ``"sb3"``)."""
        if engine not in ("stacked", "sb3"):
            raise ValueError(f"update engine must be 'stacked' or 'sb3', got {engine!r}")
        if engine != self.engine:
            self.sync()
            self._stacked = None
        self.engine = engine

    def sync(self) -> None:
        """Write the stacked engine's weights, targets, Adam states and update count into the
        SB3 models (a no-op with the ``sb3`` engine)."""
        if self._stacked is not None:
            self._stacked.sync()

    # ------------------------------------------------------------------ acting
    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Deterministic actions (E, N, A) in [-1, 1] for observations (E, N, D)."""
        E, N, _ = obs.shape
        with th.no_grad():
            if self.layout == "shared":
                x = th.as_tensor(obs.reshape(E * N, -1))
                return self.models[0].actor(x).numpy().reshape(E, N, -1)
            return np.stack([m.actor(th.as_tensor(obs[:, i])).numpy()
                             for i, m in enumerate(self.models)], axis=1)

    # ------------------------------------------------------------------ learning
    @property
    def buffers(self) -> list[SeededReplayBuffer]:
        """Each learner's replay buffer."""
        return [m.replay_buffer for m in self.models]  # type: ignore[misc]

    def add(self, obs: NDArray[np.float32], next_obs: NDArray[np.float32],
            action: NDArray[np.float32], reward: NDArray[np.float64],
            terminated: NDArray[np.bool_], valid: NDArray[np.bool_]) -> None:
        """Store the valid rows of one batch step: obs/next_obs (E, N, D), action (E, N, A),
        reward (E, N), terminated and valid (E,)."""
        rows = np.flatnonzero(valid)
        if rows.size == 0:
            return
        o, o2, a, r = obs[rows], next_obs[rows], action[rows], reward[rows]
        d = np.broadcast_to(terminated[rows, None], r.shape)
        if self.layout == "shared":
            k = rows.size * self.n_agents
            self.buffers[0].add_batch(o.reshape(k, -1), o2.reshape(k, -1), a.reshape(k, -1),
                                      r.reshape(k), d.reshape(k))
            return
        for i, buf in enumerate(self.buffers):
            buf.add_batch(o[:, i], o2[:, i], a[:, i], r[:, i], d[:, i])

    def train(self, gradient_steps: int, batch_size: int) -> dict[str, float]:
        """``gradient_steps`` TD3 updates of every learner; mean losses by name."""
        out: dict[str, float] = {}
        if gradient_steps <= 0:
            return out
        if self.engine == "stacked":
            if self._stacked is None:
                self._stacked = StackedTD3(self.models)
            for name, per in self._stacked.train(gradient_steps, batch_size).items():
                out.update({f"learner_{i}/{name}": v for i, v in enumerate(per)})
            return out
        for i, m in enumerate(self.models):
            m.train(gradient_steps=gradient_steps, batch_size=batch_size)
            vals = m.logger.name_to_value
            for k in ("train/critic_loss", "train/actor_loss"):
                if k in vals:
                    out[f"learner_{i}/{k.split('/')[1]}"] = float(vals[k])
            m.logger.dump(0)
        return out

    def pretrain(self, bc_steps: int, critic_steps: int, batch_size: int) -> dict[str, float]:
        """Pre-train on the warm-up buffer(s) before the first TD3 update.

        First ``bc_steps`` behaviour-cloning steps of each actor (mean squared error to the
        stored actions, the actor's own Adam), its target copied from it; then
        ``critic_steps`` TD3 critic updates (smoothed target, clipped double-Q, Polyak) with
        the actor held fixed: policy evaluation of the cloned actor, so the first actor
        updates follow a critic that has seen the demonstrations instead of a random one.
        Meant for a scripted warm-up (:mod:`auvlab.rl.scripted`); it draws batches from the
        buffers' own generators and noise from torch's (both checkpointed).

        Returns:
            Final losses by name (``learner_<i>/bc_loss``, ``learner_<i>/critic_pre_loss``).
        """
        import torch.nn.functional as F
        from stable_baselines3.common.utils import polyak_update

        self.sync()
        self._stacked = None  # rebuilt from the pre-trained models at the next update
        out: dict[str, float] = {}
        for i, m in enumerate(self.models):
            m.policy.set_training_mode(True)
            buf = m.replay_buffer
            assert buf is not None
            for _ in range(bc_steps):
                d = buf.sample(batch_size)
                loss = F.mse_loss(m.actor(d.observations), d.actions)
                m.actor.optimizer.zero_grad()
                loss.backward()
                m.actor.optimizer.step()
                out[f"learner_{i}/bc_loss"] = float(loss.detach())
            if bc_steps:
                m.actor_target.load_state_dict(m.actor.state_dict())
            for _ in range(critic_steps):
                loss = _critic_loss(m, buf.sample(batch_size))
                m.critic.optimizer.zero_grad()
                loss.backward()
                m.critic.optimizer.step()
                polyak_update(m.critic.parameters(), m.critic_target.parameters(), m.tau)
                polyak_update(m.critic_batch_norm_stats, m.critic_batch_norm_stats_target, 1.0)
                out[f"learner_{i}/critic_pre_loss"] = float(loss.detach())
            m.policy.set_training_mode(False)
        return out

    @property
    def n_updates(self) -> int:
        """Gradient updates done by learner 0 (all learners do the same number)."""
        return int(self.models[0]._n_updates)

    # ------------------------------------------------------------------ saving
    def save(self, path: str | Path, buffers_dir: str | Path | None = None) -> Path:
        """Write the policy archive to ``path`` (and, if given, each buffer to ``buffers_dir``)."""
        self.sync()
        p = Path(path)
        with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            meta = {"format": POLICY_FORMAT, "layout": self.layout, "n_agents": self.n_agents,
                    "n_learners": len(self.models)}
            zf.writestr("policy.json", json.dumps(meta, indent=2))
            for i, m in enumerate(self.models):
                bio = io.BytesIO()
                m.save(bio)
                zf.writestr(f"learner_{i}.zip", bio.getvalue())
        if buffers_dir is not None:
            for i, m in enumerate(self.models):
                m.save_replay_buffer(Path(buffers_dir) / f"buffer_{i}.pkl")
        return p


def save_actors(learners: Learners, path: str | Path) -> Path:
    """Write an evaluation-only archive: each learner's actor weights, nothing else.

    The same outer format as :meth:`Learners.save` (``policy.json`` with ``"actor_only":
    true``, the observation and action sizes and the actor's layers) with ``actor_<i>.pt``
    (a torch ``state_dict``) instead of the full SB3 archive, whose critics, target networks
    and optimiser states are about 6× the actor and which evaluation never reads (shipped
    policies: ~0.14 MB per learner instead of 0.65). :func:`load_learners` reads it back with
    untrained critics, so it can act and be evaluated but not be trained further.
    """
    learners.sync()
    p = Path(path)
    m0 = learners.models[0]
    obs_dim = int(m0.observation_space.shape[0])  # type: ignore[index]
    act_dim = int(m0.action_space.shape[0])  # type: ignore[index]
    meta = {"format": POLICY_FORMAT, "layout": learners.layout, "n_agents": learners.n_agents,
            "n_learners": len(learners.models), "actor_only": True, "obs_dim": obs_dim,
            "act_dim": act_dim, "net_arch": list(m0.policy.net_args["net_arch"])}
    with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("policy.json", json.dumps(meta, indent=2))
        for i, m in enumerate(learners.models):
            bio = io.BytesIO()
            th.save(m.actor.state_dict(), bio)
            zf.writestr(f"actor_{i}.pt", bio.getvalue())
    return p


def _load_actor_only(p: Path, meta: dict[str, Any], blobs: list[bytes]) -> Learners:
    obs = spaces.Box(-1.0, 1.0, (int(meta["obs_dim"]),), np.float32)
    act = spaces.Box(-1.0, 1.0, (int(meta["act_dim"]),), np.float32)
    arch = [int(w) for w in meta["net_arch"]]
    hp = TD3Hyperparams(buffer_size=1, net_arch=arch, critic_arch=[1])
    models = []
    for blob in blobs:
        m = _td3(obs, act, hp, 0)
        try:
            state = th.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
            m.actor.load_state_dict(state)
            m.actor_target.load_state_dict(state)
        except (RuntimeError, KeyError, ValueError, pickle.UnpicklingError) as exc:
            raise DataFileError(str(p), f"bad actor weights ({exc})") from None
        models.append(m)
    return Learners(models, meta["layout"], int(meta["n_agents"]))


def load_learners(path: str | Path, buffers_dir: str | Path | None = None) -> Learners:
    """Load a policy archive written by :meth:`Learners.save` (and its buffers, if given).

    Raises:
        DataFileError: the file is missing or is not an auvlab policy archive.
    """
    p = Path(path)
    try:
        with zipfile.ZipFile(p) as zf:
            meta = json.loads(zf.read("policy.json"))
            if meta.get("format") != POLICY_FORMAT:
                raise DataFileError(str(p), f"not a {POLICY_FORMAT} archive: {meta.get('format')}")
            kind = "actor_{}.pt" if meta.get("actor_only") else "learner_{}.zip"
            blobs = [zf.read(kind.format(i)) for i in range(int(meta["n_learners"]))]
    except FileNotFoundError:
        raise DataFileError(str(p), "policy file not found") from None
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
        raise DataFileError(str(p), f"not an auvlab policy archive ({exc})") from None
    if meta.get("actor_only"):
        if buffers_dir is not None:
            raise DataFileError(str(p), "an actor-only archive cannot resume training")
        return _load_actor_only(p, meta, blobs)
    models = []
    for i, blob in enumerate(blobs):
        m = TD3BC.load(io.BytesIO(blob), device="cpu")  # bc_alpha is saved with the model
        m.set_logger(Logger(folder=None, output_formats=[]))
        if buffers_dir is not None:
            m.load_replay_buffer(Path(buffers_dir) / f"buffer_{i}.pkl")
        models.append(m)
    return Learners(models, meta["layout"], int(meta["n_agents"]))
