"""Seabed bathymetry and vertical cylindrical obstacles.

The seabed is a regular grid of depths (positive down, metres) over local NED coordinates
(x north, y east), looked up bilinearly: exact at the nodes, linear along each axis between
them, clamped to the edge values outside the grid. Three sources:

* ``procedural`` (default): a seeded, smooth East-China-Sea-like seabed. Gaussian-filtered white
  noise (correlation length ``correlation_length``) is normalised to [0, 1], raised to the power
  that gives the requested mean and mapped to [depth_min, depth_max], so minimum, maximum and
  mean are exact. Defaults follow the demo code's 200 x 200 m area (39.3-58.2 m deep, mean
  45.8 m; the paper: "deepest water reaching 60 m"). The target-tracking area is
  :data:`TRACKING_TERRAIN` (350 x 300 m, 40-55 m).
* ``flat``: one depth everywhere.
* ``gebco``: a GEBCO netCDF file the user downloads (variables ``elevation``, ``lat``, ``lon``;
  ``z``/``latitude``/``longitude`` are accepted too), cropped to a lon/lat box, projected to
  local metres (equirectangular about the box's mean latitude, origin at its south-west node),
  optionally stretched to ``size_n x size_e`` and rescaled linearly to [depth_min, depth_max]
  (the paper's "post-processed to reduce depth variations"). Land (elevation > 0) becomes depth 0
  before rescaling.

Obstacles are vertical cylinders through the whole water column (paper Fig. 6b).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from auvlab.config import StrictModel
from auvlab.errors import DataFileError

__all__ = [
    "TerrainConfig",
    "CylinderConfig",
    "TRACKING_TERRAIN",
    "Bathymetry",
    "Cylinders",
    "procedural_seabed",
    "load_gebco",
    "make_bathymetry",
    "make_obstacles",
    "EARTH_RADIUS",
]

Array = NDArray[np.float64]
EARTH_RADIUS = 6_371_008.8  # mean Earth radius [m] (IUGG)


class TerrainConfig(StrictModel):
    """Where the seabed comes from and its size and depth range."""

    kind: Literal["procedural", "flat", "gebco"] = Field(
        "procedural", description="seabed source",
    )
    size_n: float = Field(200.0, ge=10.0, le=20_000.0, description="extent north [m]")
    size_e: float = Field(200.0, ge=10.0, le=20_000.0, description="extent east [m]")
    resolution: float = Field(2.0, ge=0.25, le=100.0, description="grid spacing [m]")
    depth_min: float = Field(39.3, ge=1.0, le=1000.0, description="shallowest seabed [m]")
    depth_max: float = Field(58.2, ge=1.0, le=1000.0, description="deepest seabed [m]")
    depth_mean: float = Field(45.8, ge=1.0, le=1000.0, description="mean depth (procedural) [m]")
    correlation_length: float = Field(
        25.0, ge=1.0, le=5000.0, description="horizontal scale of seabed features [m]",
    )
    seed: int = Field(0, ge=0, description="seed of the procedural seabed (fixed: one site)")
    flat_depth: float = Field(45.0, ge=1.0, le=1000.0, description="depth of a flat seabed [m]")
    gebco_path: str | None = Field(None, description="GEBCO netCDF file (kind 'gebco')")
    lon_min: float = Field(123.0, ge=-180.0, le=360.0, description="crop west [deg E]")
    lon_max: float = Field(124.0, ge=-180.0, le=360.0, description="crop east [deg E]")
    lat_min: float = Field(28.0, ge=-90.0, le=90.0, description="crop south [deg N]")
    lat_max: float = Field(29.0, ge=-90.0, le=90.0, description="crop north [deg N]")
    stretch: bool = Field(
        True, description="gebco: stretch the crop to size_n x size_e (False: true metres)",
    )
    rescale: bool = Field(True, description="gebco: map depths linearly to [depth_min, depth_max]")

    @model_validator(mode="after")
    def _consistent(self) -> TerrainConfig:
        if not self.depth_min < self.depth_max:
            raise ValueError(f"depth_min ({self.depth_min}) must be < depth_max ({self.depth_max})")
        if self.kind == "procedural" and not self.depth_min < self.depth_mean < self.depth_max:
            raise ValueError("depth_mean must lie strictly between depth_min and depth_max")
        if self.kind == "gebco" and self.gebco_path is None:
            raise ValueError("kind 'gebco' needs gebco_path")
        if self.lon_max <= self.lon_min or self.lat_max <= self.lat_min:
            raise ValueError("the lon/lat crop box is empty (max must exceed min)")
        return self


TRACKING_TERRAIN = TerrainConfig(size_n=350.0, size_e=300.0, depth_min=40.0, depth_max=55.0,
                                 depth_mean=46.0)


class CylinderConfig(StrictModel):
    """A vertical cylindrical obstacle from the surface to the seabed."""

    north: float = Field(ge=-20_000.0, le=20_000.0, description="axis position north [m]")
    east: float = Field(ge=-20_000.0, le=20_000.0, description="axis position east [m]")
    radius: float = Field(ge=0.1, le=500.0, description="radius [m]")


@dataclass(frozen=True, slots=True)
class Bathymetry:
    """A seabed depth grid with bilinear lookup.

    Attributes:
        depth: (nx, ny) seabed depth at the nodes, positive down [m]; index [north, east].
        x0, y0: north, east coordinate of node [0, 0] [m].
        dx, dy: node spacing north, east [m].
    """

    depth: Array
    x0: float
    y0: float
    dx: float
    dy: float

    @property
    def shape(self) -> tuple[int, int]:
        """(nx, ny) nodes."""
        return int(self.depth.shape[0]), int(self.depth.shape[1])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(north_min, north_max, east_min, east_max) of the grid [m]."""
        nx, ny = self.shape
        return self.x0, self.x0 + (nx - 1) * self.dx, self.y0, self.y0 + (ny - 1) * self.dy

    @property
    def mean_depth(self) -> float:
        """Mean seabed depth over the nodes [m]."""
        return float(self.depth.mean())

    def _cell(self, xy: Array) -> tuple[Array, Array, Array, Array, Array, Array]:
        xy = np.asarray(xy, dtype=np.float64)
        nx, ny = self.shape
        gx = (xy[..., 0] - self.x0) / self.dx  # fractional grid indices
        gy = (xy[..., 1] - self.y0) / self.dy
        fx = np.clip(gx, 0.0, nx - 1.0)
        fy = np.clip(gy, 0.0, ny - 1.0)
        i = np.minimum(fx.astype(np.int64), nx - 2)
        j = np.minimum(fy.astype(np.int64), ny - 2)
        inside_x = (gx >= 0.0) & (gx <= nx - 1.0)
        inside_y = (gy >= 0.0) & (gy <= ny - 1.0)
        return i, j, fx - i, fy - j, inside_x, inside_y

    def depth_at(self, xy: Array) -> Array:
        """Seabed depth by bilinear interpolation.

        Args:
            xy: (..., 2) north, east positions [m].

        Returns:
            (...,) depth [m], positive down.
        """
        i, j, tx, ty, _, _ = self._cell(xy)
        d = self.depth
        return ((1 - tx) * (1 - ty) * d[i, j] + tx * (1 - ty) * d[i + 1, j]
                + (1 - tx) * ty * d[i, j + 1] + tx * ty * d[i + 1, j + 1])

    def gradient(self, xy: Array) -> Array:
        """Gradient of the bilinear depth, (d depth/d north, d depth/d east).

        Zero across an edge outside the grid (the lookup is clamped there). On a cell edge the
        value of the cell with the larger index (the last cell at the far edge) is returned.

        Args:
            xy: (..., 2) north, east positions [m].

        Returns:
            (..., 2) gradient [m/m].
        """
        i, j, tx, ty, inx, iny = self._cell(xy)
        d = self.depth
        gx = ((1 - ty) * (d[i + 1, j] - d[i, j]) + ty * (d[i + 1, j + 1] - d[i, j + 1])) / self.dx
        gy = ((1 - tx) * (d[i, j + 1] - d[i, j]) + tx * (d[i + 1, j + 1] - d[i + 1, j])) / self.dy
        return np.stack([np.where(inx, gx, 0.0), np.where(iny, gy, 0.0)], axis=-1)


