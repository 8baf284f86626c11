"""Fields whose quantities are known in closed form: planes and a V-shaped valley.

The expected values are the discrete sums at the D = 64 azimuths the sweep uses
(svf = 1 - mean sin(max(g, 0)), see src/core/quantities.h), so what is left is
float32 rounding: the tolerances are about twice the worst error measured over
both backends (2026-12, CPU and reference alike).
"""

from __future__ import annotations

import numpy as np
import pytest

import hfao

D = 64
AZIMUTHS = 2 * np.pi * np.arange(D) / D

#: Per quantity: about twice the worst |got - expected| measured on these fields.
TOL_HORIZON = 1.5e-5  # rad; measured 6.6e-6 (tilted plane, CPU), 4.5e-6 (reference)
TOL_BENT = 6e-6  # per component; measured 2.6e-6 (tilted plane, CPU), 2.5e-6 (reference)
TOL_SVF = 3e-6  # measured 1.3e-6 (tilted plane), 7.2e-7 (flat, reference)
TOL_AO = 5e-7  # measured 2.4e-7 (tilted plane, CPU)
TOL_OPENNESS = 1e-6  # rad; measured 3.6e-7 (flat, CPU: float32 pi/2)


@pytest.fixture(params=["cpu", "reference"])
def backend(request):
    """Both the sweep and the brute-force ray march must meet the closed forms."""
    return request.param


def world_xy(rows: int, cols: int, dx: float, dy: float):
    """East and north coordinates (map units) of texel centres: row 0 north, col 0 west."""
    r, c = np.mgrid[0:rows, 0:cols].astype(np.float64)
    return c * dx, -r * dy


def plane(rows, cols, dx, dy, a, b):
    """z = a * east + b * north, float32."""
    x, y = world_xy(rows, cols, dx, dy)
    return (a * x + b * y).astype(np.float32)


def interior(arr, margin):
    return arr[..., margin:-margin, margin:-margin]


CELLS = [(1.0, 1.0), (2.0, 0.5), (30.0, 90.0)]
SLOPES = [(0.3, 0.0), (0.0, -0.5), (0.4, 0.7), (-1.2, 0.25), (2.0, -1.5), (-0.05, -0.02)]


@pytest.mark.parametrize("height", [0.0, 1234.5])
@pytest.mark.parametrize("cell", [(1.0, 1.0), (3.0, 0.25)])
def test_flat_plane_has_unit_svf_and_ao_everywhere(height, cell, backend):
    z = np.full((33, 47), height, np.float32)
    out = hfao.compute(z, ("svf", "ao"), cell_size=cell, directions=D, backend=backend)
    np.testing.assert_allclose(out["svf"], 1.0, rtol=0, atol=TOL_SVF)
    np.testing.assert_allclose(out["ao"], 1.0, rtol=0, atol=TOL_AO)


def test_flat_plane_interior_has_openness_half_pi(backend):
    z = np.full((30, 40), 7.0, np.float32)
    op = hfao.openness(z, directions=D, backend=backend)
    np.testing.assert_allclose(interior(op, 1), np.pi / 2, rtol=0, atol=TOL_OPENNESS)
    # ... and nothing is ever above the horizon of a flat plane.
    negative = hfao.openness(z, negative=True, directions=D, backend=backend)
    np.testing.assert_allclose(negative[1:-1, 1:-1], np.pi / 2, rtol=0, atol=TOL_OPENNESS)


def outward(row: int, col: int, rows: int, cols: int) -> np.ndarray:
    """Azimuths (of AZIMUTHS) in which a ray from (row, col) leaves the grid at once."""
    east, north = np.sin(AZIMUTHS), np.cos(AZIMUTHS)
    east[np.abs(east) < 1e-9] = 0.0
    north[np.abs(north) < 1e-9] = 0.0
    out = np.zeros(D, bool)
    if col == cols - 1:
        out |= east > 0
    if col == 0:
        out |= east < 0
    if row == 0:
        out |= north > 0
    if row == rows - 1:
        out |= north < 0
    return out


