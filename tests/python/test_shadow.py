"""Sun shadows of walls and steps whose shadow is known from the geometry alone."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import hfao

ROWS, COLS, WALL_COL, WALL_HEIGHT = 72, 170, 130, 20.0


def wall_field(kind: str, dx: float, dy: float) -> np.ndarray:
    """Flat ground at 0 with a north-south wall (one column) or step up at WALL_COL."""
    z = np.zeros((ROWS, COLS), np.float32)
    if kind == "wall":
        z[:, WALL_COL] = WALL_HEIGHT
    else:
        z[:, WALL_COL:] = WALL_HEIGHT
    return z


def wall_geometry(azimuth: float, dx: float, dy: float):
    """Per texel: distance along the sun's azimuth to the wall top (inf: never reached).

    The field depends on the column only and rises from 0 at WALL_COL-1 to the top at
    WALL_COL, so the steepest point seen from the ground west of it is the wall top,
    at horizontal distance (x0 - x) / sin(azimuth) along the ray.
    """
    r, c = np.mgrid[0:ROWS, 0:COLS].astype(np.float64)
    east, north = np.sin(azimuth), np.cos(azimuth)
    assert east > 0.1
    run = (WALL_COL - c) * dx  # east distance to the wall
    dist = run / east
    row_at_wall = r - north * dist / dy  # rows grow southwards
    inside = (row_at_wall >= 0) & (row_at_wall <= ROWS - 1)
    west = c < WALL_COL
    dist = np.where(west & inside, dist, np.inf)
    # Texels whose ray leaves the grid close to the wall's row range are ambiguous.
    clear = (
        ~west
        | (row_at_wall >= 2) & (row_at_wall <= ROWS - 3)
        | (row_at_wall < -2)
        | (row_at_wall > ROWS + 1)
    )
    return dist, clear, west


CASES = [
    # azimuth, elevation, (dx, dy)
    (np.pi / 2, 0.3, (1.0, 1.0)),
    (np.pi / 2, 0.6, (1.0, 1.0)),
    (np.pi / 2 + 0.3, 0.35, (1.0, 1.0)),
    (np.pi / 2 - 0.4, 0.5, (1.0, 1.0)),
    (np.pi / 2 + 0.2, 0.3, (2.0, 0.5)),
    (np.pi / 2 - 0.25, 0.45, (0.5, 1.5)),
]


@pytest.mark.parametrize("kind", ["wall", "step"])
@pytest.mark.parametrize(("azimuth", "elevation", "cell"), CASES)
def test_point_sun_shadow_is_zero_exactly_where_the_wall_blocks(kind, azimuth, elevation, cell):
    dx, dy = cell
    z = wall_field(kind, dx, dy)
    shadow = hfao.sun_shadow(z, azimuth, elevation, cell_size=cell)
    assert shadow.shape == z.shape and shadow.dtype == np.float32
    assert set(np.unique(shadow)) <= {0.0, 1.0}
    dist, clear, west = wall_geometry(azimuth, dx, dy)
    reach = WALL_HEIGHT / np.tan(elevation)  # shadow length along the azimuth
    blocked = dist < reach
    # Keep off the shadow's edge by a texel and a half either way.
    edge_margin = 1.5 * np.hypot(dx, dy)
    sure = clear & (np.abs(dist - reach) > edge_margin)
    assert sure.sum() > 0.8 * z.size
    assert blocked[sure].sum() > 500 and (~blocked[sure]).sum() > 500
    expected = np.where(blocked, 0.0, 1.0)
    wrong = sure & (shadow != expected)
    assert not wrong.any(), (
        f"{wrong.sum()} texels wrong, e.g. (row, col) {np.argwhere(wrong)[:5].tolist()}"
    )


def test_point_sun_below_the_horizon_of_a_flat_field_is_zero_and_above_is_one():
    z = np.zeros((30, 40), np.float32)
    np.testing.assert_array_equal(hfao.sun_shadow(z, 1.0, 0.2)[1:-1, 1:-1], 1.0)
    np.testing.assert_array_equal(hfao.sun_shadow(z, 1.0, -0.2)[1:-1, 1:-1], 0.0)


def disk_fraction_above(horizon: np.ndarray, elevation: float, radius: float) -> np.ndarray:
    """Share of a disk (centre `elevation`, `radius`) above a level horizon: a circular segment."""
    t = np.clip((horizon - elevation) / radius, -1.0, 1.0)
    return (np.arccos(t) - t * np.sqrt(1 - t * t)) / np.pi


@pytest.mark.parametrize("kind", ["wall", "step"])
def test_soft_shadow_is_zero_in_the_umbra_one_in_the_open_and_a_disk_segment_between(kind):
    azimuth, elevation, radius = np.pi / 2, 0.4, 0.05
    z = wall_field(kind, 1.0, 1.0)
    soft = hfao.sun_shadow(z, azimuth, elevation, sun_radius=radius)
    assert np.isfinite(soft).all()
    assert soft.min() >= 0.0 and soft.max() <= 1.0
    row = ROWS // 2
    c = np.arange(WALL_COL)
    horizon = np.arctan(WALL_HEIGHT / (WALL_COL - c))  # seen from ground west of the wall
    line = soft[row, :WALL_COL]
    # The disk's strips spread over +-radius/cos(elevation) of azimuth; the wall top
    # is then a little farther away, so widen the umbra / open tests by that.
    spread = np.cos(radius / np.cos(elevation))
    umbra = np.arctan(WALL_HEIGHT * spread / (WALL_COL - c)) > elevation + radius + 0.01
    open_sky = horizon < elevation - radius - 0.01
    assert umbra.sum() > 10 and open_sky.sum() > 10
    np.testing.assert_array_equal(line[umbra], 0.0)
    np.testing.assert_array_equal(line[open_sky], 1.0)
    penumbra = ~umbra & ~open_sky
    assert ((line[penumbra] > 0) & (line[penumbra] < 1)).sum() >= 3
    # The visible share shrinks monotonically towards the wall...
    assert (np.diff(line) <= 1e-6).all()
    # ... and is the disk's segment above the wall top: 16 strips of the disk, 3.4e-3
    # off the segment where the edge crosses it (measured 2026-12, CPU and reference).
    want = disk_fraction_above(horizon, elevation, radius)
    np.testing.assert_allclose(line, want, rtol=0, atol=7e-3)
    # East of the wall nothing blocks an eastern sun.
    np.testing.assert_array_equal(soft[:, WALL_COL + 1 : -1], 1.0)


def ridge_field():
    """Flat ground with a ridge 10 texels east of the centre and one 10 texels north."""
    z = np.zeros((41, 41), np.float32)
    z[:, 30] = 15.0  # east of (20, 20)
    z[10, :] = 15.0  # north of (20, 20)
    return z


def test_sun_azimuth_is_clockwise_from_north_with_north_at_row_zero():
    z = ridge_field()
    low = 0.3  # well below the ridges' atan(15/10) ~ 0.98 rad
    centre = (20, 20)
    assert hfao.sun_shadow(z, np.pi / 2, low)[centre] == 0.0  # sun in the east: ridge shadows
    assert hfao.sun_shadow(z, 3 * np.pi / 2, low)[centre] == 1.0  # sun in the west
    assert hfao.sun_shadow(z, 0.0, low)[centre] == 0.0  # sun in the north: ridge shadows
    assert hfao.sun_shadow(z, np.pi, low)[centre] == 1.0  # sun in the south
    # Azimuths outside [0, 2pi) wrap.
    assert hfao.sun_shadow(z, np.pi / 2 - 2 * np.pi, low)[centre] == 0.0
    assert hfao.sun_shadow(z, -np.pi / 2, low)[centre] == 1.0


def test_horizon_directions_are_clockwise_from_north():
    z = ridge_field()
    g = hfao.horizon_angles(z, directions=4)  # north, east, south, west
    r, c = 20, 20
    np.testing.assert_allclose(g[0, r, c], np.arctan(15 / 10), atol=1e-6)  # north ridge
    np.testing.assert_allclose(g[1, r, c], np.arctan(15 / 10), atol=1e-6)  # east ridge
    np.testing.assert_allclose(g[2, r, c], 0.0, atol=1e-6)
    np.testing.assert_allclose(g[3, r, c], 0.0, atol=1e-6)


def test_shadow_of_nodata_texels_is_nan_and_nodata_casts_no_shadow():
    z = wall_field("wall", 1.0, 1.0)
    z[30:40, WALL_COL] = np.nan  # a gap in the wall
    z[5, 5] = np.nan
    shadow = hfao.sun_shadow(z, np.pi / 2, 0.3)
    np.testing.assert_array_equal(np.isnan(shadow), np.isnan(z))
    assert shadow[35, WALL_COL - 5] == 1.0  # sunlight passes through the gap
    assert shadow[10, WALL_COL - 5] == 0.0


@pytest.mark.parametrize("names", [("svf", "ao", "shadow"), ("openness", "bent_normals", "shadow")])
def test_shadow_with_sky_quantities_in_one_sweep_equals_separate_calls(crop, names):
    # compute() sweeps the sun's strips with the sky's directions (one GPU launch);
    # each set weighs nothing in the other's sums, so the CPU gives the same bits.
    z, cell = crop("slovenia_lidar_nanholes")
    kw = dict(cell_size=cell, directions=16, sun_azimuth=2.0, sun_elevation=0.3, sun_radius=0.01)
    together = hfao.compute(z, names, **kw)
    apart = {**hfao.compute(z, names[:-1], **kw), **hfao.compute(z, ("shadow",), **kw)}
    for q in names:
        np.testing.assert_array_equal(together[q], apart[q], err_msg=q)


def smooth_bowl(side: int) -> np.ndarray:
    """A deep round bowl: high horizons (about 75 degrees from its floor), smooth in
    azimuth, so that 16 strips sample them well."""
    r, c = np.mgrid[0:side, 0:side] - (side - 1) / 2
    return (30.0 * (1 - np.exp(-(r**2 + c**2) / (2 * (side / 6) ** 2)))).astype(np.float32)


def cap_fraction_visible(horizons: np.ndarray, azimuth, elevation, radius, samples=20000):
    """Monte-Carlo share of the sun's cap above horizons (D, H, W) of D even
    azimuths, sampled uniformly on the sphere: independent of the strips."""
    rng = np.random.default_rng(11)
    cos_a = 1 - rng.random(samples) * (1 - np.cos(radius))
    a, b = np.arccos(cos_a), 2 * np.pi * rng.random(samples)

    def unit(az, e):
        return np.array([np.cos(e) * np.sin(az), np.cos(e) * np.cos(az), np.sin(e)])

    s = unit(azimuth, elevation)
    t1 = np.cross(s, [0.0, 0.0, 1.0])
    t1 = t1 / np.linalg.norm(t1) if np.linalg.norm(t1) > 1e-9 else np.array([1.0, 0, 0])
    t2 = np.cross(s, t1)
    p = np.cos(a)[:, None] * s + np.sin(a)[:, None] * (
        np.cos(b)[:, None] * t1 + np.sin(b)[:, None] * t2
    )
    e = np.arcsin(np.clip(p[:, 2], -1, 1))
    d = horizons.shape[0]
    k = np.round(np.arctan2(p[:, 0], p[:, 1]) % (2 * np.pi) / (2 * np.pi) * d).astype(int) % d
    return (e[:, None, None] > horizons[k]).mean(axis=0)


@pytest.mark.parametrize(("elevation", "radius"), [(np.pi / 2, 0.3), (1.3, 0.3), (1.2, 0.3),
                                                   (1.0, 0.2), (0.5, 0.4)])  # fmt: skip
def test_a_large_or_high_sun_disk_is_seen_as_its_cap(elevation, radius):
    # The strips used to spread over radius / cos(elevation) of azimuth, flat: near
    # the zenith 0.47 for 0.35 at 1.3 rad, and a zenith sun's shadow depended on its
    # azimuth. Now each strip is the cap's exact chord, weighed by solid angle.
    z = smooth_bowl(24)
    horizons = hfao.horizon_angles(z, directions=360, backend="reference")
    for azimuth in (0.7, 2.9):
        want = cap_fraction_visible(horizons, azimuth, elevation, radius)
        for backend in ("cpu", "reference"):
            got = hfao.sun_shadow(z, azimuth, elevation, radius, backend=backend)
            # 16 strips against 20000 samples: measured mean 0.0009-0.0017, max
            # 0.008-0.053 (before: mean 0.0034-0.016, max 0.05-0.125).
            diff = np.abs(got - want)
            assert diff.mean() <= 0.0025 and diff.max() <= 0.06, (backend, diff.mean(), diff.max())


def test_a_sun_at_the_zenith_casts_the_same_shadow_from_every_azimuth():
    z = smooth_bowl(30)
    shadows = [hfao.sun_shadow(z, az, np.pi / 2, 0.3) for az in (0.0, 1.0, np.pi)]
    for s in shadows[1:]:  # the strips turn with the azimuth: measured 0.006 (before: 0.07)
        np.testing.assert_allclose(s, shadows[0], rtol=0, atol=0.01)
    np.testing.assert_allclose(shadows[0], shadows[0][::-1, ::-1], rtol=0, atol=1e-6)


@pytest.mark.parametrize("radius", [1e-8, 1e-6, 1e-4, 0.00465, 0.05])
def test_a_sun_disk_at_or_near_the_zenith_lights_open_ground(radius):
    # A tropical noon sun (radius 0.00465, just over the zenith) gave NaN everywhere:
    # its chords' sines rounded to one float32, 0 / 0. Radii under ~1.5e-8 gave NaN
    # too (every chord of width 0, weights 0 / 0).
    z = np.zeros((6, 6), np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for elevation in (np.pi / 2 - 0.0045, np.pi / 2 - radius, np.pi / 2, 0.3):
            for backend in ("cpu", "reference"):
                s = hfao.sun_shadow(z, 0.3, elevation, radius, backend=backend)
                np.testing.assert_allclose(s, 1.0, rtol=0, atol=1e-6, err_msg=backend)


@pytest.mark.parametrize("radius", [0.00465, 0.01, 0.05, 0.3])
def test_a_soft_sun_over_open_ground_lights_it_fully_exactly(radius):
    # A flat texture under a high sun came out 0.99999994, not 1: the strips' float32
    # weights summed to an ulp under one, so a `shadow < 1` mask took in every texel.
    z = np.zeros((12, 12), np.float32)
    for azimuth, elevation in ((1.0, 0.5), (0.3, 0.9), (4.0, 1.2), (2.0, np.pi / 2)):
        for backend in ("cpu", "reference"):
            s = hfao.sun_shadow(z, azimuth, elevation, radius, boundary="wrap", backend=backend)
            np.testing.assert_array_equal(s, 1.0, err_msg=(backend, azimuth, elevation))


def steep_fbm(n: int = 96, relief: float = 40.0, seed: int = 7) -> np.ndarray:
    """Rough terrain (spectral fBm) whose shadow edges run every way across the lines."""
    rng = np.random.default_rng(seed)
    k = np.fft.fftfreq(n)[:, None] ** 2 + np.fft.fftfreq(n)[None, :] ** 2
    k[0, 0] = 1.0
    z = np.real(np.fft.ifft2(np.fft.fft2(rng.standard_normal((n, n))) * k**-1.2))
    return ((z - z.min()) / np.ptp(z) * relief).astype(np.float32)


@pytest.mark.parametrize(
    "azimuth, radius, mean_limit, flipped_limit",
    [
        # The nearer line alone (before blending both): 2.6e-3 and 8.0e-3 soft,
        # 3.5e-3 flipped for the point sun. Blended: 1.05e-3, 2.7e-3 and 3.3e-4.
        (110.0, 0.005, 1.6e-3, 4e-3),
        (160.0, 0.0, 1e-3, 1e-3),
    ],
)
def test_shadow_edges_across_the_lines_follow_the_texels_own_rays(
    azimuth, radius, mean_limit, flipped_limit
):
    # A texel's ray runs between two sweep lines; a shadow's edge between them used to
    # take the nearer line's side whole (texels off by ~1 in dotted rows along edges).
    z = steep_fbm()
    kw = dict(sun_azimuth=np.radians(azimuth), sun_elevation=0.25, sun_radius=radius)
    got = hfao.compute(z, ("shadow",), backend="cpu", **kw)["shadow"]
    want = hfao.compute(z, ("shadow",), backend="reference", **kw)["shadow"]
    assert 0.2 < (want < 0.5).mean() < 0.8  # edges to get right, not all lit or dark
    diff = np.abs(got.astype(np.float64) - want)
    assert diff.mean() <= mean_limit, f"mean |diff| {diff.mean():.2e}"
    assert (diff > 0.1).mean() <= flipped_limit, f"{(diff > 0.1).mean():.2e} flipped"