@dataclass(frozen=True, slots=True)
class Cylinders:
    """Vertical cylinders through the water column.

    Attributes:
        center: (M, 2) north, east of the axes [m].
        radius: (M,) radii [m].
    """

    center: Array
    radius: Array

    @property
    def count(self) -> int:
        """Number of cylinders M."""
        return int(self.radius.shape[0])

    def distance(self, pos: Array) -> Array:
        """Horizontal distance from points to each cylinder's surface (negative inside).

        Args:
            pos: (B, 2) or (B, 3) positions [m] (only north, east are used).

        Returns:
            (B, M) distances [m].
        """
        p = np.asarray(pos, dtype=np.float64)[:, None, :2]
        return np.linalg.norm(p - self.center[None], axis=-1) - self.radius[None]

    def ray_range(self, origin: Array, direction: Array, max_range: float) -> Array:
        """Range along rays to the first cylinder wall; ``max_range`` where none is hit.

        Args:
            origin: (R, 3) ray origins, NED [m].
            direction: (R, 3) unit ray directions, NED.
            max_range: range reported for no hit [m].

        Returns:
            (R,) range [m]; 0 for an origin inside a cylinder.
        """
        origin = np.asarray(origin, dtype=np.float64)
        out = np.full(origin.shape[0], float(max_range))
        if self.count == 0:
            return out
        o = origin[:, None, :2] - self.center[None]  # (R, M, 2)
        d = np.asarray(direction, dtype=np.float64)[:, None, :2]
        a = np.sum(d * d, axis=-1)
        b = np.sum(o * d, axis=-1)
        c = np.sum(o * o, axis=-1) - self.radius[None] ** 2
        disc = b * b - a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            s = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
        hit = (disc >= 0.0) & (a > 1e-12) & (s >= 0.0)
        s = np.where(c <= 0.0, 0.0, np.where(hit, s, np.inf))
        return np.minimum(out, s.min(axis=1))


