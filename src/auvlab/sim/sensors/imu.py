"""IMU (attitude quaternion and angular rates) and depth sensor, with noise (paper Eq. (5)).

The policy observes q_t (attitude) and omega_t (angular rates) and the depth h_d. The IMU reports
the unit quaternion of the zyx Euler angles (scalar first, non-negative scalar part; see
:func:`auvlab.sim.gnc.euler_to_quaternion`) perturbed by a small random rotation, and the body
angular rates (p, q, r) plus bias and white noise. The depth sensor reports z plus bias and
white noise.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.sim.gnc import euler_to_quaternion
from auvlab.sim.sensors.adcp import require_rng

__all__ = ["ImuConfig", "Imu", "DepthSensorConfig", "DepthSensor", "quaternion_multiply"]

Array = NDArray[np.float64]


class ImuConfig(StrictModel):
    """Attitude and rate sensor."""

    noiseless: bool = Field(False, description="report the exact attitude and rates")
    attitude_noise_deg: float = Field(
        0.1, ge=0.0, le=10.0, description="attitude error per axis, 1 sigma [deg]",
    )
    gyro_noise_std: float = Field(
        1e-3, ge=0.0, le=1.0, description="angular-rate white noise per axis, 1 sigma [rad/s]",
    )
    gyro_bias: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="angular-rate bias (p, q, r) [rad/s]",
    )


class DepthSensorConfig(StrictModel):
    """Pressure depth sensor."""

    noiseless: bool = Field(False, description="report the exact depth")
    noise_std: float = Field(0.02, ge=0.0, le=5.0, description="white noise, 1 sigma [m]")
    bias: float = Field(0.0, ge=-5.0, le=5.0, description="fixed bias [m]")


def quaternion_multiply(a: Array, b: Array) -> Array:
    """Hamilton product a * b of (B, 4) scalar-first quaternions (Fossen 2021, Eq. 2.56)."""
    a0, a1, a2, a3 = (a[..., i] for i in range(4))
    b0, b1, b2, b3 = (b[..., i] for i in range(4))
    return np.stack([
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    ], axis=-1)


class Imu:
    """IMU sensor model.

    Args:
        cfg: the sensor configuration.
    """

    def __init__(self, cfg: ImuConfig | None = None) -> None:
        self.cfg = cfg or ImuConfig()

    def measure(
        self, eta: Array, nu: Array, rng: np.random.Generator | None = None
    ) -> tuple[Array, Array]:
        """Measured attitude and angular rates.

        Args:
            eta: (B, 6) NED position and Euler angles [m, rad].
            nu: (B, 6) body velocities [m/s, rad/s].
            rng: noise generator (unused when noiseless).

        Returns:
            q: (B, 4) unit quaternion, scalar first, scalar part >= 0.
            omega: (B, 3) body angular rates (p, q, r) [rad/s].
        """
        g = require_rng(self.cfg.noiseless, rng, "sensors.imu.noiseless")
        q = euler_to_quaternion(np.asarray(eta, dtype=np.float64))
        w = np.array(np.asarray(nu, dtype=np.float64)[:, 3:6])
        if g is None:
            return q, w
        rv = g.normal(0.0, np.deg2rad(self.cfg.attitude_noise_deg), size=(q.shape[0], 3))
        ang = np.linalg.norm(rv, axis=1, keepdims=True)
        axis = np.divide(rv, ang, out=np.zeros_like(rv), where=ang > 0)
        dq = np.concatenate([np.cos(0.5 * ang), axis * np.sin(0.5 * ang)], axis=1)
        q = quaternion_multiply(q, dq)
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        q = np.where(q[:, :1] < 0.0, -q, q)
        w = w + np.asarray(self.cfg.gyro_bias) + g.normal(0.0, self.cfg.gyro_noise_std, w.shape)
        return q, w


class DepthSensor:
    """Depth sensor model.

    Args:
        cfg: the sensor configuration.
    """

    def __init__(self, cfg: DepthSensorConfig | None = None) -> None:
        self.cfg = cfg or DepthSensorConfig()

    def measure(self, eta: Array, rng: np.random.Generator | None = None) -> Array:
        """Measured depth z (positive down) [m], (B,), from (B, 6) ``eta``."""
        g = require_rng(self.cfg.noiseless, rng, "sensors.depth.noiseless")
        z = np.array(np.asarray(eta, dtype=np.float64)[:, 2])
        if g is None:
            return z
        return z + self.cfg.bias + g.normal(0.0, self.cfg.noise_std, z.shape)
