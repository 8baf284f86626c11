"""The `hfao` command line: the demo, compute on .npy files, and one-line errors."""

from __future__ import annotations

import errno
import math

import numpy as np
import pytest

import hfao
from hfao import io, preview


def test_compute_writes_what_the_python_api_returns(run, tmp_path):
    z = np.random.default_rng(12).normal(size=(40, 50)).cumsum(0).astype(np.float32)
    np.save(tmp_path / "dem.npy", z)
    result = run(
        "compute",
        "dem.npy",
        "-o",
        "svf.npy",
        "--quantity",
        "svf",
        "--directions",
        16,
        "--cell-size",
        "2,3",
    )
    assert result.exit_code == 0, result.output
    want = hfao.sky_view_factor(z, directions=16, cell_size=(2.0, 3.0))
    np.testing.assert_array_equal(np.load(tmp_path / "svf.npy", allow_pickle=False), want)


def test_compute_refuses_to_overwrite_without_the_flag(run, tmp_path):
    np.save(tmp_path / "dem.npy", np.zeros((8, 8), np.float32))
    np.save(tmp_path / "out.npy", np.ones(3))
    result = run("compute", "-i", "dem.npy", "-o", "out.npy", "--quantity", "ao")
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        "hfao: error: out.npy: already exists (use --overwrite to replace it)"
    ], result.output
    assert np.load(tmp_path / "out.npy").shape == (3,)  # untouched
    assert (
        run(
            "compute", "-i", "dem.npy", "-o", "out.npy", "--quantity", "ao", "--overwrite"
        ).exit_code
        == 0
    )


@pytest.mark.parametrize(
    "args, word",
    [
        (["compute", "missing.npy", "-o", "x.npy"], "missing.npy"),
        (["compute", "dem.npy", "-o", "x.npy", "--directions", "0"], "directions"),
        (["compute", "dem.npy", "-o", "x.npy", "--quantity", "nonsense"], "nonsense"),
        (["compute", "dem.npy", "-o", "x.npy", "--cell-size", "-1"], "cell"),
        (["compute", "flat.npy", "-o", "x.npy"], "2-D"),
    ],
)
def test_bad_input_is_one_line_and_exit_status_2(run, tmp_path, args, word):
    np.save(tmp_path / "dem.npy", np.zeros((8, 8), np.float32))
    np.save(tmp_path / "flat.npy", np.zeros(8, np.float32))
    result = run(*args)
    assert result.exit_code == 2
    message = result.output.strip().splitlines()
    assert len(message) == 1 and message[0].startswith("hfao: error:"), result.output
    assert word.lower() in message[0].lower()
    assert not (tmp_path / "x.npy").exists()


