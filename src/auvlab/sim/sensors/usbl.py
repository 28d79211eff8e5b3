"""USBL positioning of the AUVs from a USV that follows them (paper Sec. III-D).

**USV placement.** The USV sails on the surface at up to ``max_speed`` towards the horizontal
centroid of its AUVs. Justification: with the USBL error model below, the summed error variance
of the AUV fixes is sum_i sigma^2(r_i) ~ frac^2 sum_i (|p_i - u|^2 + z_i^2) for slant ranges
r_i >> floor, and the sum of squared horizontal distances is minimised exactly at the centroid.
The centroid is thus the A-optimal (trace of the covariance) placement, a closed-form stand-in
for the demo code's Fisher-information search by differential evolution, which costs ~4-60 ms a
step and moves the USV at most 2 m per step regardless of time.

**USBL error.** Each fix is the true position plus isotropic Gaussian noise with per-axis
standard deviation sigma(r) = sqrt(floor^2 + (frac r)^2), r the slant range from the USV's
transducer (at z = 0) to the AUV. Typical commercial USBL accuracy is a few tenths of a per cent
of slant range, hence frac = 0.003. Beyond ``max_range`` there is no fix (NaN, invalid).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.sim.sensors.adcp import require_rng

__all__ = ["UsblConfig", "UsvConfig", "Usbl", "usv_target", "usv_step", "slant_range"]

Array = NDArray[np.float64]


class UsvConfig(StrictModel):
    """The surface vehicle that carries the USBL transducer."""

    max_speed: float = Field(2.0, ge=0.0, le=15.0, description="maximum USV speed [m/s]")


class UsblConfig(StrictModel):
    """USBL error model."""

    noiseless: bool = Field(False, description="report exact positions (still range-limited)")
    range_error_frac: float = Field(
        0.003, ge=0.0, le=0.1, description="per-axis error, 1 sigma, as a fraction of slant range",
    )
    floor_std: float = Field(0.02, ge=0.0, le=10.0, description="per-axis error floor, 1 sigma [m]")
    max_range: float = Field(1000.0, gt=0.0, le=20_000.0, description="maximum slant range [m]")


def usv_target(auv_pos: Array) -> Array:
    """Horizontal centroid of each environment's AUVs, (E, 2) [m], from (E, N, 3) positions."""
    xy = np.asarray(auv_pos, dtype=np.float64)[..., :2]
    return np.add.reduce(xy, axis=-2) / xy.shape[-2]  # = mean(axis=-2), without its wrapper


def usv_step(usv_xy: Array, auv_pos: Array, dt: float, max_speed: float) -> Array:
    """Move the USV towards the AUVs' centroid by at most ``max_speed * dt``.

    Args:
        usv_xy: (E, 2) USV north, east [m].
        auv_pos: (E, N, 3) AUV NED positions [m].
        dt: time step [s].
        max_speed: maximum USV speed [m/s].

    Returns:
        (E, 2) new USV position [m] (a new array).
    """
    u = np.asarray(usv_xy, dtype=np.float64)
    delta = usv_target(auv_pos) - u
    dist = np.sqrt(np.add.reduce(delta * delta, axis=-1, keepdims=True))  # = linalg.norm
    reach = max_speed * dt
    f = np.where(dist > reach, reach / np.maximum(dist, 1e-300), 1.0)
    return u + delta * f


def slant_range(usv_xy: Array, auv_pos: Array) -> Array:
    """Slant range from the USV transducer (z = 0) to each AUV, (E, N) [m]."""
    p = np.asarray(auv_pos, dtype=np.float64)
    dxy = p[..., :2] - np.asarray(usv_xy, dtype=np.float64)[:, None, :]
    return np.sqrt(np.sum(dxy**2, axis=-1) + p[..., 2] ** 2)


class Usbl:
    """USBL sensor model.

    Args:
        cfg: the error model.
    """

    def __init__(self, cfg: UsblConfig | None = None) -> None:
        self.cfg = cfg or UsblConfig()

    def sigma(self, r: Array) -> Array:
        """Per-axis error standard deviation at slant range ``r`` [m]."""
        return np.hypot(self.cfg.floor_std, self.cfg.range_error_frac * np.asarray(r))

    def measure(
        self, usv_xy: Array, auv_pos: Array, rng: np.random.Generator | None = None
    ) -> tuple[Array, Array]:
        """USBL fixes of the AUVs.

        Args:
            usv_xy: (E, 2) USV north, east [m].
            auv_pos: (E, N, 3) true AUV NED positions [m] (z positive down).
            rng: noise generator (unused when noiseless).

        Returns:
            fix: (E, N, 3) estimated NED positions [m]; NaN where not valid.
            valid: (E, N) True where the slant range is within ``max_range``.
        """
        g = require_rng(self.cfg.noiseless, rng, "sensors.usbl.noiseless")
        p = np.asarray(auv_pos, dtype=np.float64)
        r = slant_range(usv_xy, p)
        valid = r <= self.cfg.max_range
        fix = np.array(p)
        if g is not None:
            fix = fix + g.normal(size=p.shape) * self.sigma(r)[..., None]
        return np.where(valid[..., None], fix, np.nan), valid
