"""Every file format round-trips its values, georeference and nodata; bad files fail
with one clear error and leave no output."""

from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")

from io_files import HEIGHTMAP, MINNESOTA, SLOVENIA, SRTM  # noqa: E402

from hfao import io  # noqa: E402


def test_geotiff_reads_crs_transform_and_nodata_as_nan():
    z, meta = io.read_height_field(SRTM)
    with rasterio.open(SRTM) as ds:
        raw = ds.read(1)
        assert meta["crs"] == ds.crs and meta["transform"] == ds.transform
    assert z.dtype == np.float32 and meta["nodata"] == -32768
    void = raw == -32768
    assert void.sum() > 1000 and meta["nodata_count"] == void.sum()
    np.testing.assert_array_equal(np.isnan(z), void)
    np.testing.assert_array_equal(z[~void], raw[~void].astype(np.float32))
    assert meta["cell_size"] == (abs(ds.transform.a), abs(ds.transform.e))


@pytest.mark.parametrize("nodata", [-3.4028230607370965e38, -32768.0, -9999.0])
def test_declared_nodata_values_become_nan(tmp_path, nodata):
    z, meta = io.read_height_field(MINNESOTA)
    assert meta["nodata"] == pytest.approx(-3.4028230607370965e38)
    holes = np.zeros(z.shape, bool)
    holes[5, 7] = holes[30, 40] = holes[63, 0] = True
    data = np.where(holes, np.float32(nodata), z).astype(np.float32)
    path = tmp_path / "holes.tif"
    profile = dict(driver="GTiff", width=64, height=64, count=1, dtype="float32",
                   crs=meta["crs"], transform=meta["transform"], nodata=nodata)  # fmt: skip
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(data, 1)
    back, m = io.read_height_field(path)
    np.testing.assert_array_equal(np.isnan(back), holes)
    assert m["nodata_count"] == 3
    np.testing.assert_array_equal(back[~holes], z[~holes])


def test_geotiff_output_keeps_georeference_values_and_nan(tmp_path):
    z, meta = io.read_height_field(SLOVENIA)
    assert np.isnan(z).sum() == 3
    out = tmp_path / "svf.tif"
    io.write_array(out, z, meta=io.write_meta(meta, quantity="svf"))
    with rasterio.open(out) as ds:
        assert ds.crs == meta["crs"] and ds.transform == meta["transform"]
        assert ds.dtypes == ("float32",) and math.isnan(ds.nodata)
        assert ds.descriptions == ("svf",)
        assert ds.block_shapes[0] == (512, 512) or ds.block_shapes[0][0] >= z.shape[0]
        back = ds.read(1)
    np.testing.assert_array_equal(back, z)  # NaN where NaN, bit-exact elsewhere
    assert [p.name for p in tmp_path.iterdir()] == ["svf.tif"]


def test_multiband_outputs_name_their_bands(tmp_path):
    normals = np.random.default_rng(0).normal(size=(20, 30, 3)).astype(np.float32)
    io.write_array(tmp_path / "n.tif", normals, meta=io.write_meta(quantity="bent_normals"))
    horizon = np.random.default_rng(1).normal(size=(4, 20, 30)).astype(np.float32)
    io.write_array(tmp_path / "h.tif", horizon, meta=io.write_meta(quantity="horizon"))
    with rasterio.open(tmp_path / "n.tif") as ds:
        assert ds.descriptions == ("bent_normal_east", "bent_normal_north", "bent_normal_up")
        np.testing.assert_array_equal(np.moveaxis(ds.read(), 0, -1), normals)
    with rasterio.open(tmp_path / "h.tif") as ds:
        assert ds.count == 4 and ds.descriptions[1] == "horizon_azimuth_90_deg"
        np.testing.assert_array_equal(ds.read(), horizon)


def test_large_geotiff_output_is_a_tiled_cog_with_overviews(tmp_path):
    z = np.random.default_rng(2).normal(size=(1100, 600)).astype(np.float32)
    io.write_array(tmp_path / "big.tif", z, meta=io.write_meta(quantity="ao"))
    with rasterio.open(tmp_path / "big.tif") as ds:
        assert ds.block_shapes[0] == (512, 512)
        assert ds.overviews(1) == [2, 4]  # until an overview fits one 512 block
        assert ds.compression.name.upper() in ("ZSTD", "DEFLATE")
        # GDAL reads LAYOUT=COG from the file's own structure (the COG driver's and
        # GTiff's COPY_SRC_OVERVIEWS alike); a tiled GeoTIFF whose overviews were added
        # after its data has no LAYOUT at all, which .get("LAYOUT", "COG") let pass.
        assert ds.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        np.testing.assert_array_equal(ds.read(1), z)


