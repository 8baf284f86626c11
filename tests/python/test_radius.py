"""Radius-limited horizons (max_distance): exact windows, agreement with the
reference at equal radius, and the properties any radius must have."""

from __future__ import annotations

import numpy as np
import pytest
from test_reference import assert_within, difference

import hfao

#: Radii of the issue, in cells.
RADII = (10, 100, 1000)

#: Regression limits (mean, p99) of |CPU - reference| per (crop, quantity, radius in
#: cells), D = 16: about twice what was measured (2026-12), rounded up; measured in
#: the comments. The issue's bound (test_reference.SPEC_MEAN, SPEC_P99) is checked
#: beside them.
LIMITS = {
    ("slovenia_lidar", "svf", 10): (5e-4, 4e-3),  # 2.1e-4, 1.6e-3
    ("slovenia_lidar", "openness", 10): (7e-4, 5e-3),  # 3.1e-4, 2.1e-3
    ("slovenia_lidar", "ao", 10): (1e-4, 1.5e-3),  # 4.9e-5, 6.3e-4
    ("slovenia_lidar", "svf", 100): (4e-4, 3e-3),  # 1.8e-4, 1.4e-3
    ("slovenia_lidar", "openness", 100): (5e-4, 4e-3),  # 2.3e-4, 1.6e-3
    ("slovenia_lidar", "ao", 100): (9e-5, 1.5e-3),  # 4.3e-5, 5.3e-4
    ("slovenia_lidar", "svf", 1000): (4e-4, 3e-3),  # 1.7e-4, 1.4e-3
    ("slovenia_lidar", "openness", 1000): (5e-4, 4e-3),  # 2.2e-4, 1.6e-3
    ("slovenia_lidar", "ao", 1000): (9e-5, 1.5e-3),  # 4.2e-5, 5.2e-4
    ("minnesota_lidar", "svf", 10): (4e-4, 3e-3),  # 1.7e-4, 1.0e-3
    ("minnesota_lidar", "openness", 10): (6e-4, 3e-3),  # 2.7e-4, 1.4e-3
    ("minnesota_lidar", "ao", 10): (8e-5, 7e-4),  # 3.8e-5, 3.2e-4
    ("minnesota_lidar", "svf", 100): (4e-4, 2e-3),  # 1.6e-4, 8.8e-4
    ("minnesota_lidar", "openness", 100): (5e-4, 3e-3),  # 2.3e-4, 1.2e-3
    ("minnesota_lidar", "ao", 100): (1e-4, 7e-4),  # 4.7e-5, 3.3e-4
    ("minnesota_lidar", "svf", 1000): (4e-4, 2e-3),  # 1.6e-4, 8.8e-4
    ("minnesota_lidar", "openness", 1000): (5e-4, 3e-3),  # 2.2e-4, 1.2e-3
    ("minnesota_lidar", "ao", 1000): (1e-4, 7e-4),  # 4.6e-5, 3.3e-4
    ("srtm_rainier_voids", "svf", 10): (3e-3, 0.02),  # 1.2e-3, 8.3e-3
    ("srtm_rainier_voids", "openness", 10): (5e-3, 0.03),  # 2.3e-3, 0.012
    ("srtm_rainier_voids", "ao", 10): (2e-3, 0.015),  # 8.3e-4, 7.1e-3
    ("srtm_rainier_voids", "svf", 100): (2e-3, 0.015),  # 9.1e-4, 5.4e-3
    ("srtm_rainier_voids", "openness", 100): (3e-3, 0.015),  # 1.3e-3, 6.6e-3
    ("srtm_rainier_voids", "ao", 100): (1.5e-3, 9e-3),  # 6.1e-4, 4.3e-3
    ("srtm_rainier_voids", "svf", 1000): (2e-3, 0.015),  # 9.0e-4, 5.4e-3
    ("srtm_rainier_voids", "openness", 1000): (3e-3, 0.015),  # 1.3e-3, 6.6e-3
    ("srtm_rainier_voids", "ao", 1000): (1.5e-3, 9e-3),  # 6.0e-4, 4.3e-3
}


@pytest.fixture(scope="module")
def radius_results(crop):
    """(name, radius in cells) -> (cpu, reference) quantities at that radius."""
    cache: dict = {}

    def get(name: str, cells: int):
        key = (name, cells)
        if key not in cache:
            z, cell = crop(name)
            kwargs = dict(cell_size=cell, directions=16, max_distance=cells * min(cell))
            cache[key] = tuple(
                hfao.compute(z, ("svf", "openness", "ao"), backend=b, **kwargs)
                for b in ("cpu", "reference")
            )
        return cache[key]

    return get


