"""compute(..., out=): results written into the caller's arrays (the viewer's
OpenGL-mapped buffers on the GPU), equal to freshly allocated ones."""

from __future__ import annotations

import numpy as np
import pytest

import hfao

SUN = dict(sun_azimuth=1.0, sun_elevation=0.3, sun_radius=0.02)
ALL = ("svf", "ao", "openness", "negative_openness", "horizon", "bent_normals", "shadow")


def empties(shape, directions, names, fill=np.nan):
    full = {"horizon": (directions, *shape), "bent_normals": (*shape, 3)}
    return {q: np.full(full.get(q, shape), fill, np.float32) for q in names}


@pytest.mark.parametrize("boundary", ["open", "wrap"])
@pytest.mark.parametrize("backend", ["cpu", "reference"])
def test_out_arrays_receive_the_result(crop, boundary, backend):
    z, cell = crop("minnesota_lidar")
    z = z[:48, :40]
    names = ALL if backend == "cpu" else ("svf", "shadow")
    kw = dict(cell_size=cell, directions=8, boundary=boundary, backend=backend, **SUN)
    want = hfao.compute(z, names, **kw)
    out = empties(z.shape, 8, names[::2])  # some of the quantities only
    got = hfao.compute(z, names, out=out, **kw)
    for q in names:
        np.testing.assert_array_equal(got[q], want[q], err_msg=q)
        if q in out:
            assert got[q] is out[q]


def test_out_is_written_by_the_sweep_itself():
    # Open boundary: no copy, so the arrays are the core's own outputs.
    z = np.random.default_rng(1).random((30, 20)).astype(np.float32)
    svf = np.full(z.shape, -7.0, np.float32)
    got = hfao.compute(z, ("svf",), directions=8, out={"svf": svf})["svf"]
    # Every texel written, with the sweep's own answer (a range check passed any
    # numbers in 0..1, a half-written or zeroed array among them).
    assert got is svf
    np.testing.assert_array_equal(svf, hfao.compute(z, ("svf",), directions=8)["svf"])


@pytest.mark.parametrize(
    "out, error, message",
    [
        ({"ao": np.zeros((30, 20), np.float32)}, ValueError, "not a quantity of this call"),
        ({"svf": np.zeros((30, 20))}, ValueError, "float32"),
        ({"svf": np.zeros((20, 30), np.float32)}, ValueError, r"\(30, 20\)"),
        ({"svf": np.zeros((30, 40), np.float32)[:, ::2]}, ValueError, "C-contiguous"),
        ({"svf": [[0.0] * 20] * 30}, TypeError, "builtins array"),
        ([np.zeros((30, 20), np.float32)], TypeError, "dict"),
    ],
)
def test_bad_out_is_refused(out, error, message):
    z = np.zeros((30, 20), np.float32)
    with pytest.raises(error, match=message):
        hfao.compute(z, ("svf",), directions=8, out=out)


def test_out_with_dask_is_refused():
    da = pytest.importorskip("dask.array")
    with pytest.raises(ValueError, match="Dask"):
        hfao.compute(
            da.zeros((32, 32), chunks=16), ("svf",), out={"svf": np.zeros((32, 32), np.float32)}
        )
