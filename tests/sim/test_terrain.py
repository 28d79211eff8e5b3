"""Bathymetry lookup, the procedural seabed, the GEBCO loader and cylinders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from auvlab.errors import DataFileError
from auvlab.sim.terrain import (
    EARTH_RADIUS,
    TRACKING_TERRAIN,
    Bathymetry,
    CylinderConfig,
    TerrainConfig,
    load_gebco,
    make_bathymetry,
    make_obstacles,
)


def _grid() -> Bathymetry:
    rng = np.random.default_rng(0)
    return Bathymetry(depth=rng.uniform(30, 60, (6, 5)), x0=-10.0, y0=5.0, dx=2.0, dy=3.0)


def test_exact_at_nodes() -> None:
    b = _grid()
    i, j = np.meshgrid(np.arange(6), np.arange(5), indexing="ij")
    xy = np.stack([b.x0 + i * b.dx, b.y0 + j * b.dy], axis=-1)
    assert np.array_equal(b.depth_at(xy), b.depth)


def test_bilinear_between_nodes() -> None:
    b = _grid()
    d = b.depth
    tx, ty = 0.3, 0.8
    xy = np.array([[b.x0 + (2 + tx) * b.dx, b.y0 + (1 + ty) * b.dy]])
    expected = ((1 - tx) * (1 - ty) * d[2, 1] + tx * (1 - ty) * d[3, 1]
                + (1 - tx) * ty * d[2, 2] + tx * ty * d[3, 2])
    assert b.depth_at(xy)[0] == pytest.approx(expected, rel=1e-14)
    # linear along an edge
    s = np.linspace(0, 1, 11)
    xy = np.column_stack([b.x0 + (1 + s) * b.dx, np.full(11, b.y0 + 2 * b.dy)])
    assert np.allclose(b.depth_at(xy), (1 - s) * d[1, 2] + s * d[2, 2], rtol=1e-14)


def test_gradient_matches_finite_difference_and_clamp() -> None:
    b = _grid()
    rng = np.random.default_rng(1)
    xy = np.column_stack([rng.uniform(-9.5, -0.5, 50), rng.uniform(5.5, 16.5, 50)])
    h = 1e-6
    fd = np.stack([(b.depth_at(xy + [h, 0]) - b.depth_at(xy - [h, 0])) / (2 * h),
                   (b.depth_at(xy + [0, h]) - b.depth_at(xy - [0, h])) / (2 * h)], axis=-1)
    assert np.allclose(b.gradient(xy), fd, atol=1e-6)
    out = np.array([[-100.0, 8.0], [5.0, 100.0]])
    assert np.allclose(b.depth_at(out), [b.depth_at(np.array([[-10.0, 8.0]]))[0],
                                         b.depth_at(np.array([[0.0, 17.0]]))[0]])
    g = b.gradient(out)
    assert g[0, 0] == 0.0 and g[1, 1] == 0.0


def test_procedural_defaults_match_facts() -> None:
    b = make_bathymetry(TerrainConfig())
    assert b.extent == (0.0, 200.0, 0.0, 200.0)
    assert b.depth.min() == pytest.approx(39.3) and b.depth.max() == pytest.approx(58.2)
    assert b.mean_depth == pytest.approx(45.8, abs=1e-6)
    gx, gy = np.gradient(b.depth, b.dx, b.dy)
    assert np.hypot(gx, gy).max() < 1.0  # smooth slopes
    again = make_bathymetry(TerrainConfig())
    assert np.array_equal(b.depth, again.depth)
    other = make_bathymetry(TerrainConfig(seed=1))
    assert not np.allclose(b.depth, other.depth)


def test_tracking_area() -> None:
    b = make_bathymetry(TRACKING_TERRAIN)
    assert b.extent == (0.0, 350.0, 0.0, 300.0)
    assert 40.0 - 1e-9 <= b.depth.min() and b.depth.max() <= 55.0 + 1e-9


def test_flat() -> None:
    b = make_bathymetry(TerrainConfig(kind="flat", flat_depth=33.0))
    assert np.all(b.depth_at(np.array([[3.0, 4.0], [150.0, 20.0]])) == 33.0)


def test_config_errors() -> None:
    with pytest.raises(ValueError):
        TerrainConfig(depth_min=50.0, depth_max=40.0)
    with pytest.raises(ValueError):
        TerrainConfig(kind="gebco")
    with pytest.raises(ValueError):
        TerrainConfig(depth_mean=70.0)


def _has_h5py() -> bool:
    try:
        import h5py  # noqa: F401
    except ImportError:
        return False
    return True


def _write_gebco(path: Path, engine: str = "scipy", names=("elevation", "lat", "lon")) -> None:
    import xarray as xr

    lat = np.arange(28.0, 29.0001, 0.125)
    lon = np.arange(123.0, 124.0001, 0.25)
    elev = -(40.0 + 10.0 * (lat[:, None] - 28.0) + 4.0 * (lon[None, :] - 123.0))
    elev[0, 0] = 5.0  # one land node
    ev, la, lo = names
    ds = xr.Dataset({ev: ((la, lo), elev)}, coords={la: lat, lo: lon})
    ds.to_netcdf(path, engine=engine)


def _engine(engine: str) -> str:
    if engine == "h5netcdf":  # netCDF-4 (what GEBCO ships) needs h5py under h5netcdf
        pytest.importorskip("h5py")
    return engine


@pytest.mark.parametrize("engine", ["h5netcdf", "scipy"])
def test_gebco_round_trip(tmp_path: Path, engine: str) -> None:
    engine = _engine(engine)
    p = tmp_path / "gebco.nc"
    _write_gebco(p, engine)
    b = load_gebco(p, (123.0, 124.0), (28.0, 29.0))
    assert b.shape == (9, 5)
    lat = np.arange(28.0, 29.0001, 0.125)
    lon = np.arange(123.0, 124.0001, 0.25)
    expect = 40.0 + 10.0 * (lat[:, None] - 28.0) + 4.0 * (lon[None, :] - 123.0)
    expect[0, 0] = 0.0  # land clipped to depth 0
    assert np.allclose(b.depth, expect)
    assert b.dx == pytest.approx(np.deg2rad(0.125) * EARTH_RADIUS)
    assert b.dy == pytest.approx(np.deg2rad(0.25) * EARTH_RADIUS * np.cos(np.deg2rad(28.5)))
    # crop + stretch + rescale
    c = load_gebco(p, (123.2, 124.0), (28.3, 28.8), size=(200.0, 200.0), depth_range=(39.0, 60.0))
    assert c.shape == (4, 4) and c.extent == (0.0, 200.0, 0.0, 200.0)
    assert c.depth.min() == pytest.approx(39.0) and c.depth.max() == pytest.approx(60.0)
    # through the config
    cfg = TerrainConfig(kind="gebco", gebco_path=str(p), depth_min=39.0, depth_max=60.0)
    d = make_bathymetry(cfg)
    assert d.extent == (0.0, 200.0, 0.0, 200.0) and d.depth.max() == pytest.approx(60.0)


def test_gebco_alternative_names_and_descending_lat(tmp_path: Path) -> None:
    import xarray as xr

    p = tmp_path / "alt.nc"
    engine = "h5netcdf" if _has_h5py() else "scipy"
    lat = np.array([29.0, 28.5, 28.0])
    lon = np.array([123.0, 123.5, 124.0])
    elev = -np.arange(9.0).reshape(3, 3) - 40.0
    xr.Dataset({"z": (("latitude", "longitude"), elev)},
               coords={"latitude": lat, "longitude": lon}).to_netcdf(p, engine=engine)
    b = load_gebco(p, (123.0, 124.0), (28.0, 29.0))
    assert np.allclose(b.depth, -elev[::-1])


def test_gebco_errors(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="not found"):
        load_gebco(tmp_path / "missing.nc", (0, 1), (0, 1))
    bad = tmp_path / "bad.nc"
    bad.write_text("this is not netCDF")
    with pytest.raises(DataFileError, match="not a readable netCDF"):
        load_gebco(bad, (0, 1), (0, 1))
    nov = tmp_path / "novar.nc"
    _write_gebco(nov, names=("depthzz", "lat", "lon"))
    with pytest.raises(DataFileError, match="elevation"):
        load_gebco(nov, (123.0, 124.0), (28.0, 29.0))
    ok = tmp_path / "ok.nc"
    _write_gebco(ok)
    with pytest.raises(DataFileError, match="crop"):
        load_gebco(ok, (10.0, 11.0), (28.0, 29.0))
    with pytest.raises(DataFileError, match="2 x 2"):
        load_gebco(ok, (123.1, 123.3), (28.0, 29.0))


def test_cylinders_distance_and_rays() -> None:
    obs = make_obstacles([CylinderConfig(north=50.0, east=0.0, radius=5.0),
                          CylinderConfig(north=0.0, east=30.0, radius=2.0)])
    d = obs.distance(np.array([[0.0, 0.0, 10.0], [50.0, 1.0, 3.0]]))
    assert np.allclose(d, [[45.0, 28.0], [-4.0, np.hypot(50, 29) - 2.0]])
    o = np.zeros((3, 3))
    dirs = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    r = obs.ray_range(o, dirs, 100.0)
    assert np.allclose(r, [45.0, 28.0, 100.0])
    tilted = np.array([[np.cos(0.5), 0.0, np.sin(0.5)]])  # range is along the slanted ray
    assert obs.ray_range(o[:1], tilted, 100.0)[0] == pytest.approx(45.0 / np.cos(0.5))
    assert make_obstacles([]).ray_range(o, dirs, 7.0).tolist() == [7.0] * 3
