"""The single-agent Gymnasium adapter shared by both tasks (one environment of the core).

Single-agent convention: **one agent controls all N AUVs**. The action is the N per-AUV actions
concatenated, shape ``(3 N,)``; the observation is the N per-AUV Eq. (5) vectors concatenated,
shape ``(N D,)``; the reward is the sum of the per-AUV rewards (per-AUV values and every term are
in ``info``). ``n_auvs=1`` gives the plain single-vehicle problem. For one policy per AUV use
the PettingZoo environments (:mod:`auvlab.envs.parallel`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from auvlab.envs.config import build_options
from auvlab.envs.core import CORES, BatchedCore
from auvlab.errors import ConfigError
from auvlab.viz.record import EpisodeRecord
from auvlab.viz.static import draw_depth_profile, draw_top, figure_rgb, frame_figure

__all__ = ["AuvlabEnv", "render_record"]


def render_record(record: EpisodeRecord, width: int = 960, height: int = 420) -> NDArray[np.uint8]:
    """Top view and depth profile side by side: (height, width, 3) uint8."""
    fig = frame_figure(width, height)
    draw_top(fig.add_subplot(1, 2, 1), record, legend=False)
    draw_depth_profile(fig.add_subplot(1, 2, 2), record, legend=True)
    fig.tight_layout()
    return figure_rgb(fig)


class AuvlabEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Base of :class:`DataCollectionEnv` and :class:`TargetTrackingEnv` (see their docs).

    Args:
        render_mode: None or ``"rgb_array"``.
        **options: see :class:`~auvlab.envs.config.EnvOptions`.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4}
    task: ClassVar[str]
    core: BatchedCore
    observation_space: spaces.Box
    action_space: spaces.Box

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError("render_mode", f"unsupported {render_mode!r}; use 'rgb_array'")
        self.render_mode = render_mode
        self.options = build_options(**options)
        self.core = CORES[self.task](1, self.options)
        n, d = self.core.n_auvs, self.core.obs_dim
        self.n_auvs = n
        self.observation_space = spaces.Box(-1.0, 1.0, (n * d,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (3 * n,), np.float32)
        self._started = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode; every random draw comes from ``self.np_random``."""
        super().reset(seed=seed)
        obs = self.core.reset([0], [self.np_random])
        self._started = True
        return obs.reshape(-1), {"time_s": 0.0}

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """One RL step (``rl_step_s``, 1 s by default) of all AUVs."""
        if not self._started:
            raise ConfigError("reset", "call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(1, self.n_auvs, 3)
        r = self.core.step(a)
        info = _first(r.info)
        info["reward_per_auv"] = r.reward[0].copy()
        return (r.obs.reshape(-1), float(r.reward[0].sum()), bool(r.terminated[0]),
                bool(r.truncated[0]), info)

    def record(self) -> EpisodeRecord:
        """The episode so far as an :class:`~auvlab.viz.record.EpisodeRecord` (1 sample/step)."""
        return self.core.record({"env": self.spec.id if self.spec else type(self).__name__})

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        """``rgb_array``: top view and depth profile of the episode so far, (H, W, 3) uint8."""
        if self.render_mode is None:
            return None
        if not self._started:
            raise ConfigError("render", "call reset() before render()")
        return render_record(self.core.record())


def _first(info: dict[str, Any]) -> dict[str, Any]:
    """Environment 0's slice of a batched info dict.

    Array entries are views, not copies: every array of a step's info is made for that step
    and the core never writes it again, so the values stay as returned. They are to be read,
    as the VectorEnv's info arrays: some are also held by the core.
    """
    out: dict[str, Any] = {}
    for k, v in info.items():
        if type(v) is np.ndarray and v.ndim:  # the usual case first: one test per entry
            out[k] = v[0]
        elif isinstance(v, dict):
            out[k] = _first(v)
        else:
            a = np.asarray(v)
            out[k] = a[0].copy() if a.ndim else a.item()
    return out