@pytest.mark.parametrize("cell", [(1.0, 1.0), (2.0, 0.5)])
def test_flat_field_edge_texels_see_minus_half_pi_looking_out(cell, backend):
    rows, cols = 21, 26
    z = np.full((rows, cols), 3.0, np.float32)
    g = hfao.horizon_angles(z, cell_size=cell, directions=D, backend=backend)
    assert g.shape == (D, rows, cols)
    texels = [
        (10, cols - 1),
        (10, 0),
        (0, 13),
        (rows - 1, 13),
        (0, 0),
        (0, cols - 1),
        (rows - 1, 0),
        (rows - 1, cols - 1),
    ]
    for row, col in texels:
        out = outward(row, col, rows, cols)
        assert out.any() and not out.all()
        np.testing.assert_allclose(
            g[out, row, col],
            -np.pi / 2,
            rtol=0,
            atol=TOL_HORIZON,
            err_msg=f"texel {(row, col)} looking out",
        )
        np.testing.assert_allclose(
            g[~out, row, col],
            0.0,
            rtol=0,
            atol=TOL_HORIZON,
            err_msg=f"texel {(row, col)} looking along/into the field",
        )
    np.testing.assert_allclose(interior(g, 1), 0.0, rtol=0, atol=TOL_HORIZON)


def test_flat_plane_bent_normals_point_up(backend):
    z = np.full((25, 31), -40.0, np.float32)
    bent = hfao.bent_normals(z, directions=D, backend=backend)
    assert bent.shape == (25, 31, 3)
    up = np.broadcast_to([0.0, 0.0, 1.0], bent.shape)
    np.testing.assert_allclose(bent, up, rtol=0, atol=TOL_BENT)


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("slope", SLOPES)
def test_tilted_plane_has_unit_ao_everywhere(slope, cell, backend):
    z = plane(40, 52, *cell, *slope)
    ao = hfao.ambient_occlusion(z, cell_size=cell, directions=D, backend=backend)
    np.testing.assert_allclose(ao, 1.0, rtol=0, atol=TOL_AO)


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("slope", SLOPES)
def test_tilted_plane_bent_normal_is_the_plane_normal(slope, cell, backend):
    a, b = slope
    z = plane(40, 52, *cell, a, b)
    bent = hfao.bent_normals(z, cell_size=cell, directions=D, backend=backend)
    normal = np.array([-a, -b, 1.0]) / np.sqrt(1 + a * a + b * b)  # (east, north, up)
    np.testing.assert_allclose(bent, np.broadcast_to(normal, bent.shape), rtol=0, atol=TOL_BENT)


def plane_horizon(a: float, b: float) -> np.ndarray:
    """g per azimuth on z = a*east + b*north: the plane's own elevation along the ray."""
    return np.arctan(a * np.sin(AZIMUTHS) + b * np.cos(AZIMUTHS))


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("slope", SLOPES)
def test_tilted_plane_horizon_is_the_plane_itself(slope, cell, backend):
    # Away from the borders every ray meets the plane, at the plane's own elevation.
    z = plane(40, 52, *cell, *slope)
    g = interior(hfao.horizon_angles(z, cell_size=cell, directions=D, backend=backend), 2)
    want = np.broadcast_to(plane_horizon(*slope)[:, None, None], g.shape)
    np.testing.assert_allclose(g, want, rtol=0, atol=TOL_HORIZON)


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("slope", SLOPES)
def test_tilted_plane_svf_is_one_minus_mean_sine_of_its_slope(slope, cell, backend):
    z = plane(40, 52, *cell, *slope)
    svf = interior(hfao.sky_view_factor(z, cell_size=cell, directions=D, backend=backend), 2)
    want = 1 - np.mean(np.sin(np.maximum(plane_horizon(*slope), 0.0)))
    np.testing.assert_allclose(svf, want, rtol=0, atol=TOL_SVF)


