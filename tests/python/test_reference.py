"""The CPU sweep against the brute-force float64 reference on crops of real DEMs."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CROPS, DATA, REFERENCE_QUANTITIES

import hfao

#: The issue's acceptance bound, |CPU - reference| mean and 99th percentile, stated for
#: svf, ao, openness and bent normals on the Slovenia crop and for svf on every crop
#: (and used for the radius-limited runs of test_radius.py).
SPEC_MEAN, SPEC_P99 = 0.003, 0.02

#: Regression limits (mean, p99) per (crop, quantity): about twice what was measured
#: (2026-12, D = 32, near_field 4), rounded up; the CPU gives the same bits on every
#: SIMD level and thread count, so these hold on any machine. Measured in comments.
LIMITS = {
    ("slovenia_lidar", "svf"): (4e-4, 3e-3),  # 1.8e-4, 1.3e-3
    ("slovenia_lidar", "ao"): (1e-4, 1.5e-3),  # 4.5e-5, 5.5e-4
    ("slovenia_lidar", "openness"): (5e-4, 4e-3),  # 2.4e-4, 1.5e-3
    ("slovenia_lidar", "bent_normals"): (1.5e-4, 2e-3),  # 6.5e-5, 7.5e-4
    ("slovenia_lidar", "horizon"): (1.5e-3, 0.02),  # 5.4e-4, 7.7e-3
    ("slovenia_lidar_nanholes", "svf"): (4e-4, 3e-3),  # 1.7e-4, 1.1e-3
    ("slovenia_lidar_nanholes", "ao"): (6e-5, 8e-4),  # 3.0e-5, 3.7e-4
    ("slovenia_lidar_nanholes", "openness"): (5e-4, 3e-3),  # 2.3e-4, 1.4e-3
    ("slovenia_lidar_nanholes", "bent_normals"): (9e-5, 1.5e-3),  # 4.3e-5, 5.1e-4
    ("slovenia_lidar_nanholes", "horizon"): (1e-3, 0.015),  # 4.6e-4, 6.8e-3
    ("minnesota_lidar", "svf"): (3e-4, 2e-3),  # 1.5e-4, 8.2e-4
    ("minnesota_lidar", "ao"): (1e-4, 8e-4),  # 4.6e-5, 3.6e-4
    ("minnesota_lidar", "openness"): (5e-4, 3e-3),  # 2.2e-4, 1.2e-3
    ("minnesota_lidar", "bent_normals"): (1.5e-4, 1e-3),  # 7.0e-5, 4.5e-4
    ("minnesota_lidar", "horizon"): (1.5e-3, 0.015),  # 6.5e-4, 7.1e-3
    ("swisstopo_heightmap", "svf"): (1.5e-3, 9e-3),  # 7.5e-4, 4.2e-3
    ("swisstopo_heightmap", "ao"): (1.5e-3, 0.01),  # 7.0e-4, 4.7e-3
    ("swisstopo_heightmap", "openness"): (3e-3, 0.015),  # 1.3e-3, 6.5e-3
    ("swisstopo_heightmap", "bent_normals"): (2e-3, 0.015),  # 9.9e-4, 6.0e-3
    ("swisstopo_heightmap", "horizon"): (7e-3, 0.08),  # 3.1e-3, 0.040
    ("srtm_rainier_voids", "svf"): (2e-3, 9e-3),  # 7.7e-4, 4.5e-3
    ("srtm_rainier_voids", "ao"): (1e-3, 7e-3),  # 4.9e-4, 3.5e-3
    ("srtm_rainier_voids", "openness"): (3e-3, 0.015),  # 1.1e-3, 5.6e-3
    ("srtm_rainier_voids", "bent_normals"): (1.5e-3, 0.01),  # 7.0e-4, 4.6e-3
    ("srtm_rainier_voids", "horizon"): (6e-3, 0.07),  # 2.9e-3, 0.031
}

#: Crops that contain nodata (NaN) cells: artificial single holes and real SRTM voids.
WITH_NODATA = {"slovenia_lidar_nanholes", "srtm_rainier_voids"}


def difference(quantity: str, got: np.ndarray, want: np.ndarray, valid: np.ndarray):
    """|got - want| on valid texels; for bent normals the angle between them (rad),
    for horizons every direction's."""
    got, want = got.astype(np.float64), want.astype(np.float64)
    if quantity == "horizon":
        return np.abs(got[:, valid] - want[:, valid]).ravel()
    got, want = got[valid], want[valid]
    if quantity == "bent_normals":
        return 2 * np.arcsin(np.clip(np.linalg.norm(got - want, axis=-1) / 2, 0, 1))
    return np.abs(got - want)


