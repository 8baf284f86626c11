"""NetCDF DEMs (GEBCO, ETOPO, a climate model's orography) through GDAL's netCDF driver:
the same answer as the same grid as a GeoTIFF; a file of several variables needs
--variable."""

from __future__ import annotations

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")

from io_files import SRTM  # noqa: E402
from rasterio.drivers import raster_driver_extensions  # noqa: E402
from rasterio.shutil import copy  # noqa: E402

from hfao import io  # noqa: E402

pytestmark = pytest.mark.skipif(
    "netCDF" not in set(raster_driver_extensions().values()), reason="GDAL without netCDF"
)
ARGS = ("--quantity", "svf", "--directions", "8", "-q")


def _read(path):
    with rasterio.open(path) as ds:
        return ds.read(1), ds.transform, ds.crs


@pytest.fixture
def srtm_nc(tmp_path):
    path = tmp_path / "srtm.nc"
    copy(SRTM, path, driver="netCDF")
    return path


def test_a_netcdf_dem_gives_its_geotiffs_answer(run, tmp_path, srtm_nc):
    z, meta = io.read_height_field(srtm_nc)
    want, want_meta = io.read_height_field(SRTM)
    np.testing.assert_array_equal(z, want)
    # The grid from the file's lon/lat coordinates: the pixel size to 1e-14.
    assert meta["crs"] == want_meta["crs"]
    assert meta["transform"].almost_equals(want_meta["transform"], precision=1e-12)
    for source, out in ((SRTM, "tif.tif"), (srtm_nc, "nc.tif")):
        result = run("compute", source, "-o", out, *ARGS)
        assert result.exit_code == 0, result.output
    got, want = _read(tmp_path / "nc.tif"), _read(tmp_path / "tif.tif")
    np.testing.assert_allclose(got[0], want[0], atol=1e-6)  # cells 1e-14 apart in size
    assert got[2] == want[2] and got[1].almost_equals(want[1], precision=1e-12)
    pytest.importorskip("dask")  # streamed: a window of the variable at a time
    result = run("compute", srtm_nc, "-o", "nc_s.tif", *ARGS, "--chunks", "64",
                 "--max-distance", "2000")  # fmt: skip
    assert result.exit_code == 0, result.output
    result = run("compute", SRTM, "-o", "tif_r.tif", *ARGS, "--max-distance", "2000")
    assert result.exit_code == 0, result.output
    streamed, in_memory = _read(tmp_path / "nc_s.tif")[0], _read(tmp_path / "tif_r.tif")[0]
    np.testing.assert_allclose(streamed, in_memory, atol=1e-6)


def test_a_netcdf_file_of_several_variables_needs_one_named(run, tmp_path, srtm_nc):
    pytest.importorskip("scipy")  # xarray writes NetCDF 3 through scipy
    xr = pytest.importorskip("xarray")
    with xr.open_dataset(srtm_nc, engine="scipy") as ds:  # GDAL's own layout, plus one
        ds = ds.load()
    ds = ds.rename({name: "elevation" for name in ds.data_vars if ds[name].ndim == 2})
    ds["land"] = ds["elevation"] > 0
    ds["land"] = ds["land"].astype("int8")
    path = tmp_path / "two.nc"
    ds.to_netcdf(path, engine="scipy")
    with pytest.raises(ValueError, match=r"several variables \(.*elevation.*land|land.*elevation"):
        io.read_height_field(path)
    result = run("compute", path, "-o", "x.tif", *ARGS)
    assert result.exit_code == 2 and "--variable NAME" in result.output, result.output
    z, _ = io.read_height_field(path, variable="elevation")
    np.testing.assert_array_equal(z, io.read_height_field(srtm_nc)[0])
    import hfao

    opened = hfao.open(path, variable="elevation")  # as a DataArray, on its grid
    np.testing.assert_array_equal(opened.values, z)
    assert opened.rio.crs == io.read_height_field(srtm_nc)[1]["crs"]
    result = run("compute", path, "-o", "e.tif", *ARGS, "--variable", "elevation")
    assert result.exit_code == 0, result.output
    result = run("compute", path, "-o", "n.tif", *ARGS, "--variable", "height")
    assert result.exit_code == 2 and "no variable 'height'" in result.output, result.output


def test_a_variable_name_for_a_geotiff_is_refused(run):
    result = run("compute", SRTM, "-o", "x.tif", *ARGS, "--variable", "elevation")
    assert result.exit_code == 2 and "Zarr stores and NetCDF files" in result.output


def test_cf_latitude_longitude_without_a_grid_mapping_is_taken_on_wgs84(run, tmp_path):
    # GEBCO's and many models' files: lat/lon coordinates in degrees, no grid mapping.
    # GDAL gives no CRS, so the cells' size in metres was unknown ("give --cell-size").
    pytest.importorskip("scipy")
    xr = pytest.importorskip("xarray")
    z, meta = io.read_height_field(SRTM)
    t, (rows, cols) = meta["transform"], z.shape
    lat = t.f + t.e * (np.arange(rows) + 0.5)
    lon = t.c + t.a * (np.arange(cols) + 0.5)

    def cf(name, units):
        ds = xr.Dataset(
            {"elevation": (("lat", "lon"), z)},
            coords={
                "lat": ("lat", lat, {"units": units[0]}),
                "lon": ("lon", lon, {"units": units[1]}),
            },  # fmt: skip
        )
        ds.to_netcdf(tmp_path / name, engine="scipy")
        return tmp_path / name

    path = cf("cf.nc", ("degrees_north", "degrees_east"))
    got, got_meta = io.read_height_field(path)
    np.testing.assert_array_equal(got, z)
    assert got_meta["crs"].to_epsg() == 4326 and got_meta["crs_assumed"]
    assert got_meta["transform"].almost_equals(t, precision=1e-9)
    info = run("info", path)
    assert "EPSG:4326, geographic (assumed from the file's CF latitude/longitude" in info.output
    import json

    summary = json.loads(run("info", path, "--json").output)
    assert summary["crs_assumed"] == "CF latitude/longitude coordinates" and summary["geographic"]
    for source, out in ((SRTM, "tif.tif"), (path, "nc.tif")):
        result = run("compute", source, "-o", out, *ARGS)
        assert result.exit_code == 0, result.output
    np.testing.assert_allclose(_read(tmp_path / "nc.tif")[0], _read(tmp_path / "tif.tif")[0],
                               atol=1e-6)  # fmt: skip
    # Coordinates in other units (metres of some projection): no CRS is assumed.
    _, plain_meta = io.read_height_field(cf("plain.nc", ("m", "m")))
    assert plain_meta["crs"] is None
