"""Hostile and odd input files: each is refused with one clear error naming the problem
(ValueError from Python, exit status 2 and one line from the CLI), never a traceback,
a huge allocation or a silent wrong answer."""

from __future__ import annotations

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")

from hfao import io  # noqa: E402


def _field(rows=40, cols=50, seed=5):
    return (np.random.default_rng(seed).random((rows, cols)) * 10).astype(np.float32)


def _geotiff(path, z, transform, crs="EPSG:32633"):
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype=z.dtype, crs=crs, transform=transform) as ds:  # fmt: skip
        ds.write(z[None])
    return path


def _one_line_error(result, *words):
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hfao: error: "), result.output
    assert "Traceback" not in result.output
    for word in words:
        assert word in lines[0], lines[0]


@pytest.mark.parametrize("flip", ["rows", "columns", "both"])
def test_a_geotiff_stored_south_up_or_east_to_west_is_read_north_up(run, tmp_path, flip):
    # A positive y pixel size (xarray's ascending latitudes) puts row 0 south, a
    # negative x one column 0 east: both were refused. Read as stored, north and
    # south (or east and west) swap: mirrored shadows and bent normals. They are
    # read the other way round and written north-up, with the same georeference.
    z = _field(60, 70)
    north_up = rasterio.Affine(10, 0, 500000, 0, -10, 5000000)
    _geotiff(tmp_path / "north.tif", z, north_up)
    stored, transform = z, north_up
    if flip in ("rows", "both"):
        stored = stored[::-1]
        transform = rasterio.Affine(transform.a, 0, transform.c, 0, 10, 5000000 - 600)
    if flip in ("columns", "both"):
        stored = stored[:, ::-1]
        transform = rasterio.Affine(-10, 0, 500000 + 700, 0, transform.e, transform.f)
    _geotiff(tmp_path / "odd.tif", np.ascontiguousarray(stored), transform)
    got, meta = io.read_height_field(tmp_path / "odd.tif")
    np.testing.assert_array_equal(got, z)
    assert meta["transform"] == north_up
    args = ("--quantity", "shadow", "--sun-azimuth-deg", "120", "--sun-elevation-deg", "10")
    for name in ("north", "odd"):
        result = run("compute", f"{name}.tif", "-o", f"{name}_s.tif", *args, "-q")
        assert result.exit_code == 0, result.output
    pytest.importorskip("dask")  # streamed: windows read from the file's other end
    result = run("compute", "odd.tif", "-o", "odd_streamed.tif", *args, "--chunks", "64",
                 "--max-distance", "150", "-q")  # fmt: skip
    assert result.exit_code == 0, result.output
    result = run("compute", "north.tif", "-o", "north_r.tif", *args, "--max-distance", "150",
                 "-q")  # fmt: skip
    assert result.exit_code == 0, result.output
    for a, b in (("north_s", "odd_s"), ("north_r", "odd_streamed")):
        with rasterio.open(tmp_path / f"{a}.tif") as x, rasterio.open(tmp_path / f"{b}.tif") as y:
            assert y.transform == north_up and y.crs == x.crs
            np.testing.assert_array_equal(y.read(1), x.read(1))
    info = run("info", "odd.tif")
    assert info.exit_code == 0 and "read north-up" in info.output