def assert_within(diff: np.ndarray, limits: tuple, what: str, spec: bool = False):
    """mean and p99 of `diff` within `limits` (and the issue's bound if `spec`)."""
    assert diff.size > 0 and np.isfinite(diff).all(), what
    mean, p99 = diff.mean(), np.percentile(diff, 99)
    text = f"{what}: mean |diff| {mean:.2e}, p99 {p99:.2e}, max {diff.max():.2e}"
    if spec:
        assert mean <= SPEC_MEAN and p99 <= SPEC_P99, f"{text} (the issue's bound)"
    assert mean <= limits[0] and p99 <= limits[1], f"{text} (limits {limits})"


def spec_applies(name: str, quantity: str) -> bool:
    return quantity == "svf" or (name == "slovenia_lidar" and quantity != "horizon")


@pytest.mark.parametrize("quantity", [*REFERENCE_QUANTITIES])
@pytest.mark.parametrize("name", CROPS)
def test_quantities_agree_with_reference_on_every_crop(
    name, quantity, crop, cpu_result, reference_result
):
    z, _ = crop(name)
    got, want = cpu_result(name)[quantity], reference_result(name)[quantity]
    diff = difference(quantity, got, want, ~np.isnan(z))
    assert_within(diff, LIMITS[name, quantity], f"{name} {quantity}", spec_applies(name, quantity))


#: The sun of the shadow comparisons: low in the north-east, long shadows on every crop.
SUN = dict(sun_azimuth=0.8, sun_elevation=0.15)

#: (mean, p99) limits, as LIMITS, of negative openness (D = 16) and of the soft shadow
#: (sun radius 0.02 rad; its error sits in the penumbra, 3 to 25 % of the cells).
SWEPT_LIMITS = {
    ("slovenia_lidar", "negative_openness"): (5e-4, 3e-3),  # 2.3e-4, 1.5e-3
    ("slovenia_lidar", "shadow"): (5e-3, 0.09),  # 2.2e-3, 0.043
    ("slovenia_lidar_nanholes", "negative_openness"): (5e-4, 4e-3),  # 2.4e-4, 1.5e-3
    ("slovenia_lidar_nanholes", "shadow"): (8e-4, 6e-3),  # 3.8e-4, 2.5e-3
    ("minnesota_lidar", "negative_openness"): (5e-4, 3e-3),  # 2.4e-4, 1.1e-3
    ("minnesota_lidar", "shadow"): (1e-3, 6e-3),  # 4.5e-4, 2.9e-3
    ("swisstopo_heightmap", "negative_openness"): (3e-3, 0.015),  # 1.1e-3, 6.6e-3
    ("swisstopo_heightmap", "shadow"): (5e-3, 0.13),  # 2.2e-3, 0.065
    ("srtm_rainier_voids", "negative_openness"): (2e-3, 0.015),  # 9.3e-4, 5.3e-3
    ("srtm_rainier_voids", "shadow"): (4e-3, 0.08),  # 1.6e-3, 0.040
}

#: Point sun: the largest share of valid cells lit on one side and shadowed on the
#: other (along shadow edges), measured 0.04 to 0.30 % with both lines' horizons
#: blended; the nearer line alone (0.06 to 0.48 %) fails each.
POINT_SUN_MISMATCH = {
    "slovenia_lidar": 3.5e-3,  # 2.5e-3 (40 % of the cells in shadow); the nearer line: 4.3e-3
    "slovenia_lidar_nanholes": 6e-4,  # 4.3e-4 (8 %); 6.3e-4
    "minnesota_lidar": 8e-4,  # 5.1e-4 (33 %); 1.1e-3
    "swisstopo_heightmap": 4e-3,  # 3.0e-3 (49 %); 4.8e-3
    "srtm_rainier_voids": 3e-3,  # 1.9e-3 (65 %); 3.9e-3
}


@pytest.fixture(scope="module")
def swept_results(crop):
    """name -> (cpu, reference) negative openness and soft shadow, computed once."""
    cache: dict = {}

    def get(name: str):
        if name not in cache:
            z, cell = crop(name)
            kw = dict(cell_size=cell, directions=16, sun_radius=0.02, **SUN)
            cache[name] = tuple(
                hfao.compute(z, ("negative_openness", "shadow"), backend=b, **kw)
                for b in ("cpu", "reference")
            )
        return cache[name]

    return get