def test_creation_options_reach_gdal(tmp_path):
    z = np.ones((40, 40), np.float32)
    meta = io.write_meta(quantity="svf", creation_options={"compress": "LZW"})
    io.write_array(tmp_path / "lzw.tif", z, meta=meta)
    with rasterio.open(tmp_path / "lzw.tif") as ds:
        assert ds.compression.name.upper() == "LZW"


@pytest.mark.skipif(shutil.which("gdalinfo") is None, reason="gdalinfo (gdal-bin) not installed")
def test_gdalinfo_shows_the_input_crs_and_geotransform(tmp_path):
    z, meta = io.read_height_field(SRTM)
    out = tmp_path / "out.tif"
    io.write_array(out, z, meta=io.write_meta(meta, quantity="svf"))

    def info(path):
        return subprocess.run(["gdalinfo", str(path)], capture_output=True, text=True, check=True)

    got, want = info(out).stdout, info(SRTM).stdout
    for line in want.splitlines():
        if line.startswith(("Origin =", "Pixel Size =")) or 'ID["EPSG"' in line:
            assert line in got.splitlines(), line
    assert 'ID["EPSG",4326]' in got and "LAYOUT=COG" in got and "NoData Value=nan" in got


def test_png_heightmap_reads_16_bit_values_as_stored():
    z, meta = io.read_height_field(HEIGHTMAP)
    from PIL import Image

    assert z.dtype == np.uint16 and meta["bits"] == 16 and meta["cell_size"] is None
    np.testing.assert_array_equal(z, np.array(Image.open(HEIGHTMAP)))
    assert z.max() > 30000  # real 16-bit data, not 8-bit scaled


@pytest.mark.parametrize("ext, bits", [(".png", 16), (".png", 8), (".r16", 16), (".raw", 16)])
def test_integer_outputs_map_the_fixed_range_not_the_data_range(tmp_path, ext, bits):
    # svf over 0.25..0.75 only: a per-file stretch would use the full range.
    svf = np.linspace(0.25, 0.75, 33 * 33).reshape(33, 33).astype(np.float32)
    svf[0, 0] = np.nan
    options = {"NBITS": str(bits)} if ext == ".png" else None
    path = tmp_path / f"svf{ext}"
    io.write_array(path, svf, meta=io.write_meta(quantity="svf", creation_options=options))
    codes, meta = io.read_height_field(path)
    top = 2**bits - 1
    assert codes.dtype == (np.uint16 if bits == 16 else np.uint8) and codes.shape == (33, 33)
    want = np.rint(np.nan_to_num(svf.astype(np.float64), nan=0.0) * top)
    np.testing.assert_array_equal(codes, want)
    assert codes.max() == round(0.75 * top) and codes[1:].min() == round(float(svf[1, 0]) * top)


@pytest.mark.parametrize("ext", [".png", ".r16"])
@pytest.mark.parametrize("quantity", ["openness", "negative_openness"])
def test_openness_maps_zero_to_pi(tmp_path, ext, quantity):
    assert io.VALUE_RANGES[quantity] == (0.0, math.pi)
    # 0, flat ground (pi/2: mid-grey, 32767.5 rounds to even) and pi, in float32 as
    # hfao returns them (float32 pi is above pi: clipped to the top).
    openness = np.tile(np.array([0.0, np.pi / 2, np.pi], np.float32), (3, 1))
    path = tmp_path / f"open{ext}"
    io.write_array(path, openness, meta=io.write_meta(quantity=quantity))
    codes, meta = io.read_height_field(path)
    assert codes.dtype == np.uint16 and meta["bits"] == 16
    np.testing.assert_array_equal(codes, np.tile([0, 32768, 65535], (3, 1)))


def test_bent_normals_go_to_an_8_bit_rgb_normal_map(tmp_path):
    from PIL import Image

    # code = 128 + 127 v per component: "up" (0, 0, 1) is (128, 128, 255) as (R, G, B),
    # and 0 is 128 exactly (no tie for rounding noise to decide).
    bent = np.zeros((4, 5, 3), np.float32)
    bent[..., 2] = 1.0
    bent[0, 0] = (1.0, 0.0, 0.0)  # east
    bent[0, 1] = (0.0, -1.0, 0.0)  # south
    path = tmp_path / "bent.png"
    meta = io.write_meta(quantity="bent_normals", creation_options={"NBITS": "8"})
    io.write_array(path, bent, meta=meta)
    with Image.open(path) as image:
        assert image.mode == "RGB"
        rgb = np.asarray(image)
    assert rgb.shape == (4, 5, 3)
    np.testing.assert_array_equal(rgb[1:], np.broadcast_to([128, 128, 255], (3, 5, 3)))
    assert tuple(rgb[0, 0]) == (255, 128, 128) and tuple(rgb[0, 1]) == (128, 1, 128)