def v_valley(beta_deg: float, rows: int, half: int, dx: float, dy: float):
    """z = tan(beta) * |x - x0|, the crease along column `half` (a texel centre)."""
    x, _ = world_xy(rows, 2 * half + 1, dx, dy)
    return (np.tan(np.radians(beta_deg)) * np.abs(x - half * dx)).astype(np.float32)


def crease_slopes(beta_deg: float) -> np.ndarray:
    """tan(g) per azimuth on the crease: the facing wall rises at tan(beta) |sin(phi)|
    per unit distance along the ray, at one elevation all the way."""
    return np.tan(np.radians(beta_deg)) * np.abs(np.sin(AZIMUTHS))


@pytest.mark.parametrize("cell", [(1.0, 1.0), (2.0, 0.5), (0.5, 3.0)])
@pytest.mark.parametrize("beta_deg", [20.0, 35.0])
def test_v_valley_crease_has_closed_form_svf_and_ao(beta_deg, cell, backend):
    rows, half = 48, 40
    z = v_valley(beta_deg, rows, half, *cell)
    out = hfao.compute(z, ("svf", "ao"), cell_size=cell, directions=D, backend=backend)
    m = crease_slopes(beta_deg)
    # The D-direction sums of the definitions: on the crease the normal is up (the
    # central difference across it is 0), so ao = mean cos^2(g) = mean 1 / (1 + m^2).
    # The integrals they approach are 1 - 2 beta / pi and cos(beta): at D = 64 svf's
    # sum is 1.9e-4 (20 deg) and 3.6e-4 (35 deg) off its integral, |sin| having kinks;
    # ao's smooth periodic sum equals cos(beta) to rounding.
    svf = 1 - np.mean(np.sin(np.arctan(m)))
    ao = np.mean(1 / (1 + m * m))
    crease = slice(8, rows - 8), half
    np.testing.assert_allclose(out["svf"][crease], svf, rtol=0, atol=TOL_SVF)
    np.testing.assert_allclose(out["ao"][crease], ao, rtol=0, atol=TOL_AO)


@pytest.mark.parametrize("beta_deg", [20.0, 35.0])
def test_v_valley_crease_horizon_is_the_facing_wall(beta_deg, backend):
    rows, half = 48, 40
    z = v_valley(beta_deg, rows, half, 1.0, 1.0)
    g = hfao.horizon_angles(z, directions=D, backend=backend)
    want = np.arctan(crease_slopes(beta_deg))
    got = g[:, 8 : rows - 8, half]
    np.testing.assert_allclose(
        got, np.broadcast_to(want[:, None], got.shape), rtol=0, atol=TOL_HORIZON
    )


def test_reference_sees_a_wall_at_the_grid_edge_up_to_the_edge():
    # A wall along the north edge (row 0 at h, the rest 0), seen from two rows south
    # of it: along the ray the surface rises as h (d cos(phi) / dy - 1) between rows
    # 1 and 0, so the slope climbs to the grid's edge, where the ray leaves it and the
    # horizon is atan(h cos(phi) / (2 dy)). The reference marched in quarter steps
    # and stopped at the last one on the grid: here 0.024 rad short of the edge.
    h, dy = 10.0, 1.0
    z = np.zeros((3, 40), np.float32)
    z[0, :] = h
    g = hfao.horizon_angles(z, cell_size=(1.0, dy), directions=72, backend="reference")
    azimuths = 2 * np.pi * np.arange(72) / 72
    north = np.cos(azimuths) > 0.26  # leaving through row 0, before either side
    expected = np.arctan(h * np.cos(azimuths[north]) / (2 * dy))
    np.testing.assert_allclose(g[north, 2, 20], expected, rtol=0, atol=TOL_HORIZON)
