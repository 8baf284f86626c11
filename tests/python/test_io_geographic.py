"""Geographic (EPSG:4326) grids get metres per row from the ellipsoid and give the
answer of the same terrain in a projected CRS."""

from __future__ import annotations

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")

from io_files import SHARED, SRTM  # noqa: E402

import hfao  # noqa: E402
from hfao import _geo, io  # noqa: E402


def test_row_cell_sizes_match_geodesic_distances():
    pyproj = pytest.importorskip("pyproj")
    geod = pyproj.Geod(ellps="WGS84")
    step = 3 / 3600
    for lat in (0.0, 30.0, 46.5, 70.0):
        dx, dy = _geo.row_cell_sizes([lat], step, step)
        along_parallel = geod.inv(0.0, lat, step, lat)[2]
        along_meridian = geod.inv(0.0, lat - step / 2, 0.0, lat + step / 2)[2]
        assert dx[0] == pytest.approx(along_parallel, rel=1e-6)
        assert dy[0] == pytest.approx(along_meridian, rel=1e-6)


def test_strips_keep_dx_within_the_tolerance_and_cover_every_row():
    lat = np.linspace(60.0, 50.0, 1201)
    dx, _ = _geo.row_cell_sizes(lat, 1 / 1200, 1 / 1200)
    plan = _geo.strips(dx)
    assert plan[0][0] == 0 and plan[-1][1] == len(dx) and len(plan) > 10
    for (_, b), (c, _) in zip(plan, plan[1:]):
        assert b == c
    for a, b in plan:
        assert dx[a:b].max() / dx[a:b].min() - 1 <= _geo.STRIP_TOLERANCE
        # Greedy: one more row would break the tolerance.
        if b < len(dx):
            assert dx[a : b + 1].max() / dx[a : b + 1].min() - 1 > _geo.STRIP_TOLERANCE


def test_each_strip_is_its_own_whole_field_computation():
    z = np.random.default_rng(3).normal(size=(60, 40)).cumsum(0).astype(np.float32)
    dx = np.linspace(50.0, 51.0, 60)  # 2 % over the rows: several strips
    dy = np.full(60, 90.0)
    out = _geo.compute_in_strips(hfao.compute, z, ("svf", "horizon"), dx, dy, directions=8)
    plan = _geo.strips(dx)
    assert len(plan) >= 4
    for a, b in plan:
        cell = (0.5 * (dx[a:b].min() + dx[a:b].max()), 90.0)
        whole = hfao.compute(z, ("svf", "horizon"), cell_size=cell, directions=8)
        np.testing.assert_array_equal(out["svf"][a:b], whole["svf"][a:b])
        np.testing.assert_array_equal(out["horizon"][:, a:b], whole["horizon"][:, a:b])


@pytest.mark.parametrize("earth_radius", [None, 2e5])  # flat; a small planet
@pytest.mark.parametrize("radius", [150.0, 1000.0])
def test_strips_under_a_radius_sweep_only_the_rows_it_reaches_with_the_same_values(
    radius, earth_radius
):
    # Each strip swept the whole field: a tall geographic grid (hundreds of strips)
    # took 100-250x one sweep even with a small radius.
    z = np.random.default_rng(5).normal(size=(90, 50)).cumsum(0).astype(np.float32) * 20
    dx = np.linspace(50.0, 51.5, 90)
    dy = np.full(90, 40.0)
    names = ("svf", "horizon", "bent_normals", "shadow")
    kw = dict(directions=8, max_distance=radius, sun_azimuth=2.5, sun_elevation=0.2,
              sun_radius=0.01, earth_radius=earth_radius)  # fmt: skip
    out = _geo.compute_in_strips(hfao.compute, z, names, dx, dy, **kw)
    plan = _geo.strips(dx)
    assert len(plan) >= 6
    for a, b in plan:
        cell = (0.5 * (dx[a:b].min() + dx[a:b].max()), 40.0)
        whole = hfao.compute(z, names, cell_size=cell, **kw)
        plan = hfao.api.radius_plan(names, cell_size=cell, **kw)
        lo, hi = hfao.api.rows_reached(plan, a, b, len(z))
        within = hfao.api.sweep_rows(z[lo:hi], plan, lo, z.shape, a, b)
        for name in names:
            rows = (slice(None), slice(a, b)) if name == "horizon" else (slice(a, b),)
            np.testing.assert_array_equal(out[name][rows], whole[name][rows], err_msg=name)
            np.testing.assert_array_equal(within[name], whole[name][rows], err_msg=name)


@pytest.mark.parametrize("earth_radius", [None, 2e5])
def test_strips_of_a_dask_field_under_a_radius_equal_the_in_memory_ones(earth_radius):
    # Streamed, each strip computed its tiles whole (5.4 s against 0.85 s in memory
    # for 216 strips); now each reads its window of rows, the same values.
    da = pytest.importorskip("dask.array")
    z = np.random.default_rng(6).normal(size=(90, 50)).cumsum(0).astype(np.float32) * 20
    z[10:14, 5:40] = np.nan  # a strip's window may be nodata in part
    dx, dy = np.linspace(50.0, 51.5, 90), np.full(90, 40.0)
    names = ("svf", "horizon", "bent_normals")
    kw = dict(directions=8, max_distance=300.0, earth_radius=earth_radius)
    want = _geo.compute_in_strips(hfao.compute, z, names, dx, dy, **kw)
    lazy = da.from_array(z, chunks=(32, 25))
    got = _geo.compute_in_strips(hfao.compute, lazy, names, dx, dy, **kw)
    for name in names:
        assert hasattr(got[name], "dask"), name
        rows = 1 if name == "horizon" else 0
        assert got[name].chunks[rows : rows + 2] == lazy.chunks, name
        np.testing.assert_array_equal(got[name].compute(), want[name], err_msg=name)