@pytest.mark.parametrize("cells", RADII)
@pytest.mark.parametrize("name", ["slovenia_lidar", "minnesota_lidar", "srtm_rainier_voids"])
@pytest.mark.parametrize("quantity", ["svf", "openness", "ao"])
def test_radius_limited_quantities_agree_with_reference(
    name, cells, quantity, crop, radius_results
):
    z, _ = crop(name)
    got, want = radius_results(name, cells)
    diff = difference(quantity, got[quantity], want[quantity], ~np.isnan(z))
    assert_within(diff, LIMITS[name, quantity, cells], f"{name} R={cells} {quantity}", spec=True)


def test_a_small_radius_changes_the_answer(crop, radius_results):
    # Guards the test above: at 10 cells the reference itself differs from the
    # unlimited one, so agreeing with it means the radius was honoured.
    z, cell = crop("slovenia_lidar")
    unlimited = hfao.compute(z, "openness", cell_size=cell, directions=16, backend="reference")
    _, at_10 = radius_results("slovenia_lidar", 10)
    assert np.nanmean(np.abs(at_10["openness"] - unlimited["openness"])) > 0.01


@pytest.mark.parametrize("near_field", [0, 4])
def test_horizon_never_drops_as_the_radius_grows(near_field):
    # The sweep's point at the radius counts only up to the crossing after it, which
    # every longer radius sees: nested windows, so exactly. (The reference's march
    # samples the radius itself, which a longer march steps past: nested only to
    # within its step.)
    rng = np.random.default_rng(3)
    z = rng.normal(size=(48, 56)).cumsum(axis=0).cumsum(axis=1).astype(np.float32) / 10
    radii = [0.5, 1.0, 1.7, 3.0, 4.5, 7.0, 12.0, 30.0, None]
    kw = dict(directions=12, cell_size=(1.0, 1.3), near_field=near_field)
    horizons = [hfao.horizon_angles(z, max_distance=r, **kw) for r in radii]
    for near, far in zip(horizons, horizons[1:]):
        assert (far >= near).all()
    assert (horizons[-1] > horizons[0]).any()


def test_a_radius_longer_than_the_field_is_unlimited():
    rng = np.random.default_rng(4)
    z = rng.random((40, 30)).astype(np.float32) * 5
    kw = dict(directions=16, cell_size=2.0)
    np.testing.assert_array_equal(
        hfao.horizon_angles(z, max_distance=1e6, **kw), hfao.horizon_angles(z, **kw)
    )


@pytest.mark.parametrize("near_field", [0, 1, 4, 12, 24])
@pytest.mark.parametrize("azimuth", [0, 90, 180, 270])
def test_a_wall_is_seen_exactly_from_within_reach(near_field, azimuth):
    # A wall 5 high at 20 cells from texel (30, 30) in the direction of `azimuth`.
    z = np.zeros((61, 61), np.float32)
    step = {0: (-1, 0), 90: (0, 1), 180: (1, 0), 270: (0, -1)}[azimuth]
    z[30 + 20 * step[0], 30 + 20 * step[1]] = 5.0
    d = {0: 0, 90: 1, 180: 2, 270: 3}[azimuth]  # index of the azimuth among 4
    for radius in (19.0, 19.999, 20.0, 25.0):
        g = hfao.horizon_angles(z, directions=4, max_distance=radius, near_field=near_field)
        if radius >= 20:
            expected = np.arctan(5.0 / 20)
        elif near_field >= 20:  # the radius ends in the near field: the surface there
            expected = np.arctan(5.0 * (radius - 19) / radius)
        else:  # the far field's window counts whole steps
            expected = 0.0
        np.testing.assert_allclose(g[d, 30, 30], expected, atol=1e-6, err_msg=f"R={radius}")


