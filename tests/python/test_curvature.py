"""The Earth's curvature (`earth_radius`): closed forms, the reference, tiles, input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_reference import LIMITS, assert_within, difference

import hfao
from hfao import _backends, _core

R = hfao.EARTH_RADIUS

#: A plateau H high for 10 rows, then a plain 180 rows long, 1 km cells: from the
#: cliff's top the plain's horizon dips by -sqrt(2 H / R) (tangent at sqrt(2 R H),
#: ~160 km) on a sphere, and lies at the field's edge on a flat field.
H, CELL = 2000.0, 1000.0
TOP = (9, 80)


def cliff() -> np.ndarray:
    z = np.zeros((190, 161), np.float32)
    z[: TOP[0] + 1] = H
    return z


def drop_from_top(t: float) -> float:
    """Elevation (rad) of the plain t away from the cliff's top, on the sphere."""
    return math.atan(-(H / t + t / (2 * R)))


@pytest.mark.parametrize("backend", ["cpu", "reference"])
def test_the_horizon_from_a_cliff_top_dips_as_on_a_sphere(backend):
    # Towards the plain (azimuths 157.5, 180, 202.5 degrees) the tangent point lies
    # within the field; along the plain's samples, a cell apart, the steepest falls
    # within 2e-7 rad of the tangent. Along the cliff (45 degrees off) the ray leaves
    # the field first, at its last sample. The minor axis runs along the cliff, so
    # the lines see what the texel's own rays see.
    directions = (7, 8, 9) if backend == "cpu" else (8,)
    if backend == "cpu":
        g = hfao.horizon_angles(cliff(), cell_size=CELL, directions=16, earth_radius=R)
        g = g[:, TOP[0], TOP[1]]
    else:  # the oracle itself, one azimuth (it marches every texel's ray)
        az = np.array([math.pi])
        g = np.zeros(16)
        g[8] = _core.horizon_reference(cliff(), CELL, CELL, az, 2, 0, math.inf, 0.0, R)[0][TOP]
    dip = math.atan(-math.sqrt(2 * H / R))
    for d in directions:
        assert abs(g[d] - dip) < 1e-6, (d, g[d], dip)
    if backend == "cpu":
        edge = 80 * CELL * math.sqrt(2)  # 45 degrees from south, to the last column
        for d in (6, 10):
            assert abs(g[d] - drop_from_top(edge)) < 1e-6, (d, g[d])
        assert (g[[0, 1, 2, 3, 4, 13, 14, 15]] == 0.0).all()  # the plateau's level
        # A flat field's horizon is the field's edge, 180 km off: far from the dip.
        flat = hfao.horizon_angles(cliff(), cell_size=CELL, directions=16)[8][TOP]
        assert abs(flat - math.atan(-H / (180 * CELL))) < 1e-6
        assert abs(flat - dip) > 0.01


@pytest.mark.parametrize("radius", [100e3, 170e3])
def test_under_a_radius_the_sphere_dips_to_the_radius(radius):
    # The windowed hull (R shorter than the lines): within 100 km the tangent point
    # is out of reach and the plain's last whole step before it is the steepest.
    g = hfao.horizon_angles(cliff(), cell_size=CELL, directions=16, earth_radius=R,
                            max_distance=radius)[:, TOP[0], TOP[1]]  # fmt: skip
    tangent = math.sqrt(2 * R * H)
    for d in (6, 7, 8, 9, 10):
        off = abs(2 * math.pi * d / 16 - math.pi)  # from south
        step = CELL / math.cos(off)
        edge = min(180, 80 / math.tan(off) if off else 180) * step  # the last sample
        reach = min(math.floor(radius / step + 1e-9) * step, edge)
        if reach > tangent:  # the samples about the tangent point: within 2e-7 rad
            want = math.atan(-math.sqrt(2 * H / R))
        else:
            want = drop_from_top(reach)
        assert abs(g[d] - want) < 1e-6, (radius, d, g[d], want)


#: A small planet (20 km) under the Rainier crop (~10 x 15 km): the far side of the
#: crop lies kilometres lower than on a flat field, and the sweep must still agree
#: with the reference as on a flat field.
PLANET = 20e3
QUANTITIES = ("svf", "openness", "horizon")


