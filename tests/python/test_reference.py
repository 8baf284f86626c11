"""The CPU sweep against the brute-force float64 reference on crops of real DEMs."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CROPS, DATA

import hfao

MEAN_LIMIT = 0.003
P99_LIMIT = 0.02

#: Crops that contain nodata (NaN) cells: artificial single holes and real SRTM voids.
WITH_NODATA = {"slovenia_lidar_nanholes", "srtm_rainier_voids"}


def difference(quantity: str, got: np.ndarray, want: np.ndarray, valid: np.ndarray):
    """|got - want| on valid texels; for bent normals the angle between them (rad)."""
    got, want = got.astype(np.float64)[valid], want.astype(np.float64)[valid]
    if quantity == "bent_normals":
        return 2 * np.arcsin(np.clip(np.linalg.norm(got - want, axis=-1) / 2, 0, 1))
    return np.abs(got - want)


def assert_close_to_reference(name, quantity, crop, cpu_result, reference_result):
    z, _ = crop(name)
    valid = ~np.isnan(z)
    diff = difference(quantity, cpu_result(name)[quantity], reference_result(name)[quantity], valid)
    assert np.isfinite(diff).all()
    mean, p99 = diff.mean(), np.percentile(diff, 99)
    assert mean <= MEAN_LIMIT and p99 <= P99_LIMIT, (
        f"{name} {quantity}: mean |diff| {mean:.2e} (limit {MEAN_LIMIT}), "
        f"p99 {p99:.2e} (limit {P99_LIMIT}), max {diff.max():.2e}"
    )


@pytest.mark.parametrize("quantity", ["svf", "ao", "openness", "bent_normals"])
def test_slovenia_lidar_quantities_agree_with_reference(
    quantity, crop, cpu_result, reference_result
):
    assert_close_to_reference("slovenia_lidar", quantity, crop, cpu_result, reference_result)


@pytest.mark.parametrize("name", CROPS)
def test_svf_agrees_with_reference_on_every_crop(name, crop, cpu_result, reference_result):
    assert_close_to_reference(name, "svf", crop, cpu_result, reference_result)


@pytest.mark.parametrize("name", sorted(WITH_NODATA))
def test_reference_outputs_are_nan_exactly_at_nodata(name, crop, reference_result):
    z, _ = crop(name)
    nodata = np.isnan(z)
    for quantity, value in reference_result(name).items():
        bad = np.isnan(value).any(axis=-1) if quantity == "bent_normals" else np.isnan(value)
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