@pytest.mark.parametrize("lanes", [1, 2])
def test_cpu_simd_levels_agree_under_a_radius(crop, lanes):
    # Every lane width runs the same windowed hull: bit for bit. The core lowers a
    # level this processor lacks to one it has, which would compare scalar with itself.
    from hfao import _backends, _core

    if _core.cpu_lanes(lanes) != lanes:
        pytest.skip(f"this processor has no lanes of level {lanes}")
    z, cell = crop("slovenia_lidar")
    sweep = _backends.Sweep.uniform(12)
    outs = []
    for simd in (0, lanes):
        svf = np.empty_like(z)
        args = (sweep.azimuths, sweep.weights, sweep.sun_low, sweep.sun_high, sweep.sun_weight)
        _core.sweep_cpu(z, *cell, *args, None, svf, None, None, None, None, 4, 0, simd, 37.0)
        outs.append(svf)
    np.testing.assert_array_equal(outs[1], outs[0])


@pytest.mark.parametrize(
    ("bad", "error", "match"),
    [
        (0, ValueError, "max_distance must be positive"),
        (-3.0, ValueError, "max_distance must be positive"),
        (float("nan"), ValueError, "max_distance must be positive"),
        ("10", TypeError, "max_distance must be a number"),
    ],
)
def test_max_distance_must_be_a_positive_number(bad, error, match):
    with pytest.raises(error, match=match):
        hfao.sky_view_factor(np.zeros((8, 8)), max_distance=bad)


@pytest.mark.parametrize("cell", [(1.0, 1.0), (1.0, 1.7)])
def test_a_tile_with_its_halo_reproduces_the_whole_field(crop, cell):
    # The seam-free tiling that out-of-core runs build on: a tile cut out with a
    # halo of the radius, swept with the whole field's lines (placement), equals
    # the whole field's answer on the tile.
    from hfao import _backends

    z, _ = crop("slovenia_lidar")
    radius = 9.0
    sweep = _backends.Sweep.uniform(16)
    options = dict(threads=0, near_field=4, max_distance=radius)
    outputs = {"svf", "ao", "horizon"}
    whole = _backends.cpu(z, *cell, sweep, outputs, placement=(0, 0, 0, 0), **options)
    halo_r, halo_c = int(np.ceil(radius / cell[1])) + 2, int(np.ceil(radius / cell[0])) + 2
    r0, r1, c0, c1 = 50, 101, 37, 120  # the tile
    part = np.ascontiguousarray(z[r0 - halo_r : r1 + halo_r, c0 - halo_c : c1 + halo_c])
    placed = (r0 - halo_r, c0 - halo_c, *z.shape)
    tile = _backends.cpu(part, *cell, sweep, outputs, placement=placed, **options)
    inner = (slice(halo_r, halo_r + r1 - r0), slice(halo_c, halo_c + c1 - c0))
    for q in ("svf", "ao"):
        np.testing.assert_allclose(tile[q][inner], whole[q][r0:r1, c0:c1], atol=1e-6, err_msg=q)
    np.testing.assert_allclose(
        tile["horizon"][:, inner[0], inner[1]], whole["horizon"][:, r0:r1, c0:c1], atol=1e-6
    )
    # Without the placement the tile's lines fall elsewhere: the test can tell.
    alone = _backends.cpu(part, *cell, sweep, outputs, placement=(0, 0, 0, 0), **options)
    assert np.abs(alone["svf"][inner] - whole["svf"][r0:r1, c0:c1]).max() > 1e-4


#: Annulus windows (min_distance, max_distance) and their (mean, p99) openness limits,
#: about twice what was measured (2026-12), measured in the comments.
WINDOWS = {
    (0.0, None): (5e-4, 3e-3),  # 2.2e-4, 1.2e-3
    (3.0, None): (2e-3, 8e-3),  # 7.8e-4, 3.5e-3
    (7.5, None): (1.5e-3, 5e-3),  # 6.4e-4, 2.4e-3
    (20.0, 60.0): (2e-3, 6e-3),  # 9.4e-4, 2.6e-3
    (2.0, 9.0): (3e-3, 7e-3),  # 1.1e-3, 3.4e-3
}