def test_rows_are_swept_apart_only_under_a_radius_on_an_open_boundary():
    for kw in (dict(), dict(max_distance=5.0, boundary="wrap"), dict(max_distance=np.inf)):
        assert hfao.api.radius_plan(("svf",), **kw) is None, kw
    assert hfao.api.radius_plan(("svf",), max_distance=5.0) is not None


def _utm_agreement(path, resolution, directions=32):
    """Mean |svf(geographic) - svf(UTM, warped back)| over the central half, its mean
    bias, and the same for the wrong answer that takes dy for dx (square cells)."""
    from rasterio.transform import array_bounds
    from rasterio.warp import Resampling, calculate_default_transform, reproject

    z, meta = io.read_height_field(path)
    crs, tr = meta["crs"], meta["transform"]
    rows, cols = z.shape
    utm = "EPSG:32610"
    utm_tr, w, h = calculate_default_transform(
        crs, utm, cols, rows, *array_bounds(rows, cols, tr), resolution=resolution
    )

    def warp(src, src_tr, src_crs, shape, dst_tr, dst_crs):
        dst = np.full(shape, np.nan, np.float32)
        reproject(src, dst, src_transform=src_tr, src_crs=src_crs, dst_transform=dst_tr,
                  dst_crs=dst_crs, resampling=Resampling.bilinear, src_nodata=np.nan,
                  dst_nodata=np.nan)  # fmt: skip
        return dst

    z_utm = warp(z, tr, crs, (h, w), utm_tr, utm)
    svf_utm = hfao.sky_view_factor(z_utm, cell_size=resolution, directions=directions)
    svf_back = warp(svf_utm, utm_tr, utm, z.shape, tr, crs)
    geographic = _geo.compute_on_grid(
        hfao.compute, z, ("svf",), crs=crs, transform=tr, directions=directions
    )["svf"]
    dy = _geo.cell_sizes(crs, tr, rows)[1][rows // 2]
    square = hfao.sky_view_factor(z, cell_size=dy, directions=directions)
    centre = (slice(rows // 4, rows - rows // 4), slice(cols // 4, cols - cols // 4))
    stats = []
    for svf in (geographic, square):
        d = (svf - svf_back)[centre]
        d = d[np.isfinite(d)]
        stats.append((float(np.abs(d).mean()), float(d.mean())))
    return stats


def test_geographic_srtm_matches_the_same_terrain_in_utm():
    # Measured (2026-12, this crop, 45 m UTM, 32 directions): mean |diff| 0.0104, bias
    # -0.0005; taking degrees' dy for dx gives 0.0277 and +0.026. The per-texel
    # difference is mostly the two bilinear warps, the bias is the cell geometry.
    (abs_geo, bias_geo), (abs_square, bias_square) = _utm_agreement(SRTM, 45.0)
    assert abs_geo < 0.015 and abs(bias_geo) < 0.002
    assert abs_square > 2 * abs_geo and abs(bias_square) > 10 * abs(bias_geo)


FULL_SRTM = SHARED / "srtm3_N46W122_mt_rainier_voids.tif"


@pytest.mark.skipif(not FULL_SRTM.is_file(), reason=f"needs {FULL_SRTM} (the full SRTM tile)")
def test_full_srtm_tile_matches_utm():
    path = FULL_SRTM
    (abs_geo, bias_geo), (_, bias_square) = _utm_agreement(path, 60.0, directions=16)
    # Measured (60 m UTM, 16 directions): 0.0071, bias -0.0027; square cells +0.021.
    assert abs_geo < 0.015 and abs(bias_geo) < 0.004 and abs(bias_square) > 0.01


@pytest.mark.parametrize("cell", ["0.000833333", "0.0008333,0.0008333", "0.005"])
def test_a_cell_size_in_degrees_for_a_geographic_dem_is_refused(run, cell):
    # gdalinfo's pixel size is in degrees; --cell-size is in metres (mean SVF 0.18).
    result = run("compute", SRTM, "-o", "svf.npy", "--cell-size", cell)
    assert result.exit_code == 2, result.output
    assert "looks like degrees" in result.output and "leave --cell-size out" in result.output


def test_a_cell_size_in_metres_for_a_geographic_dem_is_taken(run):
    result = run("compute", SRTM, "-o", "svf.npy", "--cell-size", "30", "--directions", 4, "-q")
    assert result.exit_code == 0, result.output


def test_a_radius_under_one_cell_is_warned_about(run):
    result = run("compute", SRTM, "-o", "svf.npy", "--max-distance", "0.01", "--directions", 4)
    assert result.exit_code == 0, result.output
    assert "--max-distance 0.01 is under one cell" in result.output