def _png(path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


def test_demo_draws_the_computed_svf_and_ao_on_fixed_ranges(run, tmp_path):
    result = run("demo", "--out", "demo", "--directions", 8)
    assert result.exit_code == 0, result.output
    z, meta = io.load_demo()
    out = hfao.compute(z, ("svf", "ao"), cell_size=meta["cell_size"], directions=8)
    for q, label in (("svf", "sky-view factor"), ("ao", "ambient occlusion")):
        got = _png(tmp_path / "demo" / f"{q}.png")
        picture = preview.quantity_image(out[q], 0.0, 1.0)
        assert got.shape[1] == z.shape[1] and got.shape[0] > z.shape[0]  # + the colour bar
        np.testing.assert_array_equal(got[: z.shape[0]], picture, err_msg=q)
        want = preview.add_colorbar(picture, 0.0, 1.0, label=label)
        np.testing.assert_array_equal(got, want, err_msg=q)
    relief = preview.relief_figure(z, cell_size=meta["cell_size"], light=out["ao"])
    np.testing.assert_array_equal(_png(tmp_path / "demo" / "preview.png"), relief)


def test_quantity_image_maps_a_fixed_range_never_the_data_range():
    values = np.array([[-0.5, 0.0, 0.25], [0.5, 1.0, 1.5]])
    np.testing.assert_array_equal(
        preview.quantity_image(values)[..., 0], [[0, 0, 64], [128, 255, 255]]
    )
    gray = preview.quantity_image(values)
    assert (gray == gray[..., :1]).all()  # gray: R = G = B
    # Data over a narrow range stay narrow (no stretch); the range given is the one drawn.
    narrow = np.linspace(0.4, 0.6, 12).reshape(3, 4)
    codes = preview.quantity_image(narrow)[..., 0]
    assert codes.min() == 102 and codes.max() == 153
    np.testing.assert_array_equal(
        preview.quantity_image(narrow * np.pi, 0.0, np.pi), preview.quantity_image(narrow)
    )
    np.testing.assert_array_equal(preview.quantity_image(narrow, 0.4, 0.6)[[0, -1], [0, -1], 0],
                                  [0, 255])  # fmt: skip
    # NaN is drawn in the nodata colour, not as a value of the ramp.
    hole = preview.quantity_image(np.array([[np.nan, 0.0]]), cmap="heat")
    assert tuple(hole[0, 0]) == preview.NODATA_RGB and tuple(hole[0, 1]) == (0, 0, 0)
    with pytest.raises(ValueError, match="vmin"):
        preview.quantity_image(values, 1.0, 1.0)


def test_shadow_options_give_the_python_sun_shadow(run, tmp_path):
    z = np.random.default_rng(13).normal(size=(48, 40)).cumsum(0).cumsum(1).astype(np.float32)
    np.save(tmp_path / "z.npy", z)
    sun = ("--sun-azimuth-deg", 90, "--sun-elevation-deg", 17, "--sun-radius-deg", 0.5)
    result = run("compute", "z.npy", "-o", "s.npy", "--quantity", "shadow", *sun)
    assert result.exit_code == 0, result.output
    got = np.load(tmp_path / "s.npy", allow_pickle=False)
    want = hfao.sun_shadow(z, math.radians(90), math.radians(17), sun_radius=math.radians(0.5))
    np.testing.assert_array_equal(got, want)
    assert 0 < (want < 1).mean() < 1  # the sun is partly hidden somewhere, not everywhere


@pytest.mark.parametrize(
    "args, words",
    [
        (["--quantity", "svf", "--sun-azimuth-deg", "90"], ["--sun-azimuth-deg", "only"]),
        (["--quantity", "ao", "--sun-elevation-deg", "10", "--sun-radius-deg", "1"],
         ["--sun-elevation-deg", "--sun-radius-deg", "only"]),
        (["--quantity", "shadow"], ["--sun-azimuth-deg", "--sun-elevation-deg"]),
        (["--quantity", "shadow", "--sun-azimuth-deg", "90"], ["--sun-elevation-deg"]),
    ],
)  # fmt: skip
def test_sun_options_without_shadow_or_shadow_without_a_sun_exit_2(run, tmp_path, args, words):
    np.save(tmp_path / "z.npy", np.zeros((8, 8), np.float32))
    result = run("compute", "z.npy", "-o", "x.npy", *args)
    assert result.exit_code == 2
    message = result.output.strip().splitlines()
    assert len(message) == 1 and message[0].startswith("hfao: error:"), result.output
    assert all(w in message[0] for w in words), message[0]
    assert not (tmp_path / "x.npy").exists()


def _leftovers(directory):
    return sorted(p.name for p in directory.rglob("*.tmp"))


def test_an_output_directory_that_is_a_file_is_refused_before_computing(run, tmp_path):
    # compute checks its outputs first: a usage error (exit 2), nothing computed.
    np.save(tmp_path / "z.npy", np.zeros((8, 8), np.float32))
    (tmp_path / "file").write_text("not a directory")
    result = run("compute", "z.npy", "-o", "file/svf.npy")
    assert result.exit_code == 2
    message = result.output.strip().splitlines()
    assert len(message) == 1 and "not an existing directory" in message[0], result.output
    assert _leftovers(tmp_path) == []


def test_a_directory_that_cannot_be_made_is_exit_status_1(run, tmp_path):
    # The demo creates its directory, under a file here: the run failed (exit 1).
    (tmp_path / "file").write_text("not a directory")
    result = run("demo", "--out", "file/demo", "--directions", 1)
    assert result.exit_code == 1
    message = result.output.strip().splitlines()
    assert len(message) == 1 and message[0].startswith("hfao: error: cannot create file/demo")
    assert (tmp_path / "file").read_text() == "not a directory"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_a_write_that_fails_midway_is_exit_1_and_leaves_nothing(run, tmp_path, monkeypatch):
    np.save(tmp_path / "z.npy", np.zeros((8, 8), np.float32))
    written = []

    def disk_full(path, array, meta):  # as a full disk: some bytes, then ENOSPC
        with open(path, "wb") as file:
            file.write(b"\x93NUMPY")
        written.append(path)
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setitem(io.WRITERS, ".npy", io.Writer(disk_full, io.WRITERS[".npy"].check))
    result = run("compute", "z.npy", "-o", "svf.npy", "--directions", 4)
    assert result.exit_code == 1 and len(written) == 1
    message = result.output.strip().splitlines()
    assert len(message) == 1 and "No space left on device" in message[0], result.output
    assert not (tmp_path / "svf.npy").exists() and not written[0].exists()
    assert _leftovers(tmp_path) == []


def test_an_interrupted_run_says_so_exits_130_and_writes_nothing(run, tmp_path, monkeypatch):
    np.save(tmp_path / "z.npy", np.zeros((8, 8), np.float32))

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(hfao.api, "compute", interrupted)  # what the CLI calls
    result = run("compute", "z.npy", "-o", "svf.npy")
    assert result.exit_code == 130
    assert result.output.strip().splitlines() == ["hfao: interrupted"], result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["z.npy"]