def test_raw_is_little_endian_row_major(tmp_path):
    path = tmp_path / "h.r16"
    np.array([[1, 2], [3, 256]], "<u2").tofile(path)
    z, _ = io.read_height_field(path)
    np.testing.assert_array_equal(z, [[1, 2], [3, 256]])
    path8 = tmp_path / "h.raw"
    np.arange(9, dtype=np.uint8).tofile(path8)  # 9 bytes: a 3 x 3 8-bit raw
    z8, meta8 = io.read_height_field(path8)
    assert z8.shape == (3, 3) and meta8["bits"] == 8


def test_raw_output_must_be_square(tmp_path):
    with pytest.raises(ValueError, match="square"):
        io.write_array(tmp_path / "x.r16", np.zeros((5, 6)), meta=io.write_meta(quantity="svf"))
    assert not list(tmp_path.iterdir())


@pytest.mark.skipif(".exr" not in io.READERS, reason="OpenEXR not installed")
def test_exr_keeps_float32_exactly(tmp_path):
    z, _ = io.read_height_field(SLOVENIA)
    io.write_array(tmp_path / "z.exr", z)
    back, _ = io.read_height_field(tmp_path / "z.exr")
    np.testing.assert_array_equal(back, z)


def test_npy_keeps_float32_exactly(tmp_path):
    z, _ = io.read_height_field(SLOVENIA)
    io.write_array(tmp_path / "z.npy", z)
    np.testing.assert_array_equal(io.read_height_field(tmp_path / "z.npy")[0], z)


def _rgb_png(path):
    from PIL import Image

    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(path)


def _rgb_tif(path):
    with rasterio.open(path, "w", driver="GTiff", width=8, height=8, count=3, dtype="uint8") as ds:
        ds.write(np.zeros((3, 8, 8), np.uint8))


def _truncated_tif(path):
    shutil.copy(SRTM, path)
    with open(path, "r+b") as f:
        f.truncate(path.stat().st_size // 3)


def _zero_width_png(path):
    import struct
    import zlib

    def chunk(kind, data):
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", 0, 8, 8, 0, 0, 0, 0)
    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(b""))
        + chunk(b"IEND", b"")
    )
    path.write_bytes(png)


