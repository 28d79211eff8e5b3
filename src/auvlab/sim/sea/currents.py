"""Steady ocean current, optionally sheared linearly with depth, added to the wave flow.

The current is horizontal. Its velocity at depth z (NED, positive down) is::

    v_c(z) = v_surface + (v_bottom - v_surface) * clip(z / h, 0, 1)

where h is the sea's reference depth (the same one the waves use), so ``bottom_ratio = 1`` gives
a uniform current and ``bottom_ratio = 0`` one that falls linearly to rest at depth h.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from auvlab.config import StrictModel

__all__ = ["CurrentConfig", "SteadyCurrent", "make_current"]

Array = NDArray[np.float64]


class CurrentConfig(StrictModel):
    """A steady current: speed and direction at the surface, and its shear with depth."""

    speed: float = Field(0.0, ge=0.0, le=5.0, description="surface current speed [m/s]")
    direction_deg: float = Field(
        0.0, ge=-360.0, le=360.0,
        description="direction the current flows towards, from north towards east [deg]",
    )
    bottom_ratio: float = Field(
        1.0, ge=0.0, le=2.0,
        description="speed at the reference depth / speed at the surface (1 = uniform) [-]",
    )


@dataclass(frozen=True, slots=True)
class SteadyCurrent:
    """A realised steady current.

    Attributes:
        surface: (2,) north, east velocity at the surface [m/s].
        bottom: (2,) north, east velocity at depth h [m/s].
        h: depth at which ``bottom`` holds [m].
    """

    surface: Array
    bottom: Array
    h: float

    def scaled(self, factor: float) -> SteadyCurrent:
        """The same current with every velocity times ``factor``."""
        return SteadyCurrent(self.surface * factor, self.bottom * factor, self.h)

    def velocity(self, pos: Array) -> Array:
        """Current velocity at points.

        Args:
            pos: (B, 3) NED positions [m].

        Returns:
            (B, 3) NED velocity [m/s]; the down component is 0.
        """
        pos = np.asarray(pos, dtype=np.float64)
        frac = np.clip(pos[:, 2], 0.0, self.h) * (1.0 / self.h)
        out = np.zeros((pos.shape[0], 3))
        out[:, :2] = self.surface + (self.bottom - self.surface) * frac[:, None]
        return out


def make_current(cfg: CurrentConfig, h: float, scale: float = 1.0) -> SteadyCurrent:
    """Build the current of ``cfg`` over reference depth ``h`` [m], velocities times ``scale``."""
    d = np.deg2rad(cfg.direction_deg)
    surface = cfg.speed * scale * np.array([np.cos(d), np.sin(d)])
    return SteadyCurrent(surface=surface, bottom=surface * cfg.bottom_ratio, h=float(h))
