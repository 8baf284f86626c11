"""Samples on the grid's outermost rows and columns block like any other."""

from __future__ import annotations

import numpy as np
import pytest

import hfao

D = 8  # the diagonals are k = 1, 3, 5, 7
ROWS = COLS = 41  # even last index: both edges lie on ray lines through texel centres
PILLAR = 10.0
STEPS = 4  # minor texels between the texel and the pillar (beyond the near field)


def diagonal_case(k: int, cell: tuple[float, float], edge: str):
    """A texel whose ray at azimuth 2*pi*k/D runs exactly through a pillar's centre.

    With dy/dx = 1/2 or 2 the 45-degree rays step two texels along the major axis per
    texel along the minor one, so from a texel at an even major index they pass through
    texel centres at even major indices. The pillar is on the `edge` the ray leaves by
    ("minor": the side the ray drifts towards, "major": the one it heads for).
    """
    dx, dy = cell
    az = 2 * np.pi * k / D
    dcol, drow = np.sin(az) / dx, -np.cos(az) / dy  # texels per unit distance
    sc, sr = int(np.sign(dcol)), int(np.sign(drow))
    per = max(abs(dcol), abs(drow)) / min(abs(dcol), abs(drow))
    assert np.isclose(per, 2)
    rows_major = abs(drow) > abs(dcol)
    d_major, d_minor = 2 * STEPS, STEPS
    d_row, d_col = (d_major, d_minor) if rows_major else (d_minor, d_major)
    if (edge == "minor") == rows_major:  # pillar on the east or west edge
        pc, pr = (COLS - 1 if sc > 0 else 0), 20
    else:  # pillar on the north or south edge
        pr, pc = (ROWS - 1 if sr > 0 else 0), 20
    tr, tc = pr - sr * d_row, pc - sc * d_col
    assert (tr if rows_major else tc) % 2 == 0 and 0 <= min(tr, tc) and max(tr, tc) < ROWS
    expected = np.arctan(PILLAR / np.hypot(d_col * dx, d_row * dy))
    return (tr, tc), (pr, pc), expected


CELLS = [(1.0, 0.5), (0.5, 1.0), (2.0, 1.0), (3.0, 6.0)]


@pytest.mark.parametrize("edge", ["minor", "major"])
@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("k", [1, 3, 5, 7])
def test_pillar_on_the_grid_edge_blocks_a_ray_through_its_centre(k, cell, edge):
    texel, pillar, expected = diagonal_case(k, cell, edge)
    z = np.zeros((ROWS, COLS), np.float32)
    z[pillar] = PILLAR
    g = hfao.horizon_angles(z, cell_size=cell, directions=D)
    got = float(g[(k, *texel)])
    # measured 3.3e-8 rad at most (one float32 ulp of the angle); 1e-5 let an atan
    # 50 times worse than its 2e-7 pass.
    assert got == pytest.approx(expected, abs=1e-6), (
        f"azimuth {np.degrees(2 * np.pi * k / D):.0f} deg from {texel}: pillar at {pillar} "
        f"gives horizon {np.degrees(got):.2f} deg, expected {np.degrees(expected):.2f} deg"
    )