def _truncated_exr(path):
    io.write_array(path, np.arange(64 * 64, dtype=np.float32).reshape(64, 64))
    with open(path, "r+b") as f:
        f.truncate(path.stat().st_size // 2)


BAD_FILES = {
    "text.tif": (lambda p: p.write_text("elevation,x,y\n1,2,3\n"), "not a readable GeoTIFF"),
    "truncated.tif": (_truncated_tif, "truncated or corrupt"),
    "rgb.tif": (_rgb_tif, "3 bands"),
    "rgb.png": (_rgb_png, "3-band RGB image"),
    "zero.png": (_zero_width_png, "not a readable PNG"),
    "empty.tif": (lambda p: p.write_bytes(b""), "not a readable GeoTIFF"),
    "empty.png": (lambda p: p.write_bytes(b""), "not a readable PNG"),
    "empty.r16": (lambda p: p.write_bytes(b""), "the file is empty"),
    "odd.r16": (lambda p: p.write_bytes(b"\0" * 2 * 12), "square"),
    # Bytes Pillow takes for the start of another format: its ValueError had no path.
    "pgm_header.png": (lambda p: p.write_bytes(b"P5"), "not a readable PNG"),
}
if ".exr" in io.READERS:  # OpenEXR's ValueError for a cut-off file had no path
    BAD_FILES["truncated.exr"] = (_truncated_exr, "not a readable EXR")


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_files_raise_one_clear_value_error(tmp_path, name):
    make, words = BAD_FILES[name]
    path = tmp_path / name
    if name == "truncated.tif":
        path = tmp_path / "srtm_truncated.tif"
    make(path)
    with pytest.raises(ValueError) as err:
        io.read_height_field(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    # After the path (and without any path repeated in the cause): "png", "rgb" and
    # "empty" were found in the file names themselves.
    said = message[len(f"{path}: ") :].replace(str(path), "")
    assert words.lower() in said.lower(), message


@pytest.mark.parametrize("ext", [".tif", ".png", ".r16", ".npy"])
def test_a_writer_failing_midway_leaves_no_file(tmp_path, monkeypatch, ext):
    real = io.WRITERS[ext]

    def write_then_fail(path, array, meta):
        real.write(path, array, meta)  # the bytes are there, then something breaks
        raise OSError("disk full (simulated)")

    monkeypatch.setitem(io.WRITERS, ext, io.Writer(write_then_fail, real.check))
    with pytest.raises(OSError, match="simulated"):
        io.write_array(tmp_path / f"out{ext}", np.zeros((9, 9)), meta=io.write_meta(quantity="ao"))
    assert list(tmp_path.iterdir()) == []


def test_existing_output_is_kept_without_overwrite(tmp_path):
    path = tmp_path / "x.tif"
    path.write_bytes(b"keep")
    with pytest.raises(FileExistsError):
        io.write_array(path, np.zeros((4, 4)), meta=io.write_meta(quantity="svf"))
    assert path.read_bytes() == b"keep"
    io.write_array(path, np.zeros((4, 4)), overwrite=True, meta=io.write_meta(quantity="svf"))
    assert io.read_height_field(path)[0].shape == (4, 4)


def test_write_arrays_maps_each_quantitys_fixed_range_into_integer_formats(tmp_path):
    # write_arrays takes each array's quantity from its name, but not its value range:
    # io.write_arrays("svf.png", {"svf": svf}) failed with "a 16-bit file needs a
    # fixed value range", the bent normals' 8-bit map too.
    from PIL import Image

    svf = np.linspace(0.0, 1.0, 12, dtype=np.float32).reshape(3, 4)
    io.write_arrays(tmp_path / "svf.png", {"svf": svf})
    with Image.open(tmp_path / "svf.png") as image:
        codes = np.asarray(image)
    assert codes[0, 0] == 0 and codes[-1, -1] == 65535
    bent = np.zeros((3, 4, 3), np.float32)
    bent[..., 2] = 1.0
    io.write_arrays(tmp_path / "bn.png", {"bent_normals": bent})
    with Image.open(tmp_path / "bn.png") as image:
        assert (np.asarray(image) == (128, 128, 255)).all()
    # A range given in meta still wins.
    io.write_arrays(tmp_path / "half.png", {"svf": svf}, meta=io.write_meta(value_range=(0, 2)))
    with Image.open(tmp_path / "half.png") as image:
        assert np.asarray(image)[-1, -1] == 32768


@pytest.mark.parametrize("ext", [".tif", ".npy", ".zarr"])
def test_a_masked_arrays_masked_cells_are_written_as_nodata(tmp_path, ext):
    # Masked cells of an input are nodata; those of an array written were written as
    # the values under the mask, as if valid (a water mask over svf, say).
    if ext == ".zarr":
        pytest.importorskip("zarr")
        pytest.importorskip("xarray")
    import hfao

    svf = np.linspace(0.0, 1.0, 20, dtype=np.float32).reshape(4, 5)
    masked = np.ma.masked_less(svf, 0.5)
    hfao.save(masked, tmp_path / f"save{ext}", quantity="svf")
    io.write_array(tmp_path / f"array{ext}", masked, meta=io.write_meta(quantity="svf"))
    io.write_arrays(tmp_path / f"arrays{ext}", {"svf": masked})
    for name in ("save", "array", "arrays"):
        back, _ = io.read_height_field(tmp_path / f"{name}{ext}")
        np.testing.assert_array_equal(np.isnan(back), masked.mask, err_msg=name)
        np.testing.assert_array_equal(back[~masked.mask], svf[~masked.mask])


def test_write_meta_takes_the_clis_spelling_and_names_an_unknown_quantity(tmp_path):
    # write_meta(quantity="bent-normals") (the CLI's spelling, which compute and save
    # take) was no quantity it knew: the normal map was refused as "a PNG holds one
    # band, this has 4", and a misspelt name as wanting a value range.
    bent = np.zeros((4, 5, 3), np.float32)
    bent[..., 2] = 1.0
    io.write_array(tmp_path / "bn.png", bent, meta=io.write_meta(quantity="bent-normals"))
    assert io.write_meta(quantity="negative-openness")["value_range"] == (0.0, math.pi)
    with pytest.raises(ValueError, match="unknown quantity 'skyview'"):
        io.write_meta(quantity="skyview")