@pytest.mark.parametrize("window", list(WINDOWS))
def test_an_annulus_of_distances_agrees_with_the_reference(crop, window):
    # min_distance (private to the backends): the far part of an out-of-core run.
    from hfao import _backends

    z, cell = crop("minnesota_lidar")
    lo, hi = window
    sweep = _backends.Sweep.uniform(16)
    options = dict(
        threads=0,
        near_field=4,
        max_distance=np.inf if hi is None else hi,
        min_distance=lo,
        placement=(0, 0, 0, 0),
    )
    got = _backends.cpu(z, *cell, sweep, {"openness", "horizon"}, **options)
    want = _backends.reference(z, *cell, sweep, {"openness"}, **options)
    diff = difference("openness", got["openness"], want["openness"], ~np.isnan(z))
    assert_within(diff, WINDOWS[window], f"window {window}", spec=True)
    if lo > 0:  # the nearer terrain is ignored: horizons drop where it rose highest
        full = _backends.cpu(z, *cell, sweep, {"horizon"}, **{**options, "min_distance": 0.0})
        assert np.mean(got["horizon"] < full["horizon"] - 0.01) > 0.05


def test_a_radius_between_samples_sees_the_surface_up_to_it():
    # A post two cells east: the surface rises towards it from one cell on, so any
    # radius past one cell sees part of the rise (the sweep counted whole steps only).
    z = np.zeros((5, 9), np.float32)
    z[2, 6] = 10.0
    for radius in (1.5, 1.9, 1.99):
        expected = np.arctan(10.0 * (radius - 1) / radius)
        for backend in ("cpu", "reference"):
            g = hfao.horizon_angles(z, directions=4, max_distance=radius, backend=backend)
            np.testing.assert_allclose(g[1, 2, 4], expected, rtol=1e-6, err_msg=backend)


@pytest.mark.parametrize("radius", [1e-9, 0.5, 1.5, 2.5, 3.7])
def test_short_radii_agree_with_the_reference(crop, radius):
    # Radii that end inside the near field: the point at the radius itself counts.
    # (Before: SVF mean 0.0007-0.0011 off at 0.5-2.5 cells on this crop.)
    z, cell = crop("slovenia_lidar")
    z = z[:40, :40]
    kw = dict(directions=16, max_distance=radius, cell_size=cell)
    svf = hfao.sky_view_factor(z, **kw)
    ref = hfao.sky_view_factor(z, backend="reference", **kw)
    diff = np.abs(svf - ref)[2:-2, 2:-2]
    assert diff.mean() <= 2e-4 and diff.max() <= 0.005, (diff.mean(), diff.max())


def test_a_radius_shorter_than_a_cell_is_exact_at_any_height():
    # The rise at the radius was formed from absolute float32 heights: at 1000 m
    # and R = 1e-4 cells it came out 0.12 rad off (the same field at 0 was right).
    z = np.array([[0, 1, 3], [2, 0, 1], [2, 2, 3]], np.float32)
    for base in (0.0, 1000.0):
        for radius in (1e-4, 0.3):
            kw = dict(directions=8, max_distance=radius)
            g = hfao.horizon_angles(z + np.float32(base), **kw)[:, 1, 1]
            ref = hfao.horizon_angles(z + np.float32(base), backend="reference", **kw)[:, 1, 1]
            # Measured 2.4e-7 rad at most (float32 rounding; was 2e-5, 80x that).
            np.testing.assert_allclose(g, ref, atol=1e-6, err_msg=f"base {base}, R {radius}")


def test_horizons_stay_nested_for_radii_inside_one_cell():
    # Two radii between the same two crossings: the longer one sees the stretch of
    # the shorter and more (the parabola's turn included). Before, the point at each
    # radius alone counted, and a plane at 2.0000001 and 2.3 cells dropped by rounding.
    rng = np.random.default_rng(1)
    r, c = np.mgrid[0:19, 0:13]
    plane = (0.37 * c - 0.81 * r + 2).astype(np.float32)
    a = hfao.horizon_angles(plane, directions=4, max_distance=2.0000001, near_field=12)
    b = hfao.horizon_angles(plane, directions=4, max_distance=2.3, near_field=12)
    assert (b >= a).all()
    for _ in range(12):
        h, w = rng.integers(6, 14, 2)
        z = (1000 + rng.normal(size=(h, w)) * rng.choice([0.1, 1, 3])).astype(np.float32)
        cell = (float(rng.choice([1, 0.5, 0.1])), float(rng.choice([1, 1.3, 3])))
        kw = dict(directions=int(rng.choice([4, 7, 16])), near_field=int(rng.choice([2, 4, 12])),
                  cell_size=cell)  # fmt: skip
        horizons = [hfao.horizon_angles(z, max_distance=float(R), **kw)
                    for R in np.sort(rng.uniform(0.01, 6, 6))]  # fmt: skip
        for near, far in zip(horizons, horizons[1:]):
            assert (far >= near).all()