def _power_for_mean(u: Array, target: float) -> float:
    """Exponent p with mean(u**p) = target for u in [0, 1] (bisection on log p)."""
    lo, hi = -8.0, 8.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if np.mean(u ** np.exp(mid)) > target:
            lo = mid
        else:
            hi = mid
    return float(np.exp(0.5 * (lo + hi)))


def procedural_seabed(cfg: TerrainConfig) -> Bathymetry:
    """The seeded procedural seabed of ``cfg`` (min, max and mean depth exact).

    Args:
        cfg: terrain configuration (size, resolution, depth range and mean, correlation length,
            seed).

    Returns:
        :class:`Bathymetry` with origin (0, 0) and spacing as close to ``cfg.resolution`` as the
        extent allows.
    """
    from scipy.ndimage import gaussian_filter

    nx = int(round(cfg.size_n / cfg.resolution)) + 1
    ny = int(round(cfg.size_e / cfg.resolution)) + 1
    rng = np.random.default_rng(cfg.seed)
    noise = rng.standard_normal((nx, ny))
    field = gaussian_filter(noise, sigma=cfg.correlation_length / cfg.resolution, mode="reflect")
    u = (field - field.min()) / (field.max() - field.min())
    frac = (cfg.depth_mean - cfg.depth_min) / (cfg.depth_max - cfg.depth_min)
    p = _power_for_mean(u, frac)
    depth = cfg.depth_min + (cfg.depth_max - cfg.depth_min) * u**p
    return Bathymetry(depth=depth, x0=0.0, y0=0.0, dx=cfg.size_n / (nx - 1),
                      dy=cfg.size_e / (ny - 1))


def _pick(ds: object, names: tuple[str, ...], path: str, what: str) -> str:
    for n in names:
        if n in ds.variables:  # type: ignore[attr-defined]
            return n
    raise DataFileError(path, f"no {what} variable (looked for {', '.join(names)})")


