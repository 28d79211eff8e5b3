"""H-ADCP: the water velocity at the vehicle, with noise and bias (paper Sec. III-D, Eq. (5) o).

The paper's observation v_cur is the water velocity; the demo code feeds the exact value. Here
the horizontal ADCP reports the (true) water velocity at the vehicle, in the body frame by
default (the paper expresses the observation in the body frame) or in NED, plus a fixed bias and
white Gaussian noise per axis.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.errors import ConfigError
from auvlab.sim.gnc import Rzyx

__all__ = ["AdcpConfig", "Adcp", "require_rng"]

Array = NDArray[np.float64]


def require_rng(
    noiseless: bool, rng: np.random.Generator | None, field: str
) -> np.random.Generator | None:
    """The generator to draw sensor noise from, or None in the noiseless mode.

    Raises:
        ConfigError: noise is on but no generator was passed (names ``field``).
    """
    if noiseless:
        return None
    if rng is None:
        raise ConfigError(field, "noise is on: pass a np.random.Generator or set noiseless = true")
    return rng


class AdcpConfig(StrictModel):
    """Horizontal acoustic Doppler current profiler."""

    noiseless: bool = Field(False, description="report the exact water velocity")
    noise_std: float = Field(
        0.02, ge=0.0, le=1.0, description="white noise per axis, 1 sigma [m/s]",
    )
    bias: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="fixed bias per axis of the output frame [m/s]",
    )
    frame: Literal["body", "ned"] = Field("body", description="frame of the reported velocity")


class Adcp:
    """H-ADCP sensor model.

    Args:
        cfg: the sensor configuration.
    """

    def __init__(self, cfg: AdcpConfig | None = None) -> None:
        self.cfg = cfg or AdcpConfig()

    def measure(
        self, v_water: Array, eta: Array, rng: np.random.Generator | None = None
    ) -> Array:
        """Measured water velocity.

        Args:
            v_water: (B, 3) true NED water velocity at the vehicles [m/s].
            eta: (B, 6) NED position and Euler angles [m, rad].
            rng: noise generator (unused when noiseless).

        Returns:
            (B, 3) water velocity in ``cfg.frame`` [m/s] (body: R(Theta)^T v, Fossen 2021
            Eq. 2.18).
        """
        g = require_rng(self.cfg.noiseless, rng, "sensors.adcp.noiseless")
        v = np.asarray(v_water, dtype=np.float64)
        eta = np.asarray(eta, dtype=np.float64)
        if self.cfg.frame == "body":
            R = Rzyx(eta[:, 3], eta[:, 4], eta[:, 5])
            v = np.einsum("bji,bj->bi", R, v)
        if g is None:
            return v
        return v + np.asarray(self.cfg.bias) + g.normal(0.0, self.cfg.noise_std, size=v.shape)
