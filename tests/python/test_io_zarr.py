"""Zarr stores in and out, from the CLI and from hfao.io, in memory and streamed: one
variable per quantity, the CRS and transform kept, written whole or not at all."""

from __future__ import annotations

import numpy as np
import pytest

zarr = pytest.importorskip("zarr")
xr = pytest.importorskip("xarray")
pytest.importorskip("rioxarray")
da = pytest.importorskip("dask.array")
pytestmark = [  # rioxarray's Affine product; zarr's note on the user's own to_zarr
    pytest.mark.filterwarnings("ignore::PendingDeprecationWarning"),
    pytest.mark.filterwarnings("ignore:Consolidated metadata"),
]

from io_files import MINNESOTA, SLOVENIA, SRTM  # noqa: E402

import hfao  # noqa: E402
from hfao import _zarr, io  # noqa: E402

#: Streamed radius-limited tiles reproduce the in-memory result to float rounding.
EXACT = 1e-6
NAMES = ("svf", "horizon", "bent_normals")


def _store_names(tmp_path) -> list:
    return sorted(p.name for p in tmp_path.iterdir())


def test_a_store_holds_every_quantity_on_the_inputs_grid(run, tmp_path):
    result = run("compute", MINNESOTA, "-o", "out.zarr", "--quantity", "svf,horizon,bent-normals",
                 "--directions", 8, "--max-distance", 10, "-q")  # fmt: skip
    assert result.exit_code == 0, result.output
    z, meta = io.read_height_field(MINNESOTA)
    want = hfao.compute(z, NAMES, directions=8, max_distance=10.0)
    ds = xr.open_zarr(tmp_path / "out.zarr")  # plain xarray: no decode_coords needed
    assert sorted(ds.data_vars) == sorted(NAMES)
    for name in NAMES:
        np.testing.assert_array_equal(ds[name].values, want[name], err_msg=name)
        assert ds[name].rio.crs == meta["crs"]
    assert ds.rio.transform() == meta["transform"]
    assert ds["horizon"].dims == ("azimuth", "y", "x") and ds["svf"].attrs["units"] == "1"
    assert list(ds["component"].values) == ["east", "north", "up"]
    major = int(zarr.__version__.split(".")[0])
    assert zarr.open_group(tmp_path / "out.zarr", mode="r").metadata.zarr_format == min(major, 3)
    assert _store_names(tmp_path) == ["out.zarr"]  # no temporary directory left


@pytest.mark.parametrize("source", [SLOVENIA, SRTM])  # NaN holes; geographic int16 with voids
def test_a_streamed_store_equals_the_in_memory_one(run, tmp_path, source):
    common = ("--quantity", "svf,horizon,bent-normals", "--directions", 4, "--max-distance",
              400 if source == SRTM else 12, "-q")  # fmt: skip
    assert run("compute", source, "-o", "mem.zarr", *common).exit_code == 0
    result = run("compute", source, "-o", "st.zarr", *common, "--chunks", 64)
    assert result.exit_code == 0, result.output
    mem, st = xr.open_zarr(tmp_path / "mem.zarr"), xr.open_zarr(tmp_path / "st.zarr")
    for name in NAMES:
        np.testing.assert_allclose(st[name].values, mem[name].values, rtol=0, atol=EXACT)
        assert st[name].rio.crs == mem[name].rio.crs
    assert st["svf"].encoding["chunks"] == (64, 64)  # stored as the tiles were computed
    assert st["horizon"].encoding["chunks"] == (1, 64, 64)
    assert st.rio.transform() == mem.rio.transform()
    assert not list(tmp_path.glob(".*"))


def _dem_store(path, source=SRTM):
    """`source` as a user's Zarr store: rioxarray's int16 band, nodata declared."""
    rioxarray = pytest.importorskip("rioxarray")
    band = rioxarray.open_rasterio(source).squeeze("band", drop=True)
    band.to_dataset(name="elevation").to_zarr(path)


