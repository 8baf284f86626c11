"""Bad input is refused with a message naming the problem; good input is never modified."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hfao

GOOD = np.arange(64, dtype=np.float32).reshape(8, 8) % 5


BAD_FIELDS = [
    pytest.param(np.zeros(16), ValueError, "2-D", id="1-D"),
    pytest.param(np.zeros((4, 4, 2)), ValueError, "2-D", id="3-D"),
    pytest.param(np.zeros(()), ValueError, "2-D", id="0-D"),
    pytest.param(np.zeros((0, 0)), ValueError, "empty", id="empty"),
    pytest.param(np.zeros((0, 5)), ValueError, "empty", id="empty-rows"),
    pytest.param(np.zeros((1, 9)), ValueError, "2x2", id="1xN"),
    pytest.param(np.zeros((9, 1)), ValueError, "2x2", id="Nx1"),
    pytest.param(np.full((5, 5), np.nan), ValueError, "NaN|valid", id="all-NaN"),
    pytest.param(np.where(np.eye(5) > 0, np.inf, 0.0), ValueError, "infinite", id="inf"),
    pytest.param(np.where(np.eye(5) > 0, -np.inf, 0.0), ValueError, "infinite", id="-inf"),
    pytest.param(np.full((5, 5), 3e38, np.float32), ValueError, "implausibly", id="float32-max"),
    pytest.param([["a", "b"], ["c", "d"]], TypeError, "numeric", id="strings"),
    pytest.param(np.full((3, 3), None, object), TypeError, "numeric", id="object"),
    pytest.param(np.ones((3, 3), object), TypeError, "numeric", id="object-numbers"),
    pytest.param(np.ones((4, 4), bool), TypeError, "numeric", id="bool"),
    pytest.param(np.ones((4, 4), complex), TypeError, "numeric", id="complex"),
    pytest.param([[1, 2], [3]], ValueError, "shape", id="ragged"),
]


@pytest.mark.parametrize(("z", "error", "match"), BAD_FIELDS)
def test_bad_height_field_is_refused_with_a_message(z, error, match):
    with pytest.raises(error, match=match):
        hfao.compute(z, ("svf",), directions=4)


@pytest.mark.parametrize(
    "function",
    [
        hfao.sky_view_factor,
        hfao.ambient_occlusion,
        hfao.openness,
        hfao.bent_normals,
        hfao.horizon_angles,
    ],
)
def test_every_wrapper_refuses_a_one_dimensional_field(function):
    with pytest.raises(ValueError, match="2-D"):
        function(np.zeros(10), directions=4)


BAD_OPTIONS = [
    pytest.param(dict(directions=0), ValueError, "directions", id="directions=0"),
    pytest.param(dict(directions=-3), ValueError, "directions", id="directions<0"),
    pytest.param(dict(directions=2.5), TypeError, "directions", id="directions=2.5"),
    pytest.param(dict(directions=8.0), TypeError, "directions", id="directions=8.0"),
    pytest.param(dict(directions="8"), TypeError, "directions", id="directions-str"),
    pytest.param(dict(directions=True), TypeError, "directions", id="directions-bool"),
    pytest.param(dict(cell_size=0), ValueError, "cell_size", id="cell_size=0"),
    pytest.param(dict(cell_size=-1.0), ValueError, "cell_size", id="cell_size<0"),
    pytest.param(dict(cell_size=float("nan")), ValueError, "cell_size", id="cell_size-nan"),
    pytest.param(dict(cell_size=float("inf")), ValueError, "cell_size", id="cell_size-inf"),
    pytest.param(dict(cell_size=(1.0,)), ValueError, "cell_size", id="cell_size-len1"),
    pytest.param(dict(cell_size=(1.0, 2.0, 3.0)), ValueError, "cell_size", id="cell_size-len3"),
    pytest.param(dict(cell_size=(1.0, 0.0)), ValueError, "cell_size", id="cell_size-dy=0"),
    pytest.param(
        dict(cell_size=(float("nan"), 1.0)), ValueError, "cell_size", id="cell_size-dx-nan"
    ),
    pytest.param(dict(cell_size="1"), TypeError, "cell_size", id="cell_size-str"),
    pytest.param(dict(z_scale=0.0), ValueError, "z_scale", id="z_scale=0"),
    pytest.param(dict(z_scale=-2.0), ValueError, "z_scale", id="z_scale<0"),
    pytest.param(dict(z_scale=float("nan")), ValueError, "z_scale", id="z_scale-nan"),
    pytest.param(dict(z_scale=None), TypeError, "z_scale", id="z_scale-None"),
    pytest.param(dict(backend="gpu"), ValueError, "backend", id="backend-unknown"),
    pytest.param(dict(backend=3), TypeError, "backend", id="backend-int"),
    pytest.param(dict(threads=0), ValueError, "threads", id="threads=0"),
    pytest.param(dict(threads=1.5), TypeError, "threads", id="threads-float"),
    pytest.param(dict(near_field=-1), ValueError, "near_field", id="near_field<0"),
    pytest.param(
        dict(near_field=hfao.api.MAX_NEAR_FIELD + 1), ValueError, "near_field", id="near_field>max"
    ),
    pytest.param(dict(near_field=4.0), TypeError, "near_field", id="near_field-float"),
    pytest.param(dict(max_distance=-math.inf), ValueError, "max_distance", id="max_distance=-inf"),
]


@pytest.mark.parametrize(("options", "error", "match"), BAD_OPTIONS)
def test_bad_option_is_refused_with_a_message_naming_it(options, error, match):
    with pytest.raises(error, match=match):
        hfao.compute(GOOD, ("svf",), **{"directions": 4, **options})


@pytest.mark.skipif(hfao.cuda_available(), reason="this build has CUDA")
def test_cuda_backend_without_cuda_is_refused_not_replaced():
    with pytest.raises(ValueError, match="cuda"):
        hfao.compute(GOOD, ("svf",), backend="cuda")


@pytest.mark.parametrize(
    ("quantities", "match"),
    [
        ("sky", "unknown quantity"),
        (("svf", "shade"), "unknown quantity"),
        ((), "no quantity"),
    ],
)
def test_unknown_or_missing_quantity_is_refused(quantities, match):
    with pytest.raises(ValueError, match=match):
        hfao.compute(GOOD, quantities, directions=4)


def test_non_sequence_quantities_are_refused():
    with pytest.raises(TypeError, match="quantities"):
        hfao.compute(GOOD, 5, directions=4)


@pytest.mark.parametrize(
    ("sun", "error", "match"),
    [
        (dict(), ValueError, "sun_azimuth"),
        (dict(sun_azimuth=1.0), ValueError, "sun_elevation"),
        (dict(sun_elevation=0.5), ValueError, "sun_azimuth"),
        (dict(sun_azimuth=1.0, sun_elevation=2.0), ValueError, "sun_elevation"),
        (dict(sun_azimuth=1.0, sun_elevation=0.5, sun_radius=-0.01), ValueError, "sun_radius"),
        (
            dict(sun_azimuth=1.0, sun_elevation=0.5, sun_radius=float("nan")),
            ValueError,
            "sun_radius",
        ),
        (dict(sun_azimuth=float("nan"), sun_elevation=0.5), ValueError, "sun_azimuth"),
        (dict(sun_azimuth=-math.inf, sun_elevation=0.5), ValueError, "sun_azimuth"),
        (dict(sun_azimuth=math.inf, sun_elevation=0.5), ValueError, "sun_azimuth"),
        (
            dict(sun_azimuth=1.0, sun_elevation=0.5, sun_radius=np.pi / 4 + 1e-6),
            ValueError,
            "sun_radius",
        ),
        (dict(sun_azimuth=1.0, sun_elevation=-np.pi / 2 - 1e-6), ValueError, "sun_elevation"),
        (dict(sun_azimuth="east", sun_elevation=0.5), TypeError, "sun_azimuth"),
    ],
)
def test_shadow_without_a_valid_sun_is_refused(sun, error, match):
    with pytest.raises(error, match=match):
        hfao.compute(GOOD, ("shadow",), **sun)


def test_sun_shadow_refuses_a_missing_elevation():
    with pytest.raises(ValueError, match="sun_elevation"):
        hfao.sun_shadow(GOOD, 1.0, None)


def every_function():
    sun = dict(sun_azimuth=1.0, sun_elevation=0.3, sun_radius=0.02)
    return [
        lambda z, **k: hfao.compute(z, tuple(hfao.QUANTITIES), **sun, **k),
        hfao.sky_view_factor,
        hfao.ambient_occlusion,
        hfao.openness,
        lambda z, **k: hfao.openness(z, negative=True, **k),
        hfao.bent_normals,
        hfao.horizon_angles,
        lambda z, **k: hfao.sun_shadow(z, 1.0, 0.3, **k),
    ]


@pytest.mark.parametrize("index", range(len(every_function())))
@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int16])
def test_input_array_is_never_modified(index, dtype):
    function = every_function()[index]
    rng = np.random.default_rng(7)
    z = (rng.random((24, 19)) * 50).astype(dtype)
    if z.dtype.kind == "f":
        z[3, 4] = np.nan
    before = z.copy()
    for options in (dict(), dict(z_scale=2.5, cell_size=(2.0, 0.5))):
        out = function(z, directions=8, **options)
        np.testing.assert_array_equal(z, before)
        for value in out.values() if isinstance(out, dict) else [out]:
            assert not np.shares_memory(value, z)


@pytest.mark.parametrize("dtype", [np.int16, np.uint16, np.int32, np.uint8, np.float64, np.float16])
def test_other_real_dtypes_give_the_float32_result(dtype):
    rng = np.random.default_rng(3)
    z = rng.integers(0, 200, (20, 23)).astype(dtype)
    quantities = ("svf", "ao", "openness", "horizon", "bent_normals")
    got = hfao.compute(z, quantities, directions=8)
    want = hfao.compute(z.astype(np.float32), quantities, directions=8)
    for q in quantities:
        assert got[q].dtype == np.float32
        np.testing.assert_array_equal(got[q], want[q], err_msg=q)


def test_non_contiguous_and_list_input_give_the_same_result():
    rng = np.random.default_rng(4)
    big = (rng.random((40, 46)) * 30).astype(np.float32)
    z = big[::2, 1::2]
    want = hfao.sky_view_factor(np.ascontiguousarray(z), directions=8)
    np.testing.assert_array_equal(hfao.sky_view_factor(z, directions=8), want)
    np.testing.assert_array_equal(hfao.sky_view_factor(np.asfortranarray(z), directions=8), want)
    np.testing.assert_array_equal(hfao.sky_view_factor(z.tolist(), directions=8), want)


def test_z_scale_multiplies_the_heights():
    rng = np.random.default_rng(5)
    z = (rng.random((20, 20)) * 10).astype(np.float32)
    np.testing.assert_allclose(
        hfao.sky_view_factor(z, z_scale=4.0, directions=8),
        hfao.sky_view_factor(z * 4, directions=8),
        atol=1e-6,
    )


def test_the_limits_of_the_options_are_accepted():
    # The ends of the ranges refused above are themselves allowed (and mean what they say).
    out = hfao.compute(GOOD, ("svf",), directions=4, near_field=hfao.api.MAX_NEAR_FIELD)
    assert out["svf"].shape == GOOD.shape
    sun = dict(sun_elevation=0.3, sun_radius=np.pi / 4)
    at_4pi = hfao.compute(GOOD, ("shadow",), sun_azimuth=4 * np.pi, **sun)["shadow"]
    at_0 = hfao.compute(GOOD, ("shadow",), sun_azimuth=0.0, **sun)["shadow"]
    np.testing.assert_array_equal(at_4pi, at_0)


def test_an_infinite_max_distance_is_no_limit():
    rng = np.random.default_rng(8)
    z = (rng.random((30, 26)) * 20).astype(np.float32)
    names = ("svf", "horizon")
    unlimited = hfao.compute(z, names, directions=8)
    for inf in (math.inf, np.float64(np.inf)):
        got = hfao.compute(z, names, directions=8, max_distance=inf)
        for q in names:
            np.testing.assert_array_equal(got[q], unlimited[q], err_msg=f"{q}, {inf!r}")
    # ... and a finite one does limit here (the comparison can tell).
    near = hfao.compute(z, names, directions=8, max_distance=3.0)
    assert not np.array_equal(near["horizon"], unlimited["horizon"])


def test_a_cell_size_array_equals_the_tuple():
    rng = np.random.default_rng(9)
    z = (rng.random((20, 24)) * 10).astype(np.float32)
    names = ("svf", "ao", "bent_normals")
    want = hfao.compute(z, names, directions=8, cell_size=(1.0, 2.0))
    for cell in (np.array([1, 2]), np.array([1.0, 2.0], np.float32), [1, 2]):
        got = hfao.compute(z, names, directions=8, cell_size=cell)
        for q in names:
            np.testing.assert_array_equal(got[q], want[q], err_msg=f"{q}, {cell!r}")
    # The order matters: (dx, dy) = (2, 1) is another answer.
    swapped = hfao.compute(z, ("svf",), directions=8, cell_size=np.array([2, 1]))["svf"]
    assert not np.array_equal(swapped, want["svf"])


def test_numpy_integer_options_are_accepted():
    out = hfao.compute(
        GOOD, ("svf",), directions=np.int64(8), threads=np.int32(1), cell_size=np.array([1.0, 2.0])
    )
    assert out["svf"].shape == GOOD.shape


def test_any_finite_sun_azimuth_is_taken_modulo_a_turn():
    # An animated sun turns freely: azimuth 20 rad is 20 - 6 pi.
    z = np.random.default_rng(4).random((24, 24)).astype(np.float32) * 5
    turned = hfao.sun_shadow(z, azimuth=20.0, elevation=0.2, sun_radius=0.05)
    np.testing.assert_array_equal(
        turned, hfao.sun_shadow(z, azimuth=20.0 - 6 * np.pi, elevation=0.2, sun_radius=0.05)
    )