@pytest.fixture(scope="module")
def on_the_planet(crop):
    z, cell = crop("srtm_rainier_voids")
    kw = dict(cell_size=cell, directions=16, earth_radius=PLANET)
    return {b: hfao.compute(z, QUANTITIES, backend=b, **kw) for b in ("cpu", "reference")}


@pytest.mark.parametrize("quantity", QUANTITIES)
def test_a_small_planet_agrees_with_the_reference(crop, on_the_planet, quantity):
    # As close as on a flat field (test_reference's limits for the crop, D = 32;
    # measured the same: svf 8.6e-4 / 5.3e-3, horizon 2.4e-3 / 0.029 at D = 16); the
    # flat field's answer is 10-16 times as far off.
    z, cell = crop("srtm_rainier_voids")
    valid = np.isfinite(z)
    want = on_the_planet["reference"][quantity]
    diff = difference(quantity, on_the_planet["cpu"][quantity], want, valid)
    assert_within(diff, LIMITS[("srtm_rainier_voids", quantity)], quantity)
    flat = hfao.compute(z, (quantity,), cell_size=cell, directions=16)[quantity]
    assert difference(quantity, flat, want, valid).mean() > 5 * diff.mean()


def test_the_curvature_lowers_every_horizon_and_none_leaves_it_flat(crop):
    z, cell = crop("srtm_rainier_voids")
    flat = hfao.horizon_angles(z, cell_size=cell, directions=8)
    same = hfao.horizon_angles(z, cell_size=cell, directions=8, earth_radius=math.inf)
    np.testing.assert_array_equal(same, flat)
    bent = hfao.horizon_angles(z, cell_size=cell, directions=8, earth_radius=R)
    valid = np.isfinite(flat) & (flat > -np.pi / 2)
    assert (bent[valid] <= flat[valid] + 1e-6).all()
    # Rainier's summit over ~10 km: lowered by the order of d / 2R, 1e-3 rad.
    assert 1e-4 < (flat - bent)[valid].max() < 2e-3


@pytest.mark.parametrize("cell", [(1.0, 1.0), (1.0, 1.7)])
def test_a_tile_with_its_halo_reproduces_the_whole_sphere(crop, cell):
    # The hulls take the fall from the larger grid's middle column: a tile swept
    # with the whole field's lines holds the same values, bit for bit.
    z, _ = crop("slovenia_lidar")
    sweep = _backends.Sweep.uniform(16)
    options = dict(threads=0, near_field=4, max_distance=9.0, earth_radius=400.0)
    outputs = {"svf", "horizon"}
    whole = _backends.cpu(z, *cell, sweep, outputs, placement=(0, 0, 0, 0), **options)
    r0, r1, c0, c1, halo = 50, 101, 37, 120, 14
    part = np.ascontiguousarray(z[r0 - halo : r1 + halo, c0 - halo : c1 + halo])
    tile = _backends.cpu(part, *cell, sweep, outputs,
                         placement=(r0 - halo, c0 - halo, *z.shape), **options)  # fmt: skip
    inner = (slice(halo, halo + r1 - r0), slice(halo, halo + c1 - c0))
    np.testing.assert_array_equal(tile["svf"][inner], whole["svf"][r0:r1, c0:c1])
    np.testing.assert_array_equal(tile["horizon"][:, inner[0], inner[1]],
                                  whole["horizon"][:, r0:r1, c0:c1])  # fmt: skip
    flat = _backends.cpu(z, *cell, sweep, outputs, placement=(0, 0, 0, 0),
                         **{**options, "earth_radius": math.inf})  # fmt: skip
    assert np.abs(flat["horizon"] - whole["horizon"]).max() > 1e-3  # the sphere shows


