"""The `hfao` command line: the demo, compute on .npy files, and one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

import hfao


def test_compute_writes_what_the_python_api_returns(run, tmp_path):
    z = np.random.default_rng().normal(size=(40, 50)).cumsum(0).astype(np.float32)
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


def test_demo_writes_its_three_pictures(run, tmp_path):
    result = run("demo", "--out", "demo", "--directions", 8)
    assert result.exit_code == 0, result.output
    for name in ("svf.png", "ao.png", "preview.png"):
        assert (tmp_path / "demo" / name).stat().st_size > 10_000
