"""Active sonar: ranges to the seabed and to obstacles over a fan of beams (paper Sec. III-D).

This is what the RL observation's o_obs uses. Beams are fixed in the body frame: every
combination of an azimuth (about body z, positive to starboard) and a depression angle (below
the body x-y plane, positive down), plus optionally one beam straight down along body z. Each
beam reports the range to the first seabed point (bilinear bathymetry) or cylinder wall it meets,
or ``max_range`` when it meets nothing within ``max_range``. The sea surface returns nothing.

Seabed hits are found by marching along the ray in steps of ``step`` metres and refining the
first bracketed crossing by bisection to well below a millimetre, so a seabed feature narrower
than ``step`` along the beam can be missed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.sim.gnc import Rzyx
from auvlab.sim.sensors.adcp import require_rng
from auvlab.sim.terrain import Bathymetry, Cylinders

__all__ = ["SonarConfig", "Sonar", "beam_directions"]

Array = NDArray[np.float64]


class SonarConfig(StrictModel):
    """A fan of sonar beams and its range noise."""

    noiseless: bool = Field(False, description="report exact ranges")
    azimuth_deg: tuple[float, ...] = Field(
        (-60.0, -30.0, 0.0, 30.0, 60.0), min_length=1, max_length=64,
        description="beam azimuths in the body frame, positive to starboard [deg]",
    )
    depression_deg: tuple[float, ...] = Field(
        (0.0, 30.0), min_length=1, max_length=16,
        description="beam angles below the body x-y plane, positive down [deg]",
    )
    down_beam: bool = Field(True, description="add one beam along body z (altimeter)")
    max_range: float = Field(60.0, gt=0.0, le=1000.0, description="maximum range [m]")
    step: float = Field(1.0, ge=0.05, le=20.0, description="ray-march step for the seabed [m]")
    noise_std: float = Field(0.05, ge=0.0, le=10.0, description="range noise floor, 1 sigma [m]")
    noise_frac: float = Field(
        0.005, ge=0.0, le=0.2, description="range noise proportional to range, 1 sigma [-]",
    )


def beam_directions(cfg: SonarConfig) -> Array:
    """Unit beam directions in the body frame, (n_beams, 3); azimuth-major, then the down beam."""
    az = np.deg2rad(np.asarray(cfg.azimuth_deg))[:, None]
    de = np.deg2rad(np.asarray(cfg.depression_deg))[None, :]
    d = np.stack([np.cos(de) * np.cos(az), np.cos(de) * np.sin(az),
                  np.sin(de) * np.ones_like(az)], axis=-1).reshape(-1, 3)
    if cfg.down_beam:
        d = np.vstack([d, [0.0, 0.0, 1.0]])
    return d


def _seabed_range(bathy: Bathymetry, o: Array, d: Array, max_range: float, step: float) -> Array:
    """Range along (R,) rays to the seabed; max_range for no hit, 0 for an origin below it."""
    s = np.arange(0.0, max_range + step, step)
    s = np.minimum(s, max_range)
    p = o[:, None, :] + s[None, :, None] * d[:, None, :]  # (R, S, 3)
    g = p[..., 2] - bathy.depth_at(p[..., :2])  # > 0 below the seabed
    below = g >= 0.0
    hit = below.any(axis=1)
    first = np.argmax(below, axis=1)
    out = np.full(o.shape[0], float(max_range))
    idx = np.nonzero(hit & (first == 0))[0]
    out[idx] = 0.0
    idx = np.nonzero(hit & (first > 0))[0]
    if idx.size:
        lo = s[first[idx] - 1]
        hi = s[first[idx]]
        oo, dd = o[idx], d[idx]
        for _ in range(24):  # step / 2^24 < 1e-6 m
            mid = 0.5 * (lo + hi)
            pm = oo + mid[:, None] * dd
            below_m = pm[:, 2] - bathy.depth_at(pm[:, :2]) >= 0.0
            hi = np.where(below_m, mid, hi)
            lo = np.where(below_m, lo, mid)
        out[idx] = 0.5 * (lo + hi)
    return out


class Sonar:
    """Sonar sensor model.

    Args:
        cfg: the sensor configuration.
    """

    def __init__(self, cfg: SonarConfig | None = None) -> None:
        self.cfg = cfg or SonarConfig()
        self.beams = beam_directions(self.cfg)

    @property
    def n_beams(self) -> int:
        """Number of beams."""
        return int(self.beams.shape[0])

    def ranges(self, eta: Array, bathy: Bathymetry, obstacles: Cylinders | None = None) -> Array:
        """Exact ranges, (B, n_beams) [m], from (B, 6) ``eta`` (NED position, Euler angles)."""
        eta = np.asarray(eta, dtype=np.float64)
        B = eta.shape[0]
        R = Rzyx(eta[:, 3], eta[:, 4], eta[:, 5])  # (B, 3, 3) body -> NED
        d = np.einsum("bij,nj->bni", R, self.beams).reshape(-1, 3)
        o = np.repeat(eta[:, :3], self.n_beams, axis=0)
        r = _seabed_range(bathy, o, d, self.cfg.max_range, self.cfg.step)
        if obstacles is not None and obstacles.count:
            r = np.minimum(r, obstacles.ray_range(o, d, self.cfg.max_range))
        return r.reshape(B, self.n_beams)

    def measure(
        self,
        eta: Array,
        bathy: Bathymetry,
        obstacles: Cylinders | None = None,
        rng: np.random.Generator | None = None,
    ) -> Array:
        """Measured ranges, (B, n_beams) [m], clipped to [0, max_range]; see :meth:`ranges`."""
        g = require_rng(self.cfg.noiseless, rng, "sensors.sonar.noiseless")
        r = self.ranges(eta, bathy, obstacles)
        if g is None:
            return r
        hit = r < self.cfg.max_range
        sd = np.hypot(self.cfg.noise_std, self.cfg.noise_frac * r)
        noisy = np.clip(r + g.normal(size=r.shape) * sd, 0.0, self.cfg.max_range)
        return np.where(hit, noisy, r)
