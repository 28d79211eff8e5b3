"""What a training run is made of: :class:`TrainConfig` (loaded from TOML) and TD3 profiles.

A run is a pure function of its :class:`TrainConfig`: task, controller, sea, AUV count, budget,
seed, learner layout, logging cadence, the environment options that the LLM loop edits (reward
weights λ, controller gains ζ) and a TD3 hyper-parameter *profile*. Profiles live in the
zoo-style ``auvlab/data/hyperparams/td3.yml``, keyed by environment id and then by profile name
(``paper``: the authors' values, FACTS.md; ``fast``: sized for a 2-core CPU). Overrides in
``[hyperparams]`` of the TOML file are applied on top, and the run folder records the fully
resolved result (:func:`resolve`), so ``config.toml`` of a run reproduces it exactly.

Example ``run.toml``::

    task = "data-collection"
    controller = "s-surface"
    sea = "es"
    steps = 200_000
    seed = 1
    profile = "fast"

    [weights]            # λ overrides (auvlab.tasks.data_collection.RewardWeights)
    energy = 0.2

    [controller_gains]   # ζ overrides (the controller's config model)
    zeta1_yaw = 2.0
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator

from auvlab.config import StrictModel, load_toml, validate
from auvlab.errors import ConfigError

__all__ = [
    "TASK_ENV_IDS",
    "TD3Hyperparams",
    "TrainConfig",
    "load_train_config",
    "with_overrides",
    "hyperparam_profiles",
    "resolve",
]

#: task name (CLI spelling) -> registered Gymnasium id.
TASK_ENV_IDS: dict[str, str] = {
    "data-collection": "auvlab/DataCollection-v0",
    "target-tracking": "auvlab/TargetTracking-v0",
}


class TD3Hyperparams(StrictModel):
    """TD3 hyper-parameters (Fujimoto et al. 2018; SB3 ``TD3`` names where SB3 has one).

    Counts are per learner: with independent learners every AUV's TD3 gets ``updates_per_step``
    gradient updates per environment step; with a shared learner the single TD3 gets the same
    number (and sees every AUV's transition).
    """

    learning_rate: float = Field(1e-3, gt=0.0, le=1.0, description="Adam step, actor and critics")
    gamma: float = Field(0.97, gt=0.0, le=1.0, description="discount per RL step (1 s)")
    tau: float = Field(0.001, gt=0.0, le=1.0, description="Polyak factor of the target nets")
    batch_size: int = Field(64, ge=1, description="minibatch size [transitions]")
    buffer_size: int = Field(20_000, ge=1, description="replay capacity per learner [transitions]")
    learning_starts: int = Field(
        1280, ge=0, description="warm-up actions (TrainConfig.warmup) and no updates for this "
        "many env steps"
    )
    policy_delay: int = Field(2, ge=1, description="critic updates per actor/target update")
    target_policy_noise: float = Field(0.1, ge=0.0, description="σ of target smoothing noise")
    target_noise_clip: float = Field(0.5, ge=0.0, description="clip of target smoothing noise")
    action_noise_sigma: float = Field(
        0.1, ge=0.0, le=2.0, description="σ of Gaussian exploration noise on the [-1, 1] action"
    )
    bc_steps: int = Field(
        0, ge=0, description="actor behaviour-cloning steps on the warm-up buffer at "
        "learning_starts (for a scripted warm-up; 0: none)"
    )
    critic_pretrain_steps: int = Field(
        0, ge=0, description="critic-only TD3 updates after the cloning (0: none)"
    )
    bc_alpha: float = Field(
        0.0, ge=0.0, description="TD3+BC actor regulariser α (Fujimoto & Gu 2021: 2.5); "
        "0: plain TD3"
    )
    updates_per_step: float = Field(
        1.0, gt=0.0, le=64.0, description="gradient updates per environment step, per learner"
    )
    update_engine: Literal["stacked", "sb3"] = Field(
        "stacked", description="TD3 update: 'stacked' (auvlab.rl.stacked, every learner's "
        "networks in one batched op per layer) or 'sb3' (SB3's TD3.train, learner by learner); "
        "the same update to float32 rounding"
    )
    net_arch: list[int] = Field(
        default_factory=lambda: [128, 128, 128], min_length=1, description="actor hidden layers"
    )
    critic_arch: list[int] = Field(
        default_factory=lambda: [128, 128], min_length=1, description="each critic's layers"
    )

    @field_validator("net_arch", "critic_arch")
    @classmethod
    def _positive_widths(cls, v: list[int]) -> list[int]:
        if any(w < 1 for w in v):
            raise ValueError("every layer width must be >= 1")
        return v


class TrainConfig(StrictModel):
    """One training run (``auvlab train``; every field is also a TOML key).

    ``steps`` counts environment steps (one RL step of every AUV of one environment), summed
    over the ``n_envs`` parallel environments, as CleanRL's ``total_timesteps``.
    """

    task: Literal["data-collection", "target-tracking"] = Field(
        "data-collection", description="which task"
    )
    controller: str = Field("s-surface", description="low-level controller (registry name)")
    sea: Literal["calm", "es", "ves"] = Field("es", description="sea preset")
    n_auvs: int = Field(2, ge=1, le=16, description="number of AUVs")
    steps: int = Field(200_000, gt=0, description="environment steps, summed over envs")
    seed: int = Field(0, ge=0, description="run seed (envs, networks, noise, replay sampling)")
    learner: Literal["independent", "shared"] = Field(
        "independent", description="one TD3 per AUV (paper) or one shared over all AUVs"
    )
    n_envs: int = Field(1, ge=1, le=1024, description="parallel environments (batched)")
    profile: str = Field("paper", description="hyper-parameter profile in hyperparams/td3.yml")
    hyperparams: dict[str, Any] = Field(
        default_factory=dict, description="TD3Hyperparams overrides on top of the profile"
    )
    warmup: Literal["random", "scripted"] = Field(
        "random", description="warm-up actions during learning_starts: uniform random, or a "
        "scripted guidance policy plus exploration noise (auvlab.rl.scripted; auvlab envs only)"
    )
    eval_every: int = Field(0, ge=0, description="evaluate every N steps (0: never)")
    eval_episodes: int = Field(2, ge=1, description="episodes per periodic evaluation")
    checkpoint_every: int = Field(0, ge=0, description="checkpoint every N steps (0: never)")
    keep_checkpoints: int = Field(2, ge=1, description="newest checkpoints kept on disk")
    weights: dict[str, float] = Field(default_factory=dict, description="reward weights λ")
    controller_gains: dict[str, Any] = Field(
        default_factory=dict, description="controller config overrides ζ"
    )
    episode_s: float | None = Field(None, gt=0.0, description="episode length [s] (None: task)")
    usbl: bool = Field(False, description="observe USBL-estimated positions")
    env: dict[str, Any] = Field(
        default_factory=dict, description="further environment options (EnvOptions keys)"
    )
    env_id: str | None = Field(
        None, description="Gymnasium id to train on instead of the task's (single-agent only)"
    )

    @property
    def resolved_env_id(self) -> str:
        """The Gymnasium id trained on."""
        return self.env_id or TASK_ENV_IDS[self.task]

    @property
    def is_auvlab(self) -> bool:
        """True when the environment is one of auvlab's (takes the task options)."""
        return self.resolved_env_id.startswith("auvlab/")

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword options for ``gymnasium.make`` / the VectorEnv / the PettingZoo env."""
        if not self.is_auvlab:
            return dict(self.env)
        kw: dict[str, Any] = {
            "sea": self.sea,
            "controller": self.controller,
            "n_auvs": self.n_auvs,
            "usbl": self.usbl,
            "weights": dict(self.weights),
            "controller_gains": dict(self.controller_gains),
        }
        if self.episode_s is not None:
            kw["episode_s"] = self.episode_s
        for k, v in self.env.items():
            if k in kw:
                raise ConfigError(f"env.{k}", f"set {k!r} at the top level, not under [env]")
            kw[k] = v
        return kw

    def td3(self) -> TD3Hyperparams:
        """The profile with the overrides applied (validated)."""
        base = hyperparam_profiles(self.resolved_env_id).get(self.profile)
        if base is None:
            known = sorted(hyperparam_profiles(self.resolved_env_id))
            raise ConfigError(
                "profile", f"unknown profile {self.profile!r} for {self.resolved_env_id}; "
                f"known: {known}"
            )
        return validate(TD3Hyperparams, {**base, **self.hyperparams}, prefix="hyperparams")


def resolve(config: TrainConfig) -> TrainConfig:
    """The config with ``hyperparams`` fully spelled out (what ``config.toml`` records).

    Raises:
        ConfigError: an unknown profile, a bad hyper-parameter, a non-auvlab ``env_id`` with
            more than one AUV, or an invalid controller name; the message names the field.
    """
    from auvlab.control.registry import CONTROLLERS

    if config.is_auvlab and config.controller not in CONTROLLERS:
        raise ConfigError(
            "controller", f"unknown controller {config.controller!r}; "
            f"registered: {', '.join(CONTROLLERS)}"
        )
    if not config.is_auvlab and config.warmup == "scripted":
        raise ConfigError("warmup", "'scripted' needs an auvlab environment (true state)")
    if not config.is_auvlab and config.n_auvs != 1:
        raise ConfigError("n_auvs", f"must be 1 for a non-auvlab env_id ({config.env_id})")
    hp = config.td3().model_dump()
    return config.model_copy(update={"hyperparams": hp})


def load_train_config(path: str | Path, **overrides: Any) -> TrainConfig:
    """Load a TOML run config, apply CLI overrides (None values are ignored) and resolve it.

    Raises:
        ConfigError: unknown key, wrong type, ``steps <= 0``, ...; the message names the field.
    """
    cfg = load_toml(TrainConfig, path)
    return with_overrides(cfg, **overrides)


def with_overrides(config: TrainConfig, **overrides: Any) -> TrainConfig:
    """``config`` with the non-None ``overrides`` applied, re-validated and resolved."""
    data = config.model_dump()
    data.update({k: v for k, v in overrides.items() if v is not None})
    return resolve(validate(TrainConfig, data))


@cache
def _profiles_file() -> dict[str, dict[str, dict[str, Any]]]:
    import yaml

    text = resources.files("auvlab").joinpath("data/hyperparams/td3.yml").read_text()
    doc = yaml.safe_load(text)
    return {k: v for k, v in doc.items() if not k.startswith(".")}


def hyperparam_profiles(env_id: str) -> dict[str, dict[str, Any]]:
    """The profiles of ``env_id`` in ``hyperparams/td3.yml`` (``{}`` when the id is absent).

    Ids without an entry fall back to the ``default`` entry.
    """
    doc = _profiles_file()
    return dict(doc.get(env_id) or doc.get("default") or {})

