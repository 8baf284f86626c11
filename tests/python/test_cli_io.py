"""`hfao compute`, `info` and `preview` on real files: georeference through, several
quantities, --json, --co, one-line errors that leave no output."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")

from io_files import HEIGHTMAP, MINNESOTA, SRTM  # noqa: E402

import hfao  # noqa: E402
from hfao import _geo, cli, io  # noqa: E402


def test_compute_geotiff_keeps_georeference_and_matches_python(run, tmp_path):
    result = run("compute", "-i", MINNESOTA, "-o", "svf.tif", "--quantity", "svf",
                 "--directions", 8)  # fmt: skip
    assert result.exit_code == 0, result.output
    z, meta = io.read_height_field(MINNESOTA)
    with rasterio.open(tmp_path / "svf.tif") as ds:
        assert ds.crs == meta["crs"] and ds.transform == meta["transform"]
        np.testing.assert_array_equal(ds.read(1), hfao.sky_view_factor(z, directions=8))


def test_several_quantities_write_one_file_each_and_json_lists_them(run, tmp_path):
    result = run("compute", SRTM, "-o", "out.tif", "--quantity", "svf,ao",
                 "--quantity", "openness", "--directions", 8, "--json", "-q")  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert [o["path"] for o in summary["outputs"]] == ["out_svf.tif", "out_ao.tif",
                                                       "out_openness.tif"]  # fmt: skip
    assert summary["geographic"] and summary["crs"] == "EPSG:4326"
    assert summary["cell_size"]["strips"] >= 2 and summary["nodata_cells"] > 2000
    assert set(summary["seconds"]) == {"read", "compute", "write", "total"}
    z, meta = io.read_height_field(SRTM)
    want = _geo.compute_on_grid(hfao.compute, z, ("ao",), crs=meta["crs"],
                                transform=meta["transform"], directions=8)["ao"]  # fmt: skip
    with rasterio.open(tmp_path / "out_ao.tif") as ds:
        np.testing.assert_array_equal(ds.read(1), want)


def test_cell_size_overrides_the_transform(run, tmp_path):
    assert run("compute", MINNESOTA, "-o", "a.npy", "--cell-size", "2,3", "--directions", 8,
               "-q").exit_code == 0  # fmt: skip
    z, _ = io.read_height_field(MINNESOTA)
    want = hfao.sky_view_factor(z, cell_size=(2, 3), directions=8)
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), want)


def test_heightmap_png_to_png_with_z_scale(run, tmp_path):
    result = run("compute", HEIGHTMAP, "-o", "ao.png", "--quantity", "ao", "--cell-size", 10,
                 "--z-scale", 3000 / 65535, "--directions", 8, "--co", "NBITS=8")  # fmt: skip
    assert result.exit_code == 0, result.output
    z, _ = io.read_height_field(HEIGHTMAP)
    ao = hfao.ambient_occlusion(z, cell_size=10, z_scale=3000 / 65535, directions=8)
    codes, meta = io.read_height_field(tmp_path / "ao.png")
    assert meta["bits"] == 8
    np.testing.assert_array_equal(codes, np.rint(np.clip(ao.astype(np.float64), 0, 1) * 255))


def test_no_crs_with_degree_like_cells_needs_cell_size(run, tmp_path):
    z, meta = io.read_height_field(SRTM)
    with rasterio.open(tmp_path / "nocrs.tif", "w", driver="GTiff", width=z.shape[1],
                       height=z.shape[0], count=1, dtype="float32",
                       transform=meta["transform"]) as ds:  # fmt: skip
        ds.write(z, 1)
    result = run("compute", "nocrs.tif", "-o", "x.tif", "--directions", 4)
    assert result.exit_code == 2 and "look like degrees" in result.output
    assert "--cell-size" in result.output.splitlines()[-1]
    assert not (tmp_path / "x.tif").exists()
    assert run("compute", "nocrs.tif", "-o", "x.tif", "--directions", 4, "--cell-size", "64,93",
               "-q").exit_code == 0  # fmt: skip


def test_info_reports_what_compute_assumes(run):
    with rasterio.open(SRTM) as ds:  # the file's own account, not hfao's reader
        rows, cols = ds.height, ds.width
        voids = int((ds.read(1) == ds.nodata).sum())
    assert voids > 0
    result = run("info", SRTM)
    assert result.exit_code == 0, result.output
    assert "EPSG:4326" in result.output and "geographic" in result.output
    assert f"{cols} x {rows} cells" in result.output
    assert f"{voids} cells" in result.output and "MiB" in result.output
    summary = json.loads(run("info", SRTM, "--json").output)
    z, meta = io.read_height_field(SRTM)
    dx, dy = _geo.cell_sizes(meta["crs"], meta["transform"], z.shape[0])
    assert summary["cell_size"]["dx"] == [dx.min(), dx.max()]
    assert summary["rows"] == rows and summary["cols"] == cols
    assert summary["nodata_cells"] == voids
    assert summary["transform"] == list(meta["transform"])[:6]


def test_preview_draws_a_picture_with_bars(run, tmp_path):
    result = run("preview", SRTM, "-o", "p.png", "--directions", 8, "--shadows")
    assert result.exit_code == 0, result.output
    from PIL import Image

    image = Image.open(tmp_path / "p.png")
    z, meta = io.read_height_field(SRTM)
    rows, cols = z.shape
    dx, dy = _geo.cell_sizes(meta["crs"], meta["transform"], rows)
    grow = -(-320 // cols)  # small fields are drawn at whole pixels a cell, >= 320 wide
    # Square pixels: the geographic cells are taller (in metres) than wide.
    map_rows = grow * round(rows * dy[rows // 2] / dx[rows // 2])
    assert image.mode == "RGB" and image.width == grow * cols
    assert image.height > map_rows > grow * rows  # + colour bar


def test_progress_bar_follows_compute(monkeypatch):
    seen = []

    class FakeBar:
        def __init__(self, **kwargs):
            self.n, self.total = 0, None

        def update(self, k):
            self.n += k
            seen.append((self.n, self.total))

        def close(self):
            pass

    tqdm = pytest.importorskip("tqdm")
    monkeypatch.setattr(tqdm, "tqdm", FakeBar)
    with cli._ProgressBar(True, "svf") as bar:
        hfao.compute(np.zeros((8, 8)), ("svf",), directions=4, progress=bar)
    assert seen[-1] == (4, 4)


BAD_FILES = {
    "text.tif": lambda p: p.write_text("not a tiff"),
    "rgb.png": lambda p: (
        __import__("PIL.Image").Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(p)
    ),
    "truncated.tif": lambda p: p.write_bytes(SRTM.read_bytes()[:20000]),
    "empty.r16": lambda p: p.write_bytes(b""),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_input_files_are_one_line_errors_and_write_nothing(run, tmp_path, name):
    BAD_FILES[name](tmp_path / name)
    result = run("compute", "-i", name, "-o", "out.tif")
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"hfao: error: {name}:"), result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_output_format_that_cannot_hold_the_quantity_fails_before_computing(run, tmp_path):
    shutil.copy(MINNESOTA, tmp_path / "dem.tif")
    result = run("compute", "dem.tif", "-o", "h.png", "--quantity", "horizon")
    assert result.exit_code == 2 and "one band" in result.output
    assert not (tmp_path / "h.png").exists()


def test_existing_output_is_refused_without_overwrite(run, tmp_path):
    (tmp_path / "out_svf.tif").write_bytes(b"keep")
    result = run("compute", MINNESOTA, "-o", "out.tif", "--quantity", "svf,ao")
    assert result.exit_code == 2 and "out_svf.tif" in result.output
    assert (tmp_path / "out_svf.tif").read_bytes() == b"keep"
    assert not (tmp_path / "out_ao.tif").exists()


@pytest.mark.parametrize("command", ["compute", "info", "preview", "demo"])
def test_every_command_has_help(run, command):
    result = run(command, "--help")
    assert result.exit_code == 0 and "Usage:" in result.output


def test_max_distance_and_boundary_reach_the_computation(run, tmp_path):
    z, meta = io.read_height_field(MINNESOTA)
    result = run("compute", "-i", MINNESOTA, "-o", "svf10.tif", "--quantity", "svf",
                 "--directions", 8, "--max-distance", 10, "--boundary", "reflect",
                 "--json", "-q")  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["max_distance"] == 10 and summary["boundary"] == "reflect"
    dx = abs(meta["transform"].a)
    want = hfao.sky_view_factor(
        z, directions=8, max_distance=10, boundary="reflect", cell_size=(dx, dx)
    )
    with rasterio.open(tmp_path / "svf10.tif") as ds:
        np.testing.assert_array_equal(ds.read(1), want)
        assert not np.array_equal(ds.read(1), hfao.sky_view_factor(z, directions=8))


@pytest.mark.parametrize(("bad", "words"), [
    (["--max-distance", "0"], ["'--max-distance'", "0.0 is not in the range x>0.0"]),
    (["--max-distance", "-5"], ["'--max-distance'", "-5.0 is not in the range x>0.0"]),
    (["--boundary", "periodic"], ["'--boundary'", "'periodic' is not one of", "'wrap'"]),
])  # fmt: skip
def test_bad_radius_or_boundary_is_a_usage_error(run, tmp_path, bad, words):
    result = run("compute", "-i", MINNESOTA, "-o", "x.tif", *bad)
    assert result.exit_code == 2 and "Traceback" not in result.output
    # Exit 2 alone is any usage error (a missing input gives it too): the one line
    # names the option and its value.
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hfao: error:"), result.output
    assert all(w in lines[0] for w in words), lines[0]
    assert not (tmp_path / "x.tif").exists()


@pytest.mark.parametrize("stream", [False, True])
def test_nodata_option_marks_cells_of_a_file_that_declares_none(run, tmp_path, stream):
    pytest.importorskip("dask") if stream else None
    z = (np.arange(150 * 140, dtype=np.float32).reshape(150, 140) % 37) / 4
    z[70:74, 60:65] = -9999.0  # an undeclared void, across a tile seam when streamed
    np.save(tmp_path / "dem.npy", z)
    extra = ("--chunks", 64, "--max-distance", 5) if stream else ()
    result = run("compute", "-i", "dem.npy", "-o", "svf.npy", "--quantity", "svf",
                 "--directions", 8, "--nodata", -9999, "--json", "-q", *extra)  # fmt: skip
    assert result.exit_code == 0, result.output
    svf = np.load(tmp_path / "svf.npy", allow_pickle=False)
    void = z == -9999.0
    assert np.isnan(svf[void]).all() and np.isfinite(svf[~void]).all()
    want = z.copy()
    want[void] = np.nan
    kw = dict(directions=8, max_distance=5.0 if stream else None, backend="cpu")
    np.testing.assert_allclose(svf, hfao.sky_view_factor(want, **kw), atol=1e-6)
    info = run("info", "dem.npy", "--nodata", -9999, "--cell-size", 1)
    assert "20 cells" in info.output, info.output


@pytest.mark.parametrize("dtype", ["int16", "float32"])
@pytest.mark.parametrize("stream", [False, True])
def test_an_undeclared_common_void_value_is_warned_of_streamed_too(run, tmp_path, stream, dtype):
    # Streamed, the -32768 voids of a raw SRTM tile were silently taken as pits.
    pytest.importorskip("dask") if stream else None
    z = (np.arange(150 * 140).reshape(150, 140) % 37).astype(dtype)
    z[70:74, 60:65] = -32768
    np.save(tmp_path / "dem.npy", z)
    extra = ("--chunks", 64, "--max-distance", 5) if stream else ()
    result = run("compute", "-i", "dem.npy", "-o", "svf.npy", "--quantity", "svf",
                 "--directions", 4, "-q", *extra)  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "20 cells are -32768, a common nodata value" in result.output, result.output
    assert "pass --nodata -32768" in result.output


def test_nodata_that_cannot_occur_in_integer_cells_is_refused(run, tmp_path):
    from PIL import Image

    Image.fromarray(np.zeros((8, 8), np.uint16)).save(tmp_path / "h.png")
    result = run("compute", "-i", "h.png", "-o", "ao.npy", "--nodata", 0.5)
    assert result.exit_code == 2 and "--nodata" in result.output
