"""The quantities agree with each other, with their definitions and under grid symmetries."""

from __future__ import annotations

import numpy as np
import pytest

import hfao
from hfao import _reference

SWEEP = ("svf", "ao", "openness", "horizon", "bent_normals")
WRAPPERS = {
    "svf": hfao.sky_view_factor,
    "ao": hfao.ambient_occlusion,
    "openness": hfao.openness,
    "horizon": hfao.horizon_angles,
    "bent_normals": hfao.bent_normals,
}


#: float32 rounding of the sums and angles, beside float64 formulas or the same
#: quantities of the transformed grid: measured 7.2e-7 at most (openness, rad; svf,
#: ao and bent normals 2.4e-7 to 3.6e-7; horizons equal bit for bit).
TOL = 2e-6


@pytest.fixture(scope="module")
def field(crop):
    """A non-square piece of real terrain (1 m cells) with a nodata hole."""
    z, _ = crop("slovenia_lidar")
    z = z[20:110, 30:150].copy()
    z[40:43, 70:74] = np.nan
    return z


@pytest.fixture(scope="module")
def rough():
    """Random rough terrain, steep and uneven at every scale."""
    rng = np.random.default_rng(11)
    z = rng.normal(size=(70, 83)).cumsum(axis=0).cumsum(axis=1) * 0.05
    z += rng.normal(size=z.shape) * 2
    return z.astype(np.float32)


@pytest.mark.parametrize("cell", [1.0, (2.0, 0.5)])
def test_one_sweep_of_all_quantities_equals_each_wrapper(field, cell):
    together = hfao.compute(field, SWEEP, cell_size=cell, directions=16)
    assert list(together) == list(SWEEP)
    for q, wrapper in WRAPPERS.items():
        np.testing.assert_array_equal(
            together[q], wrapper(field, cell_size=cell, directions=16), err_msg=q
        )


def test_output_shapes_and_bent_normals_are_unit_length(field):
    d = 12
    out = hfao.compute(field, SWEEP, directions=d)
    rows, cols = field.shape
    assert out["horizon"].shape == (d, rows, cols)
    assert out["bent_normals"].shape == (rows, cols, 3)
    for q in ("svf", "ao", "openness"):
        assert out[q].shape == (rows, cols)
    for value in out.values():
        assert value.dtype == np.float32
    valid = ~np.isnan(field)
    norm = np.linalg.norm(out["bent_normals"][valid].astype(np.float64), axis=-1)
    np.testing.assert_allclose(norm, 1.0, atol=TOL)
    assert (out["bent_normals"][valid][:, 2] > 0).all()  # the sky is up
    assert (out["svf"][valid] >= 0).all() and (out["svf"][valid] <= 1).all()
    assert (out["ao"][valid] >= 0).all() and (out["ao"][valid] <= 1 + 1e-6).all()


@pytest.mark.parametrize("cell", [1.0, (0.5, 3.0)])
def test_svf_and_openness_follow_from_the_horizon_angles(rough, cell):
    out = hfao.compute(rough, ("svf", "openness", "horizon"), cell_size=cell, directions=24)
    g = out["horizon"].astype(np.float64)
    np.testing.assert_allclose(out["svf"], 1 - np.mean(np.sin(np.maximum(g, 0)), axis=0), atol=TOL)
    np.testing.assert_allclose(out["openness"], np.mean(np.pi / 2 - g, axis=0), atol=TOL)


@pytest.mark.parametrize("cell", [1.0, (0.5, 3.0)])
def test_ao_and_bent_normals_follow_from_the_horizon_angles(rough, field, cell):
    # The oracle's formulas (float64 numpy, written separately from the C++
    # accumulation) applied to the sweep's own horizons.
    d = 24
    azimuths = 2 * np.pi * np.arange(d) / d
    dx, dy = (cell, cell) if np.isscalar(cell) else cell
    for z in (rough, field):
        out = hfao.compute(z, ("ao", "bent_normals", "horizon"), cell_size=cell, directions=d)
        want = _reference.quantities(
            z, out["horizon"].astype(np.float64), azimuths, dx, dy, {"ao", "bent_normals"}
        )
        valid = ~np.isnan(z)
        np.testing.assert_allclose(out["ao"][valid], want["ao"][valid], atol=TOL)
        np.testing.assert_allclose(
            out["bent_normals"][valid], want["bent_normals"][valid], atol=TOL
        )


def test_negative_openness_is_openness_of_the_inverted_field(field):
    options = dict(cell_size=(1.5, 1.0), directions=16, z_scale=2.0)
    negative = hfao.openness(field, negative=True, **options)
    np.testing.assert_array_equal(negative, hfao.openness(-field, **options))
    both = hfao.compute(field, ("openness", "negative_openness"), **options)
    np.testing.assert_array_equal(both["negative_openness"], negative)
    assert not np.allclose(both["openness"], negative, equal_nan=True)


# Grid symmetries. Each maps the field, the cell size, the azimuth index k (of D) and
# a bent normal's (east, north) to those of the transformed grid. Row 0 is north.
def rot90(a):  # counterclockwise: new north = old east, new east = old south
    return np.rot90(a, 1, axes=(-2, -1))


SYMMETRIES = {
    # name: (array map, swaps dx/dy, old azimuth index of new index k, (e, n) map)
    "rot90": (rot90, True, lambda k, d: (k + d // 4) % d, lambda e, n: (-n, e)),
    "rot180": (
        lambda a: np.rot90(a, 2, axes=(-2, -1)),
        False,
        lambda k, d: (k + d // 2) % d,
        lambda e, n: (-e, -n),
    ),
    "rot270": (
        lambda a: np.rot90(a, 3, axes=(-2, -1)),
        True,
        lambda k, d: (k + 3 * d // 4) % d,
        lambda e, n: (n, -e),
    ),
    "transpose": (
        lambda a: np.swapaxes(a, -2, -1),
        True,
        lambda k, d: (3 * d // 4 - k) % d,
        lambda e, n: (-n, -e),
    ),
    "fliplr": (lambda a: a[..., :, ::-1], False, lambda k, d: (-k) % d, lambda e, n: (-e, n)),
    "flipud": (
        lambda a: a[..., ::-1, :],
        False,
        lambda k, d: (d // 2 - k) % d,
        lambda e, n: (e, -n),
    ),
}


@pytest.mark.parametrize("cell", [(1.0, 1.0), (2.0, 0.75)])
@pytest.mark.parametrize("directions", [8, 32])
@pytest.mark.parametrize("name", sorted(SYMMETRIES))
def test_quantities_transform_with_the_grid(name, directions, cell, field, rough):
    transform, swaps, old_index, vector = SYMMETRIES[name]
    new_cell = cell[::-1] if swaps else cell
    for z in (field, rough):
        old = hfao.compute(z, SWEEP, cell_size=cell, directions=directions)
        new = hfao.compute(
            np.ascontiguousarray(transform(z)), SWEEP, cell_size=new_cell, directions=directions
        )
        for q in ("svf", "ao", "openness"):
            np.testing.assert_allclose(new[q], transform(old[q]), atol=TOL, err_msg=q)
        k_old = [old_index(k, directions) for k in range(directions)]
        np.testing.assert_allclose(
            new["horizon"], transform(old["horizon"][k_old]), atol=TOL, err_msg="horizon"
        )
        b = np.moveaxis(old["bent_normals"], -1, 0)
        e, n = vector(b[0], b[1])
        want = np.stack([transform(e), transform(n), transform(b[2])], axis=-1)
        np.testing.assert_allclose(new["bent_normals"], want, atol=TOL, err_msg="bent_normals")
