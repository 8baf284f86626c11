"""Fields whose quantities are known in closed form: planes and a V-shaped valley."""

from __future__ import annotations

import numpy as np
import pytest

import hfao

D = 64
TOL = 2e-3
AZIMUTHS = 2 * np.pi * np.arange(D) / D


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
def test_flat_plane_has_unit_svf_and_ao_everywhere(height, cell):
    z = np.full((33, 47), height, np.float32)
    out = hfao.compute(z, ("svf", "ao"), cell_size=cell, directions=D)
    np.testing.assert_allclose(out["svf"], 1.0, atol=TOL)
    np.testing.assert_allclose(out["ao"], 1.0, atol=TOL)


def test_flat_plane_interior_has_openness_half_pi():
    z = np.full((30, 40), 7.0, np.float32)
    op = hfao.openness(z, directions=D)
    np.testing.assert_allclose(interior(op, 1), np.pi / 2, atol=TOL)
    # ... and nothing is ever above the horizon of a flat plane.
    np.testing.assert_allclose(
        hfao.openness(z, negative=True, directions=D)[1:-1, 1:-1], np.pi / 2, atol=TOL
    )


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
def test_flat_field_edge_texels_see_minus_half_pi_looking_out(cell):
    rows, cols = 21, 26
    z = np.full((rows, cols), 3.0, np.float32)
    g = hfao.horizon_angles(z, cell_size=cell, directions=D)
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
            g[out, row, col], -np.pi / 2, atol=TOL, err_msg=f"texel {(row, col)} looking out"
        )
        np.testing.assert_allclose(
            g[~out, row, col],
            0.0,
            atol=TOL,
            err_msg=f"texel {(row, col)} looking along/into the field",
        )
    np.testing.assert_allclose(interior(g, 1), 0.0, atol=TOL)


def test_flat_plane_bent_normals_point_up():
    z = np.full((25, 31), -40.0, np.float32)
    bent = hfao.bent_normals(z, directions=D)
    assert bent.shape == (25, 31, 3)
    np.testing.assert_allclose(bent[..., 0], 0.0, atol=TOL)
    np.testing.assert_allclose(bent[..., 1], 0.0, atol=TOL)
    np.testing.assert_allclose(bent[..., 2], 1.0, atol=TOL)


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("slope", SLOPES)
def test_tilted_plane_has_unit_ao_everywhere(slope, cell):
    z = plane(40, 52, *cell, *slope)
    ao = hfao.ambient_occlusion(z, cell_size=cell, directions=D)
    np.testing.assert_allclose(ao, 1.0, atol=TOL)


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("slope", SLOPES)
def test_tilted_plane_bent_normal_is_the_plane_normal(slope, cell):
    a, b = slope
    z = plane(40, 52, *cell, a, b)
    bent = hfao.bent_normals(z, cell_size=cell, directions=D)
    normal = np.array([-a, -b, 1.0]) / np.sqrt(1 + a * a + b * b)  # (east, north, up)
    np.testing.assert_allclose(bent, np.broadcast_to(normal, bent.shape), atol=TOL)


def plane_horizon(a: float, b: float) -> np.ndarray:
    """g per azimuth on z = a*east + b*north: the plane's own elevation along the ray."""
    return np.arctan(a * np.sin(AZIMUTHS) + b * np.cos(AZIMUTHS))


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("slope", SLOPES)
def test_tilted_plane_horizon_is_the_plane_itself(slope, cell):
    # Away from the borders every ray meets the plane, at the plane's own elevation.
    z = plane(40, 52, *cell, *slope)
    g = interior(hfao.horizon_angles(z, cell_size=cell, directions=D), 2)
    want = np.broadcast_to(plane_horizon(*slope)[:, None, None], g.shape)
    np.testing.assert_allclose(g, want, atol=TOL)


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("slope", SLOPES)
def test_tilted_plane_svf_is_one_minus_mean_sine_of_its_slope(slope, cell):
    z = plane(40, 52, *cell, *slope)
    svf = interior(hfao.sky_view_factor(z, cell_size=cell, directions=D), 2)
    want = 1 - np.mean(np.sin(np.maximum(plane_horizon(*slope), 0.0)))
    np.testing.assert_allclose(svf, want, atol=TOL)


def v_valley(beta_deg: float, rows: int, half: int, dx: float, dy: float):
    """z = tan(beta) * |x - x0|, the crease along column `half` (a texel centre)."""
    x, _ = world_xy(rows, 2 * half + 1, dx, dy)
    return (np.tan(np.radians(beta_deg)) * np.abs(x - half * dx)).astype(np.float32)


@pytest.mark.parametrize("cell", [(1.0, 1.0), (2.0, 0.5), (0.5, 3.0)])
@pytest.mark.parametrize("beta_deg", [20.0, 35.0])
def test_v_valley_crease_has_closed_form_svf_and_ao(beta_deg, cell):
    rows, half = 48, 40
    z = v_valley(beta_deg, rows, half, *cell)
    out = hfao.compute(z, ("svf", "ao"), cell_size=cell, directions=D)
    beta = np.radians(beta_deg)
    crease = slice(8, rows - 8), half
    np.testing.assert_allclose(out["svf"][crease], 1 - 2 * beta / np.pi, atol=TOL)
    np.testing.assert_allclose(out["ao"][crease], np.cos(beta), atol=TOL)


@pytest.mark.parametrize("beta_deg", [20.0, 35.0])
def test_v_valley_crease_horizon_is_the_facing_wall(beta_deg):
    # Along azimuth phi the wall rises at tan(beta) * |sin(phi)| per unit distance.
    rows, half = 48, 40
    z = v_valley(beta_deg, rows, half, 1.0, 1.0)
    g = hfao.horizon_angles(z, directions=D)
    want = np.arctan(np.tan(np.radians(beta_deg)) * np.abs(np.sin(AZIMUTHS)))
    got = g[:, 8 : rows - 8, half]
    np.testing.assert_allclose(got, np.broadcast_to(want[:, None], got.shape), atol=TOL)