def _npy_header(shape, descr="<f4") -> bytes:
    """A version 1.0 .npy header claiming `shape` of `descr`."""
    text = str({"descr": descr, "fortran_order": False, "shape": tuple(shape)})
    text += " " * ((64 - (10 + len(text) + 1) % 64) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text.encode()


@pytest.mark.parametrize("shape", [(10**6, 10**6), (3000, 3000)])
def test_an_npy_header_claiming_more_than_the_file_holds_is_truncated(run, tmp_path, shape):
    # 10^6 x 10^6 float32 claimed, 4 kB stored: numpy tried to allocate 3.6 TiB first
    # (a MemoryError traceback from info and compute).
    path = tmp_path / "lie.npy"
    path.write_bytes(_npy_header(shape) + bytes(4096))
    with pytest.raises(ValueError, match="truncated") as err:
        io.read_height_field(path)
    assert str(err.value).startswith(f"{path}: ")
    _one_line_error(run("info", path), "truncated")
    _one_line_error(run("compute", path, "-o", "o.npy", "-q"), "truncated")
    pytest.importorskip("dask")  # streamed
    _one_line_error(run("compute", path, "-o", "o.npy", "--chunks", "256", "-q"), "truncated")
    assert not (tmp_path / "o.npy").exists()


def test_an_npz_archive_named_npy_is_refused_in_one_line(run, tmp_path):
    # The in-memory run asked raster_shape for its size, which took the NpzFile that
    # np.load gives for it for an array: AttributeError 'NpzFile' has no 'shape'.
    path = tmp_path / "dem.npy"
    with open(path, "wb") as file:
        np.savez(file, z=_field())
    _one_line_error(run("compute", path, "-o", "o.npy", "-q"), ".npz archive")
    _one_line_error(run("info", path), ".npz archive")


def _sparse_geotiff(path, side):
    """A side x side float32 GeoTIFF of a few kB: no tile is written (SPARSE_OK)."""
    with rasterio.open(path, "w", driver="GTiff", width=side, height=side, count=1,
                       dtype="float32", tiled=True, blockxsize=512, blockysize=512,
                       SPARSE_OK="TRUE", crs="EPSG:32633",
                       transform=rasterio.Affine(1, 0, 500000, 0, -1, 5000000)):  # fmt: skip
        pass
    return path


def test_info_of_a_raster_larger_than_memory_reads_no_cells(run, tmp_path, monkeypatch):
    # info read every cell into memory for its height range and nodata count: a
    # 30000^2 file took 8.6 GB and 30 s, a 10^6^2 one ended in a MemoryError traceback.
    from hfao import _geotiff, _stream

    path = _sparse_geotiff(tmp_path / "big.tif", 2000)
    monkeypatch.setattr(_stream, "available_memory", lambda: 2**20)  # 1 MiB free

    def no_reading(*args, **kwargs):
        raise AssertionError("info read the cells")

    monkeypatch.setattr(_geotiff, "read", no_reading)
    monkeypatch.setitem(io.READERS, ".tif", no_reading)
    monkeypatch.setattr(_geotiff.WindowReader, "__getitem__", no_reading)
    pytest.importorskip("dask")  # too large for memory: opened in chunks
    result = run("info", path)
    assert result.exit_code == 0, result.output
    assert "2000 x 2000 cells" in result.output
    assert "not read" in result.output
    result = run("info", path, "--json")
    assert result.exit_code == 0, result.output
    import json

    summary = json.loads(result.output)
    assert summary["rows"] == 2000 and summary["heights"] is None
    assert summary["nodata_cells"] is None


def test_a_file_too_large_to_read_into_memory_is_one_line(run, tmp_path, monkeypatch):
    # Reading a raster whole (preview, view, compute --in-memory) raised numpy's
    # MemoryError out of the CLI as a traceback.
    path = _sparse_geotiff(tmp_path / "big.tif", 600)

    def too_large(path):
        raise MemoryError("Unable to allocate 3.64 TiB for an array")

    monkeypatch.setitem(io.READERS, ".tif", too_large)
    for args in (("preview", path, "-o", "p.png"), ("compute", path, "-o", "o.npy", "-q")):
        result = run(*args)
        assert result.exit_code == 1, result.output
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and "too large to read into memory" in lines[0], result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.tif"]


def test_a_streamed_run_refuses_implausibly_large_heights_as_in_memory(run, tmp_path):
    # 3e38 everywhere (an undeclared float32 nodata fill): refused in memory, but the
    # streamed run's blocks checked only infinities and slopes, and wrote a result.
    path = tmp_path / "fill.npy"
    np.save(path, np.full((40, 50), 3e38, np.float32))
    for chunks in ((), ("--chunks", "256")):
        if chunks:
            pytest.importorskip("dask")  # streamed
        result = run("compute", path, "-o", "o.npy", "-q", *chunks)
        _one_line_error(result, "implausibly large")
    assert not (tmp_path / "o.npy").exists()


def test_a_directory_named_like_a_geotiff_is_named_so_when_streamed(run, tmp_path):
    # In memory: "is a directory"; streamed, GDAL's "not recognized as being in a
    # supported file format" instead.
    (tmp_path / "dem.tif").mkdir()
    for chunks in ((), ("--chunks", "256")):
        if chunks:
            pytest.importorskip("dask")  # streamed
        _one_line_error(run("compute", tmp_path / "dem.tif", "-o", "o.npy", *chunks),
                        "is a directory")  # fmt: skip


@pytest.mark.parametrize("dtype", ["int64", "uint64"])
def test_64_bit_integer_geotiffs_are_read_as_npy_files_are(run, tmp_path, dtype):
    # "band type int64 is not a real number type", where an int64 .npy is read.
    z = (_field() * 100).astype(dtype)
    path = _geotiff(tmp_path / "dem.tif", z, rasterio.Affine(10, 0, 500000, 0, -10, 5000000))
    heights, meta = io.read_height_field(path)
    np.testing.assert_array_equal(heights, z.astype(np.float32))
    assert meta["source_dtype"] == dtype
    want = run("compute", path, "-o", "a.npy", "-q", "--directions", "8")
    assert want.exit_code == 0, want.output
    pytest.importorskip("dask")  # streamed
    streamed = run("compute", path, "-o", "b.npy", "-q", "--directions", "8", "--chunks", "256",
                   "--max-distance", "100")  # fmt: skip
    assert streamed.exit_code == 0, streamed.output