def test_a_zarr_input_gives_the_geotiff_inputs_result(run, tmp_path):
    _dem_store(tmp_path / "dem.zarr")
    common = ("--directions", 8, "--max-distance", 400, "-q")
    assert run("compute", SRTM, "-o", "want.npy", *common).exit_code == 0
    assert run("compute", "dem.zarr", "-o", "got.npy", *common).exit_code == 0
    want = np.load(tmp_path / "want.npy")
    assert np.isnan(want).sum() > 2000  # the voids came through as NaN
    np.testing.assert_array_equal(np.load(tmp_path / "got.npy"), want)
    result = run("compute", "dem.zarr", "-o", "st.tif", *common, "--chunks", 64, "--json")
    assert result.exit_code == 0, result.output
    import rasterio

    with rasterio.open(tmp_path / "st.tif") as ds, rasterio.open(SRTM) as src:
        np.testing.assert_allclose(ds.read(1), want, rtol=0, atol=EXACT)
        assert ds.crs == src.crs and ds.transform == src.transform


def test_a_zarr_input_is_read_lazily(tmp_path):
    _dem_store(tmp_path / "dem.zarr")
    z, meta = io.open_chunked(tmp_path / "dem.zarr", 64)
    assert isinstance(z, da.Array) and z.chunks[0][0] == 64 and meta["nodata_count"] is None
    assert meta["variable"] == "elevation" and meta["crs"].to_epsg() == 4326
    full, full_meta = io.read_height_field(tmp_path / "dem.zarr")
    np.testing.assert_array_equal(z.compute(), full)
    assert full_meta["transform"] == io.read_height_field(SRTM)[1]["transform"]


def test_a_bare_array_or_a_chosen_variable_is_the_height_field(run, tmp_path):
    z, _ = io.read_height_field(MINNESOTA)
    zarr.open_array(tmp_path / "bare.zarr", mode="w", shape=z.shape, chunks=(32, 32),
                    dtype="f4")[...] = z  # fmt: skip
    assert run("compute", "bare.zarr", "-o", "svf.npy", "--directions", 8, "-q").exit_code == 0
    np.testing.assert_array_equal(np.load(tmp_path / "svf.npy"),
                                  hfao.sky_view_factor(z, directions=8))  # fmt: skip
    two = xr.Dataset({"dtm": (("y", "x"), z), "dsm": (("y", "x"), z + 1)})
    two.to_zarr(tmp_path / "two.zarr")
    result = run("compute", "two.zarr", "-o", "a.npy")
    assert result.exit_code == 2 and "(dsm, dtm)" in result.output and "--variable" in result.output
    assert run("compute", "two.zarr", "--variable", "dsm", "-o", "a.npy", "--directions", 8,
               "-q").exit_code == 0  # fmt: skip
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), np.load(tmp_path / "svf.npy"))
    wrong = run("compute", "two.zarr", "--variable", "dem", "-o", "b.npy")
    assert wrong.exit_code == 2 and "no variable 'dem'" in wrong.output
    # The input's error first, though the output exists too (it named the output).
    wrong = run("compute", "two.zarr", "--variable", "dem", "-o", "a.npy")
    assert wrong.exit_code == 2 and "no variable 'dem'" in wrong.output, wrong.output
    not_zarr = run("compute", MINNESOTA, "--variable", "dem", "-o", "b.npy")
    assert not_zarr.exit_code == 2 and "only to Zarr" in not_zarr.output


def test_an_existing_store_is_replaced_only_with_overwrite(run, tmp_path):
    args = ("compute", MINNESOTA, "-o", "out.zarr", "--directions", 4, "-q")
    assert run(*args).exit_code == 0
    before = xr.open_zarr(tmp_path / "out.zarr")["svf"].values
    refused = run(*args[:-2], 8)
    assert refused.exit_code == 2 and "already exists (use --overwrite" in refused.output
    np.testing.assert_array_equal(xr.open_zarr(tmp_path / "out.zarr")["svf"].values, before)
    assert run(*args[:-2], 8, "--overwrite", "-q").exit_code == 0
    after = xr.open_zarr(tmp_path / "out.zarr")["svf"].values
    assert not np.array_equal(after, before)
    np.testing.assert_array_equal(after, hfao.sky_view_factor(io.read_height_field(MINNESOTA)[0],
                                                              directions=8))  # fmt: skip
    (tmp_path / "keep.zarr").mkdir()
    (tmp_path / "keep.zarr" / "notes.txt").write_text("mine")
    kept = run("compute", MINNESOTA, "-o", "keep.zarr", "--overwrite")
    assert kept.exit_code == 2 and "not a Zarr store" in kept.output
    assert (tmp_path / "keep.zarr" / "notes.txt").read_text() == "mine"
    assert _store_names(tmp_path) == ["keep.zarr", "out.zarr"]


