"""Sea states: the ``calm``, ``es`` and ``ves`` presets, the sea config, and the realised sea.

Presets (``SeaConfig(preset=...)``; any other field given alongside overrides the preset):

* ``calm``: no waves, no current.
* ``es`` (extreme sea): the paper's Table I JONSWAP spectrum (alpha 0.01, f_p 0.1 Hz,
  gamma 3.3, sigma 0.07/0.09; Hs = 5.5 m) on 10 x 10 components, velocity scale 1 (the demo
  code's ``--wave 1``), no steady current. **Defining statistic:** the maximum horizontal water
  speed at 10 m depth in 40 m of water, over a 200 m x 200 m area and a 1000-s episode, is
  about 2 m/s (paper: "maximum water velocity 2 m/s"; Fig. 5 peaks at 2.1 m/s). It is
  estimated by :func:`max_speed_statistic` as the maximum over 200 000 samples (500 uniform
  instants in [0, 1000) s x 400 uniform points in the area); measured 1.90-2.31 m/s over
  seeds 0-7, and tested to lie in [1.8, 2.5] m/s. For reference the 99th percentile of the same
  samples is 1.2-1.3 m/s and the RMS speed (phase-independent) 0.59 m/s.
* ``ves`` (very extreme sea): ``es`` with every velocity doubled (scale 2: wave amplitudes and
  any steady current), so the same statistic is about 4 m/s (Fig. 5 peaks at 4.2 m/s); for the
  same seed its velocities are exactly 2 x those of ``es`` (multiplying by 2 is exact in
  floating point).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from auvlab.config import StrictModel
from auvlab.errors import ConfigError
from auvlab.sim.sea.currents import CurrentConfig, SteadyCurrent, make_current
from auvlab.sim.sea.kernels import pack_sea, water_velocity_batch
from auvlab.sim.sea.waves import (
    WaveConfig,
    WaveField,
    draw_wave_phases,
    wave_components,
    wave_fields,
)

__all__ = [
    "PRESETS",
    "PresetName",
    "SeaConfig",
    "Sea",
    "build_sea",
    "draw_sea",
    "realise_seas",
    "sea_preset",
    "max_speed_statistic",
]

Array = NDArray[np.float64]
PresetName = Literal["calm", "es", "ves"]

PRESETS: dict[str, dict[str, Any]] = {
    "calm": {"waves": {"enabled": False}, "current": {"speed": 0.0}, "scale": 1.0},
    "es": {"waves": {"enabled": True}, "current": {"speed": 0.0}, "scale": 1.0},
    "ves": {"waves": {"enabled": True}, "current": {"speed": 0.0}, "scale": 2.0},
}


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, val in over.items():
        if isinstance(val, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], val)
        else:
            out[key] = val
    return out


class SeaConfig(StrictModel):
    """The sea: waves, a steady current and a velocity scale, optionally from a preset."""

    preset: PresetName | None = Field(
        None, description="start from 'calm', 'es' or 'ves'; other fields given override it",
    )
    waves: WaveConfig = Field(default_factory=WaveConfig, description="JONSWAP waves")
    current: CurrentConfig = Field(default_factory=CurrentConfig, description="steady current")
    scale: float = Field(
        1.0, ge=0.0, le=5.0,
        description="multiplies every water velocity (wave amplitudes and current); VES = 2",
    )

    @model_validator(mode="before")
    @classmethod
    def _expand_preset(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("preset") is not None:
            name = data["preset"]
            if name not in PRESETS:
                return data  # the Literal field reports the bad name
            rest = {k: v for k, v in data.items() if k != "preset"}
            rest = {k: (v.model_dump() if isinstance(v, StrictModel) else v)
                    for k, v in rest.items()}
            return {"preset": name, **_merge(PRESETS[name], rest)}
        return data


def sea_preset(name: str, **overrides: Any) -> SeaConfig:
    """The :class:`SeaConfig` of preset ``name`` ('calm', 'es', 'ves'), with overrides.

    Raises:
        ConfigError: unknown preset name (the message lists the known ones).
    """
    if name not in PRESETS:
        raise ConfigError("sea.preset", f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    return SeaConfig(preset=name, **overrides)  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class Sea:
    """A realised sea: waves (or none), a steady current and the packed kernel array.

    Attributes:
        waves: the wave components, already scaled; None in a calm sea.
        current: the steady current, already scaled.
        h: reference water depth [m].
        packed: the array :mod:`auvlab.sim.sea.kernels` reads (see :func:`pack_sea`).
    """

    waves: WaveField | None
    current: SteadyCurrent
    h: float
    packed: Array

    def water_velocity(self, pos: Array, t: float) -> Array:
        """Total water velocity, numpy reference path.

        Args:
            pos: (B, 3) NED positions [m].
            t: time [s].

        Returns:
            (B, 3) NED water velocity [m/s].
        """
        v = self.current.velocity(pos)
        if self.waves is not None:
            v = v + self.waves.velocity(pos, t)
        return v

    def water_velocity_fast(self, pos: Array, t: float) -> Array:
        """Same as :meth:`water_velocity` through the numba kernel.

        Its component sum is float32: within 1e-6 of the flow's largest speed
        (:mod:`auvlab.sim.sea.kernels`).
        """
        return water_velocity_batch(self.packed, np.ascontiguousarray(pos, dtype=np.float64), t)

    def elevation(self, xy: Array, t: float) -> Array:
        """Surface elevation eta (paper Eq. (3)) at (B, 2) north-east points [m], (B,)."""
        if self.waves is None:
            return np.zeros(np.asarray(xy).shape[0])
        return self.waves.elevation(xy, t)


def build_sea(cfg: SeaConfig, depth: float, rng: np.random.Generator | None = None) -> Sea:
    """Realise a sea (new phases and jitter per call unless ``cfg.waves.seed`` is set).

    Args:
        cfg: the sea configuration.
        depth: reference water depth h [m] when ``cfg.waves.reference_depth`` is None
            (the World passes the terrain's mean depth).
        rng: episode generator; needed when waves are on and no fixed seed is set.

    Returns:
        The :class:`Sea`.
    """
    return realise_seas(cfg, depth, [draw_sea(cfg, rng)])[0]


def draw_sea(cfg: SeaConfig, rng: np.random.Generator | None) -> tuple[Array, Array] | None:
    """The random part of a sea, drawn from ``rng`` as :func:`build_sea` draws it (nothing in
    a calm sea); :func:`realise_seas` turns a list of them into seas."""
    return draw_wave_phases(cfg.waves, rng) if cfg.waves.enabled else None


def realise_seas(cfg: SeaConfig, depth: float,
                 draws: list[tuple[Array, Array] | None]) -> list[Sea]:
    """One :class:`Sea` per :func:`draw_sea` result, computed together: each is what
    :func:`build_sea` makes from that draw, bit for bit (an environment batch resets several
    seas per step; one at a time cost ~65 us each, mostly numpy's per-call overhead)."""
    h = float(cfg.waves.reference_depth if cfg.waves.reference_depth is not None else depth)
    current = make_current(cfg.current, h, cfg.scale)
    cs, cb = tuple(current.surface), tuple(current.bottom)
    if not cfg.waves.enabled:
        z = np.zeros(0)
        return [Sea(waves=None, current=current, h=h,
                    packed=pack_sea(z, z, z, z, z, z, z, z, h, cs, cb)) for _ in draws]
    comps = wave_components(cfg.waves, h, draws, cfg.scale)
    h, _, omega, k, theta, amp, phase = comps
    c, s = np.cos(theta), np.sin(theta)
    packed = pack_sea(k * c, k * s, omega, phase, amp, k, c, s, h, cs, cb)
    return [Sea(waves=w, current=current, h=h, packed=packed[r])
            for r, w in enumerate(wave_fields(comps, cfg.waves.g))]


def max_speed_statistic(
    sea: Sea,
    rng: np.random.Generator,
    depth: float = 10.0,
    area: tuple[float, float] = (200.0, 200.0),
    duration: float = 1000.0,
    n_times: int = 500,
    n_points: int = 400,
) -> tuple[float, float]:
    """The presets' defining statistic: sampled maximum horizontal water speed at one depth.

    Args:
        sea: the realised sea (build it with ``reference_depth`` 40 m for the preset check).
        rng: generator for the sample positions and times.
        depth: sampling depth z [m].
        area: (north, east) extent sampled, from the origin [m].
        duration: time window [s].
        n_times, n_points: instants, and uniform points per instant.

    Returns:
        (maximum, 99th percentile) of the horizontal speed over the samples [m/s].
    """
    speeds = np.empty((n_times, n_points))
    for i in range(n_times):
        pos = np.column_stack([rng.uniform(0.0, area[0], n_points),
                               rng.uniform(0.0, area[1], n_points), np.full(n_points, depth)])
        v = sea.water_velocity_fast(pos, float(rng.uniform(0.0, duration)))
        speeds[i] = np.hypot(v[:, 0], v[:, 1])
    return float(speeds.max()), float(np.percentile(speeds, 99.0))