@pytest.mark.parametrize("quantity", ["negative_openness", "shadow"])
@pytest.mark.parametrize("name", CROPS)
def test_negative_openness_and_soft_shadow_agree_with_reference(
    name, quantity, crop, swept_results
):
    z, _ = crop(name)
    got, want = swept_results(name)
    valid = ~np.isnan(z)
    diff = difference(quantity, got[quantity], want[quantity], valid)
    assert_within(diff, SWEPT_LIMITS[name, quantity], f"{name} {quantity}")
    if quantity == "shadow":  # a real penumbra to get right, not all lit or all dark
        soft = want["shadow"][valid]
        assert ((soft > 0) & (soft < 1)).mean() > 0.02


@pytest.mark.parametrize("name", CROPS)
def test_point_sun_shadow_agrees_with_reference(name, crop):
    z, cell = crop(name)
    valid = ~np.isnan(z)
    args = (z, SUN["sun_azimuth"], SUN["sun_elevation"])
    got = hfao.sun_shadow(*args, cell_size=cell, backend="cpu")[valid]
    want = hfao.sun_shadow(*args, cell_size=cell, backend="reference")[valid]
    assert set(np.unique(got)) <= {0.0, 1.0} and set(np.unique(want)) <= {0.0, 1.0}
    assert 0.05 < (want == 0).mean() < 0.95  # shadows to cast, light around them
    mismatch = (got != want).mean()
    assert mismatch <= POINT_SUN_MISMATCH[name], f"{name}: {mismatch:.2%} of the cells differ"


@pytest.mark.parametrize("name", sorted(WITH_NODATA))
def test_reference_outputs_are_nan_exactly_at_nodata(name, crop, reference_result):
    z, _ = crop(name)
    nodata = np.isnan(z)
    for quantity, value in reference_result(name).items():
        if quantity == "horizon":
            bad = np.isnan(value).any(axis=0)
            np.testing.assert_array_equal(np.isnan(value).all(axis=0), bad, err_msg=quantity)
        elif quantity == "bent_normals":
            bad = np.isnan(value).any(axis=-1)
        else:
            bad = np.isnan(value)
        np.testing.assert_array_equal(bad, nodata, err_msg=quantity)


ALL_QUANTITIES = ("svf", "ao", "openness", "negative_openness", "horizon", "bent_normals", "shadow")


@pytest.mark.parametrize("name", CROPS)
def test_outputs_are_nan_exactly_at_nodata_and_finite_elsewhere(name, crop):
    z, cell = crop(name)
    nodata = np.isnan(z)
    assert nodata.any() == (name in WITH_NODATA)
    out = hfao.compute(
        z,
        ALL_QUANTITIES,
        cell_size=cell,
        directions=8,
        sun_azimuth=2.0,
        sun_elevation=0.2,
        sun_radius=0.01,
    )
    for quantity, value in out.items():
        assert value.dtype == np.float32, quantity
        if quantity == "horizon":
            planes = value
        elif quantity == "bent_normals":
            planes = np.moveaxis(value, -1, 0)
        else:
            planes = value[None]
        for plane in planes:
            np.testing.assert_array_equal(np.isnan(plane), nodata, err_msg=quantity)
            assert np.isfinite(plane[~nodata]).all(), quantity


def test_crops_are_small_float32_files():
    files = sorted(DATA.glob("*.npz"))
    assert {f.stem for f in files} == set(CROPS)
    assert sum(f.stat().st_size for f in DATA.iterdir() if f.is_file()) < 2_000_000
    for f in files:
        with np.load(f, allow_pickle=False) as d:
            assert d["z"].dtype == np.float32
            assert 100 <= min(d["z"].shape) and max(d["z"].shape) <= 200
            assert float(d["dx"]) > 0 and float(d["dy"]) > 0


def test_reference_fractions_stay_within_zero_and_one():
    # Beside a NaN cell the AO integral over a one-sided normal crossed 1 (1.0078
    # for this field; the core clamps its fractions, the reference did not).
    rng = np.random.default_rng(9)
    z = (rng.random((12, 12)) * 3).astype(np.float32)
    z[rng.integers(0, 12), rng.integers(0, 12)] = np.nan
    out = hfao.compute(z, ("svf", "ao"), directions=8, backend="reference")
    for v in out.values():
        assert np.nanmin(v) >= 0.0 and np.nanmax(v) <= 1.0
    assert np.nanmax(out["ao"]) == 1.0  # the bound is reached: the case this guards
