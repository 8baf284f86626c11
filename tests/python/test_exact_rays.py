"""Where rays run through texel centres the sweep is exact: a scan of every sample ahead."""

from __future__ import annotations

import numpy as np
import pytest

import hfao

#: float32 rounding of the angles: measured 1.9e-7 rad at most over these cases (the
#: float32 atan is good to 2e-7); 1e-5 let an atan 50 times worse pass.
TOL = 1e-6

# Azimuth index k of D = 8 -> (row step, col step) of a ray through texel centres.
STEPS = {
    0: (-1, 0),
    1: (-1, 1),
    2: (0, 1),
    3: (1, 1),
    4: (1, 0),
    5: (1, -1),
    6: (0, -1),
    7: (-1, -1),
}


def scan(z: np.ndarray, dr: int, dc: int, dx: float, dy: float) -> np.ndarray:
    """Horizon angle of every texel along (dr, dc), from every valid sample ahead."""
    z = z.astype(np.float64)
    rows, cols = z.shape
    step = np.hypot(dr * dy, dc * dx)
    best = np.full(z.shape, -np.inf)
    for j in range(1, max(rows, cols)):
        r0, r1 = max(0, -dr * j), min(rows, rows - dr * j)
        c0, c1 = max(0, -dc * j), min(cols, cols - dc * j)
        if r0 >= r1 or c0 >= c1:
            break
        ahead = z[r0 + dr * j : r1 + dr * j, c0 + dc * j : c1 + dc * j]
        rise = (ahead - z[r0:r1, c0:c1]) / (j * step)
        window = best[r0:r1, c0:c1]
        np.fmax(window, rise, out=window)  # fmax: NaN samples block nothing
    g = np.arctan(best)
    g[np.isnan(z)] = np.nan
    return g


def terrain(seed: int, shape=(47, 61), holes: float = 0.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    z = rng.normal(size=shape).cumsum(0).cumsum(1) * 0.1 + rng.normal(size=shape)
    z[rng.random(shape) < holes] = np.nan
    return z.astype(np.float32)


@pytest.mark.parametrize("near_field", [0, 1, 4])
@pytest.mark.parametrize("cell", [(1.0, 1.0), (2.0, 0.5)])
@pytest.mark.parametrize("holes", [0.0, 0.1])
def test_axis_rays_equal_a_scan_of_every_sample(near_field, cell, holes):
    z = terrain(1, holes=holes)
    g = hfao.horizon_angles(z, cell_size=cell, directions=4, near_field=near_field)
    for k in range(4):
        dr, dc = STEPS[2 * k]
        want = scan(z, dr, dc, *cell)
        np.testing.assert_allclose(g[k], want, atol=TOL, err_msg=f"azimuth {90 * k} deg")


def first_cell_derivative(z: np.ndarray, dr: int, dc: int, step: float) -> np.ndarray:
    """Slope of the bilinear surface just off each centre along a 45-degree ray.

    Along the cell's diagonal the surface is z00 + (z10 + z01 - 2 z00) t + O(t^2), so
    seen from the centre the slope over the first cell runs linearly from this
    derivative to the slope of the far corner: the near field must count both.
    """
    z = z.astype(np.float64)
    pad = np.pad(z, 1, constant_values=np.nan)
    rows, cols = z.shape
    along_rows = pad[1 + dr : 1 + dr + rows, 1 : 1 + cols]
    along_cols = pad[1 : 1 + rows, 1 + dc : 1 + dc + cols]
    corner = pad[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
    derivative = (along_rows - z) + (along_cols - z)
    derivative[np.isnan(corner)] = np.nan  # the first cell leaves the grid
    return np.arctan(derivative / step)


@pytest.mark.parametrize("near_field", [0, 4])
@pytest.mark.parametrize("holes", [0.0, 0.1])
def test_diagonal_rays_on_square_cells_equal_a_scan_of_every_sample(near_field, holes):
    # On square cells the 45-degree lines run through texel centres, which are then
    # the samples the hulls hold: the horizon is the steepest of them and of the
    # surface's slope just off the centre (which counts with or without a near field).
    z = terrain(2, holes=holes)
    cell = 3.0
    g = hfao.horizon_angles(z, cell_size=cell, directions=8, near_field=near_field)
    for k in (1, 3, 5, 7):
        dr, dc = STEPS[k]
        want = np.fmax(
            scan(z, dr, dc, cell, cell), first_cell_derivative(z, dr, dc, np.hypot(cell, cell))
        )
        want[np.isnan(z)] = np.nan
        np.testing.assert_allclose(g[k], want, atol=TOL, err_msg=f"azimuth {45 * k} deg")