def load_gebco(
    path: str | Path,
    lon_range: tuple[float, float],
    lat_range: tuple[float, float],
    size: tuple[float, float] | None = None,
    depth_range: tuple[float, float] | None = None,
) -> Bathymetry:
    """Load a GEBCO netCDF grid, crop it, project it to local metres.

    Args:
        path: netCDF file with ``elevation`` (lat, lon) [m, positive up] and ``lat``/``lon``
            coordinates [deg] (``z``, ``latitude``, ``longitude`` accepted).
        lon_range: (west, east) crop [deg E], inclusive.
        lat_range: (south, north) crop [deg N], inclusive.
        size: (north, east) extent to stretch the crop to [m]; None keeps true metres.
        depth_range: (min, max) depths to rescale linearly to [m]; None keeps GEBCO depths.

    Returns:
        :class:`Bathymetry` with node [0, 0] at the crop's south-west node, origin (0, 0).

    Raises:
        DataFileError: missing or unreadable file, missing variables, a crop with fewer than
            2 x 2 nodes, or non-finite depths in the crop.
    """
    import xarray as xr

    p = str(path)
    if not Path(p).is_file():
        raise DataFileError(p, "GEBCO file not found")
    ds = None
    errors = []
    for engine in ("h5netcdf", "scipy"):
        try:
            ds = xr.open_dataset(p, engine=engine)
            break
        except Exception as exc:  # any reader failure means "not readable"
            why = str(exc).splitlines()[0][:120] if str(exc) else ""
            errors.append(f"{engine}: {type(exc).__name__} {why}".strip())
    if ds is None:
        raise DataFileError(p, f"not a readable netCDF file ({'; '.join(errors)})")
    with ds:
        ev = _pick(ds, ("elevation", "z", "Band1"), p, "elevation")
        la = _pick(ds, ("lat", "latitude", "y"), p, "latitude")
        lo = _pick(ds, ("lon", "longitude", "x"), p, "longitude")
        lat = np.asarray(ds[la].values, dtype=np.float64)
        lon = np.asarray(ds[lo].values, dtype=np.float64)
        elev = ds[ev]
        if elev.ndim != 2 or set(elev.dims) != {ds[la].dims[0], ds[lo].dims[0]}:
            raise DataFileError(p, f"variable {ev!r} must be 2-D over ({la}, {lo})")
        elev = np.asarray(elev.transpose(ds[la].dims[0], ds[lo].dims[0]).values, dtype=np.float64)
    mi = (lat >= lat_range[0]) & (lat <= lat_range[1])
    mj = (lon >= lon_range[0]) & (lon <= lon_range[1])
    if mi.sum() < 2 or mj.sum() < 2:
        raise DataFileError(
            p, f"crop lon {lon_range} lat {lat_range} holds {int(mj.sum())} x {int(mi.sum())} "
            f"nodes; need at least 2 x 2 (file covers lon {lon.min():.4f}..{lon.max():.4f}, "
            f"lat {lat.min():.4f}..{lat.max():.4f})",
        )
    lat_c, lon_c = lat[mi], lon[mj]
    sub = elev[np.ix_(mi, mj)]
    oi, oj = np.argsort(lat_c), np.argsort(lon_c)
    lat_c, lon_c, sub = lat_c[oi], lon_c[oj], sub[np.ix_(oi, oj)]
    if not np.all(np.isfinite(sub)):
        raise DataFileError(p, f"variable {ev!r} has non-finite values in the crop")
    depth = np.maximum(-sub, 0.0)
    dlat = float(np.mean(np.diff(lat_c)))
    dlon = float(np.mean(np.diff(lon_c)))
    dx = np.deg2rad(dlat) * EARTH_RADIUS
    dy = np.deg2rad(dlon) * EARTH_RADIUS * np.cos(np.deg2rad(lat_c.mean()))
    if size is not None:
        dx = size[0] / (depth.shape[0] - 1)
        dy = size[1] / (depth.shape[1] - 1)
    if depth_range is not None:
        lo_d, hi_d = float(depth.min()), float(depth.max())
        span = hi_d - lo_d
        u = (depth - lo_d) / span if span > 0 else np.zeros_like(depth)
        depth = depth_range[0] + (depth_range[1] - depth_range[0]) * u
    return Bathymetry(depth=depth, x0=0.0, y0=0.0, dx=float(dx), dy=float(dy))


def make_bathymetry(cfg: TerrainConfig) -> Bathymetry:
    """Build the seabed that ``cfg`` describes."""
    if cfg.kind == "flat":
        nx = int(round(cfg.size_n / cfg.resolution)) + 1
        ny = int(round(cfg.size_e / cfg.resolution)) + 1
        return Bathymetry(depth=np.full((nx, ny), cfg.flat_depth), x0=0.0, y0=0.0,
                          dx=cfg.size_n / (nx - 1), dy=cfg.size_e / (ny - 1))
    if cfg.kind == "gebco":
        assert cfg.gebco_path is not None  # checked by the config validator
        return load_gebco(
            cfg.gebco_path, (cfg.lon_min, cfg.lon_max), (cfg.lat_min, cfg.lat_max),
            size=(cfg.size_n, cfg.size_e) if cfg.stretch else None,
            depth_range=(cfg.depth_min, cfg.depth_max) if cfg.rescale else None,
        )
    return procedural_seabed(cfg)


def make_obstacles(cfgs: list[CylinderConfig] | tuple[CylinderConfig, ...]) -> Cylinders:
    """Cylinders from their configs (an empty list gives no obstacles)."""
    center = np.array([[c.north, c.east] for c in cfgs], dtype=np.float64).reshape(-1, 2)
    radius = np.array([c.radius for c in cfgs], dtype=np.float64)
    return Cylinders(center=center, radius=radius)