def test_dask_tiles_on_a_sphere_equal_the_in_memory_result(crop):
    da = pytest.importorskip("dask.array")
    z, cell = crop("srtm_rainier_voids")
    kw = dict(cell_size=cell, directions=8, max_distance=3000.0, earth_radius=PLANET)
    want = hfao.compute(z, ("svf", "horizon"), **kw)
    got = hfao.compute(da.from_array(z, chunks=(70, 50)), ("svf", "horizon"), **kw)
    for q in want:
        np.testing.assert_array_equal(got[q].compute(scheduler="threads"), want[q], err_msg=q)


@pytest.mark.parametrize(
    ("bad", "error"),
    [(0, ValueError), (-6.4e6, ValueError), (float("nan"), ValueError), ("earth", TypeError)],
)
def test_earth_radius_must_be_a_positive_number(bad, error):
    with pytest.raises(error, match="earth_radius must be"):
        hfao.sky_view_factor(np.zeros((8, 8)), earth_radius=bad)


def test_the_cli_takes_the_earth_in_the_grids_units_and_records_it(run, tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import from_origin

    from hfao.cli import _earth_radius

    z = cliff()[::4, ::4].copy()
    for epsg, metres_per_unit in ((32610, 1.0), (2227, 1200 / 3937)):  # UTM; US survey feet
        crs = rasterio.crs.CRS.from_epsg(epsg)
        assert _earth_radius("earth", (crs, None, False, None, None)) == pytest.approx(
            R / metres_per_unit
        )
    assert _earth_radius(5e5, (None, None, False, None, None)) == 5e5
    path = tmp_path / "cliff.tif"
    profile = dict(driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                   dtype="float32", crs="EPSG:32610",
                   transform=from_origin(500000, 5200000, 4 * CELL, 4 * CELL))  # fmt: skip
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(z, 1)
    result = run("compute", path, "-o", "h.tif", "--quantity", "openness", "--earth-radius",
                 "earth", "--directions", "8", "-q")  # fmt: skip
    assert result.exit_code == 0, result.output
    with rasterio.open(tmp_path / "h.tif") as src:
        assert float(src.tags()["HFAO_EARTH_RADIUS"]) == R
        got = src.read(1)
    want = hfao.openness(z, cell_size=4 * CELL, directions=8, earth_radius=R)
    np.testing.assert_array_equal(got, want)
    bad = run("compute", path, "-o", "x.tif", "--earth-radius", "mars")
    assert bad.exit_code == 2 and "neither a radius nor 'earth'" in bad.output
    bad = run("compute", path, "-o", "x.tif", "--earth-radius", "-1")
    assert bad.exit_code == 2 and "not a positive radius" in bad.output


def test_info_says_how_far_the_earth_falls_across_a_large_field(run):
    pytest.importorskip("rasterio")
    from conftest import DATA

    srtm = run("info", DATA / "srtm_rainier_4326.tif")
    assert srtm.exit_code == 0, srtm.output
    # 240 x 340 cells of ~63.6 x 92.6 m: a 35 km diagonal, 96 m below the tangent.
    assert "curvature: over the field's diagonal (35 km) the Earth falls 96.1 m" in srtm.output
    lidar = run("info", DATA / "minnesota_lidar_26915.tif")  # 400 m: 1.3 cm
    assert lidar.exit_code == 0 and "curvature" not in lidar.output


def test_dask_without_a_radius_takes_the_sphere_near_and_far():
    # The near/far tiling (exact near each tile, a coarsened copy beyond), both
    # parts on the sphere: within the tiling's bound of the in-memory answer, which
    # the flat field's misses (measured: 1e-8 against 0.0066 mean for openness).
    da = pytest.importorskip("dask.array")
    from test_dask import MEAN_BOUND, P99_BOUND, fbm

    z = fbm(600, seed=2)
    kw = dict(directions=8, earth_radius=5000.0)
    want = hfao.compute(z, ("svf", "openness"), **kw)
    got = hfao.compute(da.from_array(z, chunks=200), ("svf", "openness"), **kw)
    flat = hfao.compute(z, ("openness",), directions=8)["openness"]
    for q in want:
        diff = np.abs(got[q].compute() - want[q])
        assert diff.mean() <= MEAN_BOUND and np.percentile(diff, 99) <= P99_BOUND, q
    assert np.abs(flat - want["openness"]).mean() > 2 * MEAN_BOUND