def test_a_run_that_fails_after_opening_the_store_leaves_nothing(run, tmp_path, monkeypatch):
    z = np.zeros((256, 256), np.float32)
    z[200, 200] = np.inf  # found only when its tile is computed, mid-run
    np.save(tmp_path / "dem.npy", z)
    opened = []
    create = _zarr.create
    monkeypatch.setattr(_zarr, "create", lambda path, *a: opened.append(path) or create(path, *a))
    result = run("compute", "dem.npy", "-o", "out.zarr", "--quantity", "svf,ao", "--chunks", 64,
                 "--max-distance", 5, "--directions", 4, "-q")  # fmt: skip
    assert result.exit_code == 2 and "infinite" in result.output
    assert opened and opened[0].name.startswith(".out.zarr.")  # a temporary store was written
    assert _store_names(tmp_path) == ["dem.npy"]


def test_python_writes_dask_and_numpy_results_and_reads_them_back(tmp_path):
    z, meta = io.read_height_field(SLOVENIA)
    # Uneven blocks: their edges fall inside the stored (30, 40) chunks, shared by two.
    chunks = ((30, 50, 16), (40, 16, 40))
    lazy = hfao.compute(da.from_array(z, chunks=chunks), ("svf", "ao"), directions=4,
                        max_distance=8.0)  # fmt: skip
    assert lazy["svf"].chunks == chunks
    io.write_arrays(tmp_path / "lazy.zarr", lazy, meta=io.write_meta(meta), threads=4)
    assert xr.open_zarr(tmp_path / "lazy.zarr")["svf"].encoding["chunks"] == (30, 40)
    want = hfao.compute(z, ("svf", "ao"), directions=4, max_distance=8.0)
    for name in want:
        got, got_meta = io.read_height_field(tmp_path / "lazy.zarr", variable=name)
        np.testing.assert_allclose(got, want[name], rtol=0, atol=EXACT)
        assert got_meta["crs"] == meta["crs"] and got_meta["transform"] == meta["transform"]
    svf = hfao.sky_view_factor(hfao.open(SLOVENIA), directions=4, max_distance=8.0)
    hfao.save(svf, tmp_path / "svf.zarr")
    back = hfao.open(tmp_path / "svf.zarr")
    np.testing.assert_array_equal(back.values, want["svf"])
    assert back.rio.crs == meta["crs"]


def test_without_zarr_the_cli_says_what_to_install(run, monkeypatch):
    import importlib.util

    find_spec = importlib.util.find_spec

    def without_zarr(name, *args):
        return None if name == "zarr" else find_spec(name, *args)

    monkeypatch.setattr(importlib.util, "find_spec", without_zarr)
    result = run("compute", MINNESOTA, "-o", "out.zarr")
    assert result.exit_code == 2
    assert "Zarr output needs the zarr package: pip install 'hfao[zarr]'" in result.output


def test_a_streamed_store_is_not_built_from_whole_field_arrays(tmp_path):
    # A streamed .zarr output took about six times the raster's size in memory more
    # than a .npy one (a 4096² svf: 150 MB more): the store's grid was set up on a
    # broadcast zero field that rioxarray's (deep) copies, one per CRS, transform
    # and nodata written, turned into full float32 arrays.
    import tracemalloc

    _, meta = io.read_height_field(SLOVENIA)
    assert meta["crs"] is not None and meta["transform"] is not None
    shape = (1024, 1024)
    values = da.fromfunction(lambda i, j: (i * 3 + j) % 17, shape=shape, chunks=128,
                             dtype=np.float32)  # fmt: skip
    meta = io.write_meta(meta)
    io.write_arrays(tmp_path / "warm.zarr", {"svf": values[:128, :128]}, meta=meta)  # imports
    tracemalloc.start()
    try:
        io.write_arrays(tmp_path / "svf.zarr", {"svf": values}, meta=meta, threads=1)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # Under half of one whole-field float32 array (4 MiB; the bug made six): a few
    # 64 KiB blocks and the libraries' bookkeeping (0.9-1.1 MiB, by the install).
    assert peak < 4 * shape[0] * shape[1] / 2, peak
    got, got_meta = io.read_height_field(tmp_path / "svf.zarr", variable="svf")
    np.testing.assert_array_equal(got, values.compute())
    assert got_meta["crs"] == meta["crs"]
