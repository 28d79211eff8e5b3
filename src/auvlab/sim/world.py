"""The World: sea, seabed and obstacles behind one set of batched queries.

Tasks and environments ask the World for the water velocity at their vehicles, the seabed depth
and altitude, obstacle distances and sonar ranges, instead of re-implementing geometry. The
World also hands the packed sea array (:attr:`World.sea_array`) to numba kernels that fuse the
water velocity into a vehicle sub-step (:func:`auvlab.sim.sea.kernels.water_velocity_point`).

Water depth: the waves use one reference depth h for the whole area, by default the mean depth
of the seabed grid (``sea.waves.reference_depth`` overrides it); see
:mod:`auvlab.sim.sea.waves` for why.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.sim.sea.states import Sea, SeaConfig, build_sea
from auvlab.sim.sensors.adcp import AdcpConfig
from auvlab.sim.sensors.imu import DepthSensorConfig, ImuConfig
from auvlab.sim.sensors.sonar import Sonar, SonarConfig
from auvlab.sim.sensors.usbl import UsblConfig, UsvConfig
from auvlab.sim.terrain import (
    Bathymetry,
    CylinderConfig,
    Cylinders,
    TerrainConfig,
    make_bathymetry,
    make_obstacles,
)

__all__ = ["SensorsConfig", "WorldConfig", "World"]

Array = NDArray[np.float64]


class SensorsConfig(StrictModel):
    """All environment-aware sensors (paper Sec. III-D)."""

    adcp: AdcpConfig = Field(default_factory=AdcpConfig, description="H-ADCP")
    sonar: SonarConfig = Field(default_factory=SonarConfig, description="sonar fan")
    usbl: UsblConfig = Field(default_factory=UsblConfig, description="USBL error model")
    usv: UsvConfig = Field(default_factory=UsvConfig, description="USBL surface vehicle")
    imu: ImuConfig = Field(default_factory=ImuConfig, description="attitude and rates")
    depth: DepthSensorConfig = Field(default_factory=DepthSensorConfig, description="depth")


class WorldConfig(StrictModel):
    """The world: sea, seabed, obstacles and sensors."""

    sea: SeaConfig = Field(default_factory=SeaConfig, description="waves and current")
    terrain: TerrainConfig = Field(default_factory=TerrainConfig, description="seabed")
    obstacles: tuple[CylinderConfig, ...] = Field(
        (), max_length=256, description="vertical cylindrical obstacles",
    )
    sensors: SensorsConfig = Field(default_factory=SensorsConfig, description="sensors")


class World:
    """Sea, seabed and obstacles with batched queries.

    Args:
        cfg: the world configuration.
        rng: generator for the first sea (phases, frequency jitter); needed when waves are on
            without a fixed ``sea.waves.seed``.

    Attributes:
        cfg: the configuration.
        bathymetry: the seabed grid.
        obstacles: the cylinders.
        sea: the current realisation of the sea (replaced by :meth:`reset`).
    """

    def __init__(self, cfg: WorldConfig | None = None, rng: np.random.Generator | None = None):
        self.cfg = cfg or WorldConfig()
        self.bathymetry: Bathymetry = make_bathymetry(self.cfg.terrain)
        self.obstacles: Cylinders = make_obstacles(self.cfg.obstacles)
        self._sonar = Sonar(self.cfg.sensors.sonar)
        self.sea: Sea = build_sea(self.cfg.sea, self.bathymetry.mean_depth, rng)

    def reset(self, rng: np.random.Generator | None) -> None:
        """Draw a new sea for a new episode (same seabed and obstacles)."""
        self.sea = build_sea(self.cfg.sea, self.bathymetry.mean_depth, rng)

    @property
    def reference_depth(self) -> float:
        """Water depth h the waves use [m]."""
        return self.sea.h

    @property
    def sea_array(self) -> Array:
        """Packed sea for :mod:`auvlab.sim.sea.kernels` (layout in its docstring)."""
        return self.sea.packed

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(north_min, north_max, east_min, east_max) of the seabed grid [m]."""
        return self.bathymetry.extent

    def water_velocity(self, pos: Array, t: float) -> Array:
        """Water velocity (waves + current), numba path.

        Args:
            pos: (B, 3) NED positions [m].
            t: time [s].

        Returns:
            (B, 3) NED water velocity [m/s].
        """
        return self.sea.water_velocity_fast(pos, t)

    def elevation(self, xy: Array, t: float) -> Array:
        """Surface elevation at (B, 2) north-east points [m], (B,)."""
        return self.sea.elevation(xy, t)

    def seabed_depth(self, xy: Array) -> Array:
        """Seabed depth (bilinear) at (..., 2) north-east points [m], (...)."""
        return self.bathymetry.depth_at(xy)

    def seabed_gradient(self, xy: Array) -> Array:
        """Seabed depth gradient at (..., 2) points, (..., 2) [m/m]."""
        return self.bathymetry.gradient(xy)

    def altitude(self, pos: Array) -> Array:
        """Height above the seabed, seabed depth - z [m], (B,), from (B, 3) NED positions."""
        pos = np.asarray(pos, dtype=np.float64)
        return self.bathymetry.depth_at(pos[..., :2]) - pos[..., 2]

    def obstacle_distance(self, pos: Array) -> Array:
        """Horizontal distance to each cylinder's wall, (B, M) [m] (negative inside)."""
        return self.obstacles.distance(pos)

    def nearest_obstacle_distance(self, pos: Array) -> Array:
        """Distance to the nearest cylinder wall, (B,) [m]; inf without obstacles."""
        d = self.obstacles.distance(pos)
        if d.shape[1] == 0:
            return np.full(d.shape[0], np.inf)
        return d.min(axis=1)

    @property
    def sonar_beams(self) -> int:
        """Number of sonar beams."""
        return self._sonar.n_beams

    def sonar(self, eta: Array, rng: np.random.Generator | None = None) -> Array:
        """Sonar ranges to seabed and obstacles, (B, n_beams) [m], from (B, 6) ``eta``.

        Noise follows ``sensors.sonar``; with ``noiseless`` the ranges are exact.
        """
        return self._sonar.measure(eta, self.bathymetry, self.obstacles, rng)
